"""DAgger's fitting beside its env steps: the process and the in-process schedule agree
bit for bit, the student learns, and a failing fit is one line in the caller."""

from __future__ import annotations

from typing import Any

import numpy as np
import pytest
import torch
from torch import nn

from robust_marl.algos.distill import DAggerConfig, FrameDataset, Regressor, dagger
from robust_marl.algos.distill_fitter import FitWorkerError, InlineFit, ProcessFit
from robust_marl.algos.ppo import PPO, PPOConfig, make_vector_env
from robust_marl.common.nets import CNNSpec
from robust_marl.errors import ConfigError
from tests.algos.test_distill import SlideEnv, _slide_auxiliary, teacher

CNN = CNNSpec(channels=(8,), kernels=(3,), strides=(2,), out_dim=32)


def _distil(
    fit_every: int, in_process: bool, aux_weight: float = 0.0
) -> tuple[list[torch.Tensor], list[Any], float, int]:
    """(fitted parameters, round reports, held-out error, Adam steps taken here)."""
    torch.manual_seed(0)
    env = make_vector_env([SlideEnv] * 2)
    net = PPO.from_env(env, PPOConfig(critic_obs="state", cnn=CNN)).net
    params = [*net.pi_encoder.parameters(), *net.pi_head.parameters()]
    dcfg = DAggerConfig(iterations=3, steps_per_iteration=384, batch_size=64, lr=3e-3,
                        fit_every=fit_every, fit_in_process=in_process,
                        aux_weight=aux_weight)  # fmt: skip
    aux = _slide_auxiliary(net) if aux_weight else None
    regressor = Regressor(net.mean_action, params, dcfg, auxiliary=aux)
    params = regressor.params  # the auxiliary head's too
    held = SlideEnv()
    x = np.stack([held.reset(seed=10_000 + i)[0]["camera"] for i in range(20)])
    y = -np.array([[held.reset(seed=10_000 + i)[0]["state"][0]] for i in range(20)], np.float32)
    reports: list[Any] = []
    dagger(env, "camera", teacher, regressor, dcfg, reports.append, frame_stack=2)
    env.close()
    steps = int(regressor.opt.state[params[0]].get("step", 0)) if regressor.opt.state else 0
    return [p.detach().clone() for p in params], reports, regressor.mean_error(x, y), steps


def test_the_fitting_process_gives_the_in_process_student_bit_for_bit() -> None:
    params_here, reports_here, err_here, _ = _distil(96, in_process=False)
    params_there, reports_there, err_there, _ = _distil(96, in_process=True)
    assert all(torch.equal(a, b) for a, b in zip(params_here, params_there, strict=True))
    assert [r.loss for r in reports_here] == [r.loss for r in reports_there]
    assert [r.disagreement for r in reports_here] == [r.disagreement for r in reports_there]
    assert err_here == err_there
    assert err_here < 0.15, err_here  # it learned (held-out states)


def test_an_auxiliary_head_fitted_in_the_process_is_the_in_process_one() -> None:
    params_here, reports_here, err_here, _ = _distil(96, in_process=False, aux_weight=1.0)
    params_there, reports_there, _, _ = _distil(96, in_process=True, aux_weight=1.0)
    assert len(params_here) > 6  # the head's weight and bias came back from the process
    assert all(torch.equal(a, b) for a, b in zip(params_here, params_there, strict=True))
    assert [r.aux_loss for r in reports_here] == [r.aux_loss for r in reports_there]
    assert reports_here[-1].aux_loss < 0.1 and err_here < 0.15, (reports_here, err_here)


def test_a_round_makes_as_many_updates_and_its_student_learns_within_it() -> None:
    """Chunks of 96 samples are owed 4 * 96 / 64 = 6 updates each, four chunks a round:
    the 24 updates one fit after the round makes. But from its second chunk on, round
    0's student has been fitted, where one fit per round leaves it untrained all round."""
    chunked = _distil(96, in_process=False)
    per_round = _distil(0, in_process=False)
    assert chunked[3] == per_round[3] == 3 * 24  # Adam steps taken
    assert [r.samples for r in chunked[1]] == [384, 384, 384]
    assert chunked[1][0].disagreement < 0.8 * per_round[1][0].disagreement
    # Waiting for fits beside the steps is part of a round's time; none without them.
    assert all(0.0 <= r.fit_wait_seconds <= r.seconds for r in chunked[1])
    assert all(r.fit_wait_seconds == 0.0 for r in per_round[1])
    assert chunked[2] < 0.15 and per_round[2] < 0.15, (chunked[2], per_round[2])


class _FailsToFit(nn.Module):
    """A student that acts (no gradient) but whose fitting raises."""

    def __init__(self) -> None:
        super().__init__()
        self.w = nn.Parameter(torch.zeros(1))

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        if torch.is_grad_enabled():
            raise RuntimeError("no gradients here")
        return torch.zeros((len(obs), 1)) + self.w


def test_a_failing_fit_in_the_process_is_one_line_here() -> None:
    policy = _FailsToFit()
    dcfg = DAggerConfig(batch_size=4, fit_every=4)
    data = FrameDataset((2, 2, 1), stack=1, action_dim=1)
    fit = ProcessFit(Regressor(policy, list(policy.parameters()), dcfg), data)
    try:
        rows = (np.zeros((4, 2, 2, 1), np.uint8), np.zeros((4, 1), np.float32), np.arange(4), None)
        fit.submit([rows], 1)
        with pytest.raises(FitWorkerError, match="no gradients here") as err:
            fit.collect()
        assert "\n" not in str(err.value) and "RuntimeError" in err.value.worker_traceback
    finally:
        fit.close()


def test_bad_schedules_are_one_line() -> None:
    with pytest.raises(ConfigError, match="fit_every must be >= 0"):
        DAggerConfig(fit_every=-1)
    policy = _FailsToFit()
    data = FrameDataset((2, 2, 1), stack=1, action_dim=1)
    data.add(np.zeros((1, 2, 2, 1), np.uint8), np.zeros((1, 1), np.float32))
    reg = Regressor(policy, list(policy.parameters()), DAggerConfig(fit_every=4))
    with pytest.raises(ConfigError, match="empty dataset"):
        ProcessFit(reg, data)
    inline = InlineFit(reg, data)
    inline.submit([], 1)
    with pytest.raises(FitWorkerError, match="collect it first"):
        inline.submit([], 1)
