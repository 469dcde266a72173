"""The learners' ``device`` option, on this machine's CPU (a GPU run is checked where one is lent)."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch

from robust_marl.algos.base import Learner
from robust_marl.algos.maddpg import MADDPG, MADDPGConfig
from robust_marl.algos.mappo import MAPPO, MAPPOConfig
from robust_marl.algos.ppo import PPO, PPOConfig, make_vector_env
from robust_marl.common.checkpoint import load_checkpoint, save_checkpoint
from robust_marl.common.device import resolve_device, to_cpu
from robust_marl.common.toy_envs import MeetAtTargetEnv, ReachTargetEnv
from robust_marl.common.training import train
from robust_marl.errors import ConfigError
from robust_marl.robust.learner import RobustMADDPG, RobustMADDPGConfig
from tests.robust.games import TERM_NAMES, TwoWeightingGame

NO_GPU = not torch.cuda.is_available()
KINDS = ["PPO", "MAPPO", "MADDPG", "RobustMADDPG"]
TINY_MADDPG = {"batch_size": 8, "learning_starts": 8, "buffer_size": 64}


def build(kind: str, device: str = "cpu") -> tuple[Learner, object]:
    """A small learner of ``kind`` on ``device`` and its env."""
    if kind == "PPO":
        env: object = make_vector_env([ReachTargetEnv] * 2)
        cfg = PPOConfig(num_steps=8, num_minibatches=2, update_epochs=2, hidden=(8,), device=device)
        return PPO.from_env(env, cfg), env  # type: ignore[arg-type]
    if kind == "MAPPO":
        env = MeetAtTargetEnv(horizon=3)
        return MAPPO.from_env(env, MAPPOConfig(num_steps=8, num_minibatches=2, device=device)), env
    if kind == "MADDPG":
        env = MeetAtTargetEnv(horizon=3)
        return MADDPG.from_env(env, MADDPGConfig(**TINY_MADDPG, device=device)), env  # type: ignore[arg-type]
    env = TwoWeightingGame()
    cfg_r = RobustMADDPGConfig(
        critic_input="state", term_names=TERM_NAMES, nominal_weights={"first": 0.9, "second": 0.1},
        uncertainty={"shape": "hull", "vertices": {"A": {"first": 1.0}, "B": {"second": 1.0}}},
        device=device, **TINY_MADDPG,  # type: ignore[arg-type]
    )  # fmt: skip
    return RobustMADDPG.from_env(env, cfg_r), env


def weights(learner: Learner) -> dict[str, torch.Tensor]:
    return {f"{k}.{n}": v for k, m in learner.modules().items() for n, v in m.state_dict().items()}


@pytest.mark.parametrize("bad", ["gpu", "CUDA", "cuda:", "cuda:x", ""])
def test_a_device_name_outside_the_list_is_one_clear_line(bad: str) -> None:
    for cls in (PPOConfig, MAPPOConfig, MADDPGConfig):
        with pytest.raises(ConfigError, match=r"\.device must be one of cpu, cuda, auto") as err:
            cls(device=bad)
        assert "\n" not in str(err.value)


@pytest.mark.skipif(not NO_GPU, reason="this machine has a GPU")
@pytest.mark.parametrize("kind", KINDS)
def test_cuda_without_a_gpu_is_refused_in_one_line(kind: str) -> None:
    with pytest.raises(ConfigError, match=r"learner\.device = 'cuda' \(--device\)") as err:
        build(kind, "cuda")
    assert "\n" not in str(err.value) and "'auto'" in str(err.value)
    with pytest.raises(ConfigError, match="no CUDA GPU"):
        resolve_device("cuda:0")


@pytest.mark.parametrize("kind", KINDS)
def test_auto_resolves_to_the_cpu_here_and_runs_exactly_as_cpu(kind: str) -> None:
    expected = "cuda" if torch.cuda.is_available() else "cpu"
    auto, env_a = build(kind, "auto")
    assert auto.device.type == expected
    if expected != "cpu":
        return
    cpu, env_c = build(kind, "cpu")
    train(auto, env_a, 48)
    train(cpu, env_c, 48)
    wa, wc = weights(auto), weights(cpu)
    assert wa.keys() == wc.keys() and all(torch.equal(wa[k], wc[k]) for k in wa)
    assert all(v.device.type == "cpu" for v in wa.values())


@pytest.mark.parametrize("kind", KINDS)
def test_optimisers_follow_the_networks_to_another_device(kind: str) -> None:
    """``_place_on_device`` moves the networks after the optimisers were built: they must
    hold the moved parameters (torch's "meta" device stands in for a GPU here)."""
    learner, _ = build(kind)
    learner.device = torch.device("meta")
    learner._place_on_device()
    params = [p for o in learner.optimizers().values() for g in o.param_groups for p in g["params"]]
    assert params and all(p.device.type == "meta" for p in params)
    assert all(v.device.type == "meta" for v in weights(learner).values())


@pytest.mark.parametrize("kind", KINDS)
def test_a_gpu_checkpoint_loads_on_a_cpu_machine(kind: str, tmp_path: Path) -> None:
    """A checkpoint holds CPU tensors and a device that is not part of the model: one
    written with ``device = "cuda"`` rebuilds on the CPU and loads into a CPU learner."""
    learner, env = build(kind)
    train(learner, env, 48)
    path = learner.save(tmp_path / "x.pt")
    data = load_checkpoint(path, learner.kind)
    tensors: list[torch.Tensor] = []

    def walk(x: object) -> None:
        if isinstance(x, torch.Tensor):
            tensors.append(x)
        elif isinstance(x, dict):
            for v in x.values():
                walk(v)
        elif isinstance(x, list | tuple):
            for v in x:
                walk(v)

    walk(data["state"]["modules"])
    walk(data["state"]["optimizers"])
    assert tensors and all(t.device.type == "cpu" for t in tensors)
    # What a GPU machine writes: the same file with the run's device in its config.
    data["config"]["device"] = "cuda"
    gpu_file = save_checkpoint(tmp_path / "gpu.pt", data)
    back = type(learner).from_checkpoint(gpu_file, env)
    assert back.config.device == "cpu" and back.device.type == "cpu"
    fresh, _ = build(kind)
    fresh.load(gpu_file)
    for other in (back, fresh):
        wb, wl = weights(other), weights(learner)
        assert all(torch.equal(wb[k], wl[k]) for k in wl)
        assert other.global_step == learner.global_step and other.updates == learner.updates
    assert to_cpu({"a": [torch.ones(2)]})["a"][0].device.type == "cpu"
