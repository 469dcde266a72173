"""DAgger distillation: the frame dataset and a camera student of a state teacher."""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium import spaces

from robust_marl.algos.distill import Auxiliary, DAggerConfig, FrameDataset, Regressor, dagger
from robust_marl.algos.ppo import PPO, PPOConfig, make_vector_env
from robust_marl.common.nets import CNNSpec
from robust_marl.errors import ConfigError

H, W = 12, 16


def frame_of(x: float) -> np.ndarray:
    """A dark frame with a bright 3-pixel column at x in [-1, 1]."""
    col = round((x + 1) / 2 * (W - 3)) + 1
    frame = np.zeros((H, W, 1), np.uint8)
    frame[:, col - 1 : col + 2] = 255
    return frame


class SlideEnv(gym.Env[Any, np.ndarray]):
    """A dot the action slides sideways; observation {camera: 2 stacked frames,
    state: [x]}. The teacher (state) drives it to the middle: a = -x."""

    metadata = {"render_modes": []}  # noqa: RUF012

    def __init__(self) -> None:
        self.observation_space = spaces.Dict(
            {
                "camera": spaces.Box(0, 255, (H, W, 2), np.uint8),
                "state": spaces.Box(-1.0, 1.0, (1,), np.float32),
            }
        )
        self.action_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.x = 0.0
        self.prev = frame_of(0.0)
        self.t = 0

    def _obs(self) -> dict[str, Any]:
        now = frame_of(self.x)
        obs = {
            "camera": np.concatenate([self.prev, now], axis=2),
            "state": np.array([self.x], np.float32),
        }
        self.prev = now
        return obs

    def reset(self, *, seed: int | None = None, options: Any = None) -> tuple[Any, dict[str, Any]]:
        super().reset(seed=seed)
        self.x = float(self.np_random.uniform(-1, 1))
        self.prev = frame_of(self.x)
        self.t = 0
        return self._obs(), {}

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        self.x = float(np.clip(self.x + 0.4 * float(action[0]), -1, 1))
        self.t += 1
        return self._obs(), -abs(self.x), False, self.t >= 6, {}


def teacher(obs: Any) -> np.ndarray:
    return -np.asarray(obs["state"], dtype=np.float32)


def test_frame_dataset_stores_each_frame_once_and_rebuilds_stacks() -> None:
    rng = np.random.default_rng(0)
    data = FrameDataset((4, 5, 1), stack=3, action_dim=2)
    streams = [[rng.integers(0, 255, (4, 5, 1), dtype=np.uint8)] * 3 for _ in range(2)]
    seen = []
    for t in range(10):
        batch = []
        for s in streams:
            if t == 6 and s is streams[1]:  # a new episode: a stack of one repeated frame
                s[:] = [rng.integers(0, 255, (4, 5, 1), dtype=np.uint8)] * 3
            elif t > 0:
                s[:] = [*s[1:], rng.integers(0, 255, (4, 5, 1), dtype=np.uint8)]
            batch.append(np.concatenate(s, axis=2))
        obs = np.stack(batch)
        data.add(obs, np.full((2, 2), t, np.float32))
        seen.append(obs)
    everything = np.concatenate(seen)
    assert len(data) == 20
    assert np.array_equal(data.observations(np.arange(20)), everything)
    assert np.array_equal(data.targets(np.arange(20))[:, 0], np.repeat(np.arange(10), 2))
    assert data.num_frames == 20  # one frame per observation: 2 first ones, then 18 new ones
    with pytest.raises(ConfigError, match="expected uint8"):
        data.add(everything[:1].astype(np.float32), np.zeros((1, 2)))


@pytest.mark.slow
def test_dagger_student_reaches_the_teachers_action_on_held_out_states() -> None:
    torch.manual_seed(0)
    env = make_vector_env([SlideEnv] * 4)
    cfg = PPOConfig(
        critic_obs="state", cnn=CNNSpec(channels=(8,), kernels=(3,), strides=(2,), out_dim=32)
    )
    student = PPO.from_env(env, cfg)
    net = student.net
    params = [*net.pi_encoder.parameters(), *net.pi_head.parameters()]
    dcfg = DAggerConfig(iterations=3, steps_per_iteration=768, batch_size=64, lr=3e-3)
    reports = []
    regressor = Regressor(net.mean_action, params, dcfg)
    held = SlideEnv()
    obs_held, labels = [], []
    for seed in range(40):  # held-out states: other episodes than any trained on
        obs, _ = held.reset(seed=10_000 + seed)
        for _ in range(3):
            obs_held.append(obs["camera"])
            labels.append(teacher(obs))
            obs, *_ = held.step(teacher(obs))
    x, y = np.stack(obs_held), np.stack(labels)
    before = regressor.mean_error(x, y)
    data = dagger(env, "camera", teacher, regressor, dcfg, reports.append, frame_stack=2)
    after = regressor.mean_error(x, y)
    assert [r.beta for r in reports] == [1.0, 0.5, 0.25]
    assert len(data) == 3 * 768 and data.num_frames < 1.2 * len(data)  # stacks share frames
    assert before > 0.3 and after < 0.08, (before, after)
    # The policy acts from the camera alone; the value function never saw it.
    assert np.allclose(
        student.act_batch(x[:5]), student.act_batch({"camera": x[:5], "state": y[:5]})
    )
    env.close()


def _distil(asynchronous: bool) -> tuple[list[torch.Tensor], FrameDataset, float]:
    torch.manual_seed(0)
    env = make_vector_env([SlideEnv] * 2, asynchronous=asynchronous)
    cfg = PPOConfig(
        critic_obs="state", cnn=CNNSpec(channels=(8,), kernels=(3,), strides=(2,), out_dim=32)
    )
    net = PPO.from_env(env, cfg).net
    params = [*net.pi_encoder.parameters(), *net.pi_head.parameters()]
    dcfg = DAggerConfig(iterations=3, steps_per_iteration=384, batch_size=64, lr=3e-3,
                        fit_threads=2)  # fmt: skip
    regressor = Regressor(net.mean_action, params, dcfg)
    held = SlideEnv()
    x = np.stack([held.reset(seed=10_000 + i)[0]["camera"] for i in range(20)])
    y = -np.array([[held.reset(seed=10_000 + i)[0]["state"][0]] for i in range(20)], np.float32)
    before = regressor.mean_error(x, y)
    threads = torch.get_num_threads()
    data = dagger(env, "camera", teacher, regressor, dcfg, frame_stack=2)
    env.close()
    assert torch.get_num_threads() == threads  # the fitting's threads are given back
    assert before > 0.3, before
    return [p.detach().clone() for p in params], data, regressor.mean_error(x, y)


def test_sub_envs_in_processes_give_the_one_process_student() -> None:
    """Sub-envs stepping in processes of their own change the speed, not the student."""
    params_sync, data_sync, err_sync = _distil(asynchronous=False)
    params_async, data_async, err_async = _distil(asynchronous=True)
    assert all(torch.equal(a, b) for a, b in zip(params_sync, params_async, strict=True))
    rows = np.arange(len(data_sync))
    assert np.array_equal(data_sync.observations(rows), data_async.observations(rows))
    assert err_sync == err_async
    assert err_sync < 0.15, err_sync  # it learned (held-out states)


def _rounds(
    average: int, fit_every: int = 0
) -> tuple[list[list[torch.Tensor]], list[torch.Tensor]]:
    """Each round's policy weights as its report sees them, and the final ones."""
    torch.manual_seed(0)
    env = make_vector_env([SlideEnv] * 2)
    cfg = PPOConfig(
        critic_obs="state", cnn=CNNSpec(channels=(8,), kernels=(3,), strides=(2,), out_dim=32)
    )
    net = PPO.from_env(env, cfg).net
    params = [*net.pi_encoder.parameters(), *net.pi_head.parameters()]
    dcfg = DAggerConfig(iterations=3, steps_per_iteration=128, batch_size=32, lr=3e-3,
                        average_rounds=average, fit_every=fit_every)  # fmt: skip
    seen: list[list[torch.Tensor]] = []
    dagger(env, "camera", teacher, Regressor(net.mean_action, params, dcfg), dcfg,
           lambda _: seen.append([p.detach().clone() for p in params]), frame_stack=2)  # fmt: skip
    env.close()
    return seen, [p.detach().clone() for p in params]


@pytest.mark.parametrize("fit_every", [0, 64])
def test_the_last_rounds_student_is_the_mean_of_the_last_rounds_fits(fit_every: int) -> None:
    plain, last = _rounds(average=1, fit_every=fit_every)
    mean, final = _rounds(average=2, fit_every=fit_every)
    # The same rounds up to the last one, whose student (report and weights) is the mean
    # of the last two rounds' fits.
    assert all(
        torch.equal(a, b) for a, b in zip(plain[0] + plain[1], mean[0] + mean[1], strict=True)
    )
    assert all(torch.equal(a, b) for a, b in zip(plain[2], last, strict=True))
    for m, r1, r2, f in zip(mean[2], plain[1], plain[2], final, strict=True):
        assert torch.allclose(m, (r1.double() + r2.double()).div(2).float(), atol=1e-7)
        assert torch.equal(m, f)
    assert not all(torch.equal(a, b) for a, b in zip(final, last, strict=True))


def test_average_rounds_outside_one_to_iterations_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"average_rounds must be in \[1, iterations = 3\]"):
        DAggerConfig(iterations=3, average_rounds=4)
    with pytest.raises(ConfigError, match="average_rounds"):
        DAggerConfig(iterations=3, average_rounds=0)


class RecordingSlide(SlideEnv):
    """SlideEnv that keeps the observed state and the executed action of each step."""

    def __init__(self) -> None:
        super().__init__()
        self.steps: list[tuple[float, float]] = []

    def step(self, action: np.ndarray) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        self.steps.append((self.x, float(action[0])))
        return super().step(action)


def _teacher_driven(noise: float, seed: int = 0) -> tuple[np.ndarray, FrameDataset]:
    """One behaviour-cloning round (the teacher drives): (state, executed action) rows."""
    env = make_vector_env([RecordingSlide] * 2)
    cnn = CNNSpec(channels=(8,), kernels=(3,), strides=(2,), out_dim=32)
    net = PPO.from_env(env, PPOConfig(critic_obs="state", cnn=cnn)).net
    dcfg = DAggerConfig(iterations=1, steps_per_iteration=2000, action_noise=noise, seed=seed)
    params = [*net.pi_encoder.parameters(), *net.pi_head.parameters()]
    data = dagger(env, "camera", teacher, Regressor(net.mean_action, params, dcfg), dcfg,
                  frame_stack=2)  # fmt: skip
    # Row 2 i + j of the dataset is sub-env j's step i: interleave the sub-envs' records.
    steps = np.stack([np.array(sub.unwrapped.steps) for sub in env.envs], axis=1).reshape(-1, 2)
    env.close()
    return steps, data


def test_action_noise_disturbs_the_executed_actions_not_the_labels() -> None:
    clean, clean_data = _teacher_driven(0.0)
    noisy, noisy_data = _teacher_driven(0.3)
    # Without noise the teacher's action is executed as it is.
    np.testing.assert_allclose(clean[:, 1], -clean[:, 0], atol=1e-6)
    # With it, the executed action is the teacher's plus N(0, 0.3), clipped to the box.
    residual = noisy[:, 1] - (-noisy[:, 0])
    inside = np.abs(noisy[:, 1]) < 1.0
    assert np.all(np.abs(noisy[:, 1]) <= 1.0)
    assert abs(float(np.std(residual[inside])) - 0.3) < 0.03, np.std(residual[inside])
    assert abs(float(np.mean(residual[inside]))) < 0.03
    # The labels stay the teacher's noise-free actions of the states it saw.
    assert len(noisy_data) == len(clean_data) == len(noisy) == 2000
    labels = noisy_data.targets(np.arange(len(noisy_data)))[:, 0]
    np.testing.assert_allclose(labels, -noisy[:, 0], atol=1e-6)
    # Same seed, same noise.
    again, _ = _teacher_driven(0.3)
    assert np.array_equal(again, noisy)


def test_action_noise_outside_zero_to_one_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"action_noise must be in \[0, 1\], got -0.1"):
        DAggerConfig(action_noise=-0.1)
    with pytest.raises(ConfigError, match="action_noise"):
        DAggerConfig(action_noise=1.5)


def _slide_auxiliary(net: Any) -> Auxiliary:
    head = torch.nn.Linear(net.pi_encoder.out_dim, 1)
    with torch.no_grad():
        head.weight.zero_()
        head.bias.zero_()
    return Auxiliary("state", lambda x: net.pi_encoder(net.actor_obs(x)), net.pi_head, head)


def test_an_auxiliary_head_learns_the_teachers_state_from_the_frames() -> None:
    torch.manual_seed(0)
    env = make_vector_env([SlideEnv] * 2)
    cnn = CNNSpec(channels=(8,), kernels=(3,), strides=(2,), out_dim=32)
    net = PPO.from_env(env, PPOConfig(critic_obs="state", cnn=cnn)).net
    params = [*net.pi_encoder.parameters(), *net.pi_head.parameters()]
    dcfg = DAggerConfig(iterations=3, steps_per_iteration=384, batch_size=64, lr=3e-3,
                        aux_weight=1.0)  # fmt: skip
    aux = _slide_auxiliary(net)
    regressor = Regressor(net.mean_action, params, dcfg, auxiliary=aux)
    reports: list[Any] = []
    data = dagger(env, "camera", teacher, regressor, dcfg, reports.append, frame_stack=2)
    env.close()
    rows = np.arange(len(data))
    # Each row keeps the state its frames were seen in: the teacher's label is -x.
    np.testing.assert_allclose(data.aux_targets(rows)[:, 0], -data.targets(rows)[:, 0])
    # A zero head scores 1 per standardised dimension; the fitted one far less, and
    # better each round.
    losses = [r.aux_loss for r in reports]
    assert losses[-1] < losses[0] and losses[-1] < 0.1, losses
    held = SlideEnv()
    obs = [held.reset(seed=20_000 + i)[0] for i in range(30)]
    x = torch.as_tensor(np.stack([o["camera"] for o in obs]))
    xs = np.array([o["state"][0] for o in obs])
    mean, scale = data.aux_scale(len(data))
    with torch.no_grad():
        guess = aux.head(aux.encode(x)).numpy()[:, 0] * scale[0] + mean[0]
        # The split is the policy itself: act(encode(obs)) is the student's mean action.
        assert torch.equal(aux.act(aux.encode(x)), net.mean_action(x))
    assert float(np.mean(np.abs(guess - xs))) < 0.1  # held-out states, from the camera
    # The action is learned too (the same threshold as without the auxiliary loss).
    assert regressor.mean_error(x.numpy(), -xs[:, None]) < 0.15


def test_aux_weight_and_an_auxiliary_head_go_together() -> None:
    env = make_vector_env([SlideEnv])
    cnn = CNNSpec(channels=(8,), kernels=(3,), strides=(2,), out_dim=32)
    net = PPO.from_env(env, PPOConfig(critic_obs="state", cnn=cnn)).net
    env.close()
    params = list(net.pi_head.parameters())
    with pytest.raises(ConfigError, match="needs a student with an auxiliary head"):
        Regressor(net.mean_action, params, DAggerConfig(aux_weight=0.5))
    with pytest.raises(ConfigError, match=r"an auxiliary head needs DAggerConfig\.aux_weight > 0"):
        Regressor(net.mean_action, params, DAggerConfig(), auxiliary=_slide_auxiliary(net))
    with pytest.raises(ConfigError, match="one network per agent"):
        Regressor(net.mean_action, params, DAggerConfig(aux_weight=0.5), by_stream=True,
                  auxiliary=_slide_auxiliary(net))  # fmt: skip
    with pytest.raises(ConfigError, match="aux_weight must be >= 0, got -1"):
        DAggerConfig(aux_weight=-1)
    # A dataset that keeps auxiliary targets needs them with every row.
    data = FrameDataset((H, W, 1), stack=2, action_dim=1, aux_dim=1)
    with pytest.raises(ConfigError, match="1 auxiliary targets per row needed"):
        data.add(np.zeros((1, H, W, 2), np.uint8), np.zeros((1, 1)))


@pytest.mark.parametrize(("loss", "fitted"), [("mse", 0.3), ("l1", 0.6)])
def test_the_action_loss_fits_the_teachers_mean_or_median_where_frames_look_alike(
    loss: str, fitted: float
) -> None:
    # One frame, labelled 0.6 three times and -0.6 once (the teacher went round the
    # obstacle one way, then held back, from the same view). The squared loss's
    # minimiser is the labels' mean, 0.3; the absolute loss's is their median, 0.6.
    data = FrameDataset((H, W, 1), stack=2, action_dim=1)
    frame = np.full((1, H, W, 2), 7, np.uint8)
    for label in (0.6, 0.6, -0.6, 0.6) * 64:
        data.add(frame, np.array([[label]]))
    bias = torch.nn.Parameter(torch.zeros(1))
    cfg = DAggerConfig(batch_size=256, lr=0.003, loss=loss, max_grad_norm=0.0)
    regressor = Regressor(lambda obs: bias.expand(len(obs), 1), [bias], cfg)
    regressor.fit(data, 800)
    assert float(bias) == pytest.approx(fitted, abs=0.03)


def test_an_unknown_action_loss_is_refused() -> None:
    with pytest.raises(ConfigError, match="loss must be one of mse, l1, got 'huber'"):
        DAggerConfig(loss="huber")
