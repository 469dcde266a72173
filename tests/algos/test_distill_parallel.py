"""DAgger on a ParallelEnv: each agent's camera student learns its own agent's teacher."""

from __future__ import annotations

from typing import Any, ClassVar

import numpy as np
import pytest
import torch
from gymnasium import spaces

from robust_marl.algos.distill import DAggerConfig, Regressor, dagger
from robust_marl.algos.distill_parallel import (
    AgentStreams,
    start_from_teacher,
    student_of,
    sync_targets,
    teacher_of,
)
from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.algos.mappo import MAPPO, MAPPOConfig
from robust_marl.common.nets import CNNSpec
from robust_marl.common.toy_envs import SharedSpacesEnv
from tests.algos.test_distill import H, W, frame_of

CNN = CNNSpec(channels=(8,), kernels=(3,), strides=(2,), out_dim=32)
TARGETS = (0.0, 0.5)  # car i's teacher drives its dot to TARGETS[i]


def teacher_action(car: int, x: float) -> float:
    return float(np.clip(TARGETS[car] - x, -1.0, 1.0))


class TwoDots(SharedSpacesEnv):
    """Two dots the cars slide sideways; each car sees only its own dot (two stacked
    frames) and its own x (the state). car_1 leaves the race once it is within 0.1
    of its target, car_0 drives the 6 steps: the streams go out at different times."""

    metadata: ClassVar[dict[str, Any]] = {"name": "two_dots_v0", "render_modes": []}

    def __init__(self) -> None:
        self.possible_agents = ["car_0", "car_1"]
        self.agents: list[str] = []
        self._obs_space = spaces.Dict(
            {
                "camera": spaces.Box(0, 255, (H, W, 2), np.uint8),
                "state": spaces.Box(-1.0, 1.0, (1,), np.float32),
            }
        )
        self._act_space = spaces.Box(-1.0, 1.0, (1,), np.float32)
        self.state_space = spaces.Box(-1.0, 1.0, (2,), np.float32)
        self.np_random = np.random.default_rng()
        self.x = np.zeros(2)
        self.prev = [frame_of(0.0)] * 2
        self.t = 0

    def state(self) -> np.ndarray:
        return self.x.astype(np.float32)

    def _obs(self, i: int) -> dict[str, Any]:
        now = frame_of(float(self.x[i]))
        out = {
            "camera": np.concatenate([self.prev[i], now], axis=2),
            "state": np.array([self.x[i]], np.float32),
        }
        self.prev[i] = now
        return out

    def reset(self, seed: int | None = None, options: Any = None) -> tuple[dict, dict]:
        if seed is not None:
            self.np_random = np.random.default_rng(seed)
        self.x = self.np_random.uniform(-1, 1, 2)
        self.prev = [frame_of(float(x)) for x in self.x]
        self.t = 0
        self.agents = list(self.possible_agents)
        return {a: self._obs(i) for i, a in enumerate(self.agents)}, {a: {} for a in self.agents}

    def step(self, actions: dict[str, np.ndarray]) -> tuple[dict, dict, dict, dict, dict]:
        assert set(actions) == set(self.agents)
        self.t += 1
        obs, rew, term, trunc = {}, {}, {}, {}
        for a, act in actions.items():
            i = self.possible_agents.index(a)
            self.x[i] = float(np.clip(self.x[i] + 0.4 * float(act[0]), -1, 1))
            obs[a] = self._obs(i)
            rew[a] = -abs(self.x[i] - TARGETS[i])
            term[a] = i == 1 and abs(self.x[i] - TARGETS[i]) < 0.1
            trunc[a] = self.t >= 6 and not term[a]
        self.agents = [a for a in self.agents if not (term[a] or trunc[a])]
        return obs, rew, term, trunc, {a: {} for a in actions}


def teacher(obs: Any) -> np.ndarray:
    x = np.asarray(obs["state"])[:, 0]
    return np.array([[teacher_action(i, float(v))] for i, v in enumerate(x)], np.float32)


class View:
    """TwoDots as a learner on one part of each observation sees it."""

    def __init__(self, env: TwoDots, key: str = "camera") -> None:
        self.possible_agents = env.possible_agents
        self.state_space = env.state_space
        self._space = env.observation_space("car_0")[key]
        self._act = env.action_space("car_0")

    def observation_space(self, agent: str) -> spaces.Space:
        return self._space

    def action_space(self, agent: str) -> spaces.Space:
        return self._act


def held_out() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Observations of both cars at positions no training episode started from."""
    rng = np.random.default_rng(123)
    obs, labels, cars = [], [], []
    for x in rng.uniform(-1, 1, 60):
        for car in (0, 1):
            obs.append(np.concatenate([frame_of(x), frame_of(x)], axis=2))
            labels.append([teacher_action(car, x)])
            cars.append(car)
    return np.stack(obs), np.array(labels, np.float32), np.array(cars)


def mappo(**kw: Any) -> MAPPO:
    cfg = MAPPOConfig(cnn=CNN, actor_hidden=(64,), critic_hidden=(16,), **kw)
    return MAPPO.from_env(View(TwoDots()), cfg)


@pytest.mark.slow
def test_each_cars_student_reaches_its_own_teachers_action_on_held_out_states() -> None:
    torch.manual_seed(0)
    env = AgentStreams(TwoDots())
    student = mappo(share_actor=False)
    policy, params = student_of(student, env.agents)
    dcfg = DAggerConfig(iterations=3, steps_per_iteration=1024, batch_size=64, lr=3e-3)
    regressor = Regressor(policy, params, dcfg, by_stream=True)
    x, y, cars = held_out()
    before = [regressor.mean_error(x[cars == c], y[cars == c], cars[cars == c]) for c in (0, 1)]
    reports: list[Any] = []
    data = dagger(env, "camera", teacher, regressor, dcfg, reports.append, frame_stack=2)
    after = [regressor.mean_error(x[cars == c], y[cars == c], cars[cars == c]) for c in (0, 1)]
    assert [r.beta for r in reports] == [1.0, 0.5, 0.25]
    # car_1 leaves early: fewer of its rows are stored, and only rows of racing cars.
    rows = data.streams(np.arange(len(data)))
    assert len(data) == sum(r.samples for r in reports) < 3 * 1024
    assert 0 < (rows == 1).sum() < (rows == 0).sum()
    assert max(before) > 0.2 and max(after) < 0.08, (before, after)
    # The two cars' teachers differ on the same frame: each actor learned its own.
    same = np.stack([x[0], x[0]])
    acts = student.act_unit({"car_0": same[0], "car_1": same[1]})[0]
    assert abs(float(acts["car_1"][0] - acts["car_0"][0]) - 0.5) < 0.15


def test_a_shared_actor_sees_every_cars_rows_in_one_forward_pass() -> None:
    student = mappo(share_actor=True)
    policy, params = student_of(student, ["car_0", "car_1"])
    calls: list[int] = []
    net = student.actor_for("car_0")
    handle = net.register_forward_hook(lambda _m, args, _out: calls.append(args[0].shape[0]))
    x, _, cars = held_out()
    out = policy(torch.as_tensor(x[:6]), torch.as_tensor(cars[:6]))
    handle.remove()
    assert calls == [6] and out.shape == (6, 1)
    assert all(p.requires_grad for p in params) and len(params) == len(
        [n for n, _ in net.named_parameters() if n != "log_std"]
    )


def test_teacher_of_labels_each_row_with_its_agents_actor_and_critics_carry_over() -> None:
    env = TwoDots()
    state_view = View(env, "state")
    cfg = MADDPGConfig(critic_input="state", actor_hidden=(8,), critic_hidden=(8,))
    t_learner = MADDPG.from_env(state_view, cfg)
    obs, _ = env.reset(seed=0)
    labels = teacher_of(t_learner, env.possible_agents, "state")(
        {"state": np.stack([obs[a]["state"] for a in env.possible_agents])}
    )
    own = t_learner.act_unit({a: obs[a]["state"] for a in env.possible_agents})
    np.testing.assert_allclose(labels[:, 0], [own["car_0"][0], own["car_1"][0]], atol=1e-6)
    camera = MADDPG.from_env(View(env), MADDPGConfig(critic_input="state", cnn=CNN,
                             actor_hidden=(8,), critic_hidden=(8,), seed=1))  # fmt: skip
    copied = start_from_teacher(camera, t_learner)
    assert "critic/car_0" in copied and not any(c.startswith("actor") for c in copied)
    with torch.no_grad():  # as if distilled: the actors move away from their targets
        for p in camera.actors["car_0"].parameters():
            p.add_(0.1)
    sync_targets(camera)
    for a in env.possible_agents:
        for p, q in zip(
            camera.actors[a].parameters(), camera.target_actors[a].parameters(), strict=True
        ):
            assert torch.equal(p, q)
    assert start_from_teacher(mappo(), t_learner) == []  # another family: nothing to copy


def test_agents_with_different_spaces_are_refused() -> None:
    env = TwoDots()
    other = spaces.Box(-1.0, 1.0, (2,), np.float32)
    env.action_space = lambda a: other if a == "car_1" else env._act_space  # type: ignore[method-assign]
    with pytest.raises(Exception, match="one observation and action space"):
        AgentStreams(env)


def test_one_student_per_car_fits_beside_its_env_steps_as_in_one_process() -> None:
    """``fit_every`` with an actor per car: the forked fitter routes each row to its own
    car's network and gives the in-process schedule's students bit for bit."""

    def run(in_process: bool) -> list[torch.Tensor]:
        torch.manual_seed(0)
        env = AgentStreams(TwoDots())
        student = mappo(share_actor=False)
        policy, params = student_of(student, env.agents)
        dcfg = DAggerConfig(iterations=2, steps_per_iteration=256, batch_size=32, lr=3e-3,
                            fit_every=64, fit_in_process=in_process)  # fmt: skip
        dagger(env, "camera", teacher, Regressor(policy, params, dcfg, by_stream=True), dcfg,
               frame_stack=2)  # fmt: skip
        return [p.detach().clone() for p in params]

    here, there = run(False), run(True)
    fresh = [
        p.detach().clone() for p in student_of(mappo(share_actor=False), ["car_0", "car_1"])[1]
    ]
    assert all(torch.equal(a, b) for a, b in zip(here, there, strict=True))
    assert any(not torch.equal(a, b) for a, b in zip(here, fresh, strict=True))
