"""The mpe experiment's remedies (``--robust KEY=VALUE``) and the robust learner's diagnosis."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from experiments import mpe_experiment as mx
from experiments import robust_diagnosis as rd
from robust_marl.common.mpe_terms import MPETerms
from robust_marl.common.training import train
from robust_marl.robust.learner import RobustMADDPG


def _settings(out: str, **robust: object) -> mx.Settings:
    learner = dict(gamma=0.95, tau=0.01, actor_lr=1e-3, critic_lr=1e-3, buffer_size=10_000,
                   learning_starts=50, noise_std=0.1, actor_hidden=(16,), critic_hidden=(16,),
                   critic_input="state")  # fmt: skip
    return mx.Settings("simple_spread", 200, 32, 4, 2, 0, 10, 90_000, learner, out, robust=robust)


def test_robust_overrides_reach_the_config_and_bad_ones_are_one_line() -> None:
    over = mx.parse_robust_overrides(["nature_lr=3e-5", 'nature_target="replay"'])
    assert over == {"nature_lr": 3e-5, "nature_target": "replay"}
    env = mx.make_env("simple_spread", "robust")
    lrn = mx.build("robust", env, 0, _settings("", **over))
    assert lrn.config.nature_lr == 3e-5 and lrn.config.nature_target == "replay"
    for bad, msg in (("nature_lrr=1", "not a settable field"), ("nature_target=replay", "TOML"),
                     ("nature_lr", "KEY=VALUE"), ("seed=3", "not a settable field")):  # fmt: skip
        with pytest.raises(SystemExit, match=msg):
            mx.parse_robust_overrides([bad])


def test_diagnosis_measures_the_term_critic_and_a_nature_inside_the_set() -> None:
    env = mx.make_env("simple_spread", "robust")
    lrn = mx.build("robust", env, 0, _settings(""))
    assert isinstance(lrn, RobustMADDPG)
    train(lrn, env, 300)
    play = MPETerms("simple_spread", **mx.ENV_KW["simple_spread"])
    data = rd.record(lrn, play, 2, 5, explore=False)
    assert data["x"].shape[0] == data["a"].shape[0] == 50
    again = rd.record(lrn, play, 2, 5, explore=False)
    assert np.array_equal(data["a"], again["a"])  # deterministic actors, same episodes
    rep = rd.diagnose(lrn, play, data)
    for row in rep.values():
        nat = row["nature"]
        # A nature inside the set never charges less than the exact worst case.
        assert nat["charged_per_step"] >= nat["exact_worst_per_step"] - 1e-9
        assert nat["gap_to_exact_pct"] >= -1e-6
        assert sum(nat["exact_vertex_share"].values()) == pytest.approx(1.0)
        cover = row["term_critic"]["cover"]
        assert cover["rmse"] >= abs(cover["bias"]) and cover["mean_term"] < 0


def test_the_robust_learner_can_start_from_the_maddpg_actors_of_a_run(tmp_path) -> None:
    s = _settings(str(tmp_path))
    with pytest.raises(SystemExit, match="train that MADDPG run first"):
        mx.start_from_maddpg_actors(
            mx.build("robust", mx.make_env("simple_spread", "robust"), 0, s), tmp_path, 0, s
        )
    mx.train_job("maddpg", 0, s)
    nominal = mx.MADDPG.from_checkpoint(
        tmp_path / "maddpg_s0" / "final.pt", mx.make_env("simple_spread")
    )
    warm = mx.build("robust", mx.make_env("simple_spread", "robust"), 0, s)
    mx.start_from_maddpg_actors(warm, tmp_path, 0, s)
    obs, _ = mx.make_env("simple_spread").reset(seed=3)
    got, want = warm.act(obs), nominal.act(obs)
    assert all(np.array_equal(got[a], want[a]) for a in want)


def test_bad_remedy_values_stop_the_experiment_before_it_writes(tmp_path, monkeypatch) -> None:
    out = tmp_path / "run"
    exact_annealed = ["--nature-mode", "exact", "--robust", "nature_lr_final=1e-3",
                      "--robust", "nature_lr_updates=10"]  # fmt: skip
    for argv, msg in ((["--robust", "nature_lr=-1"], "nature_lr must be > 0"),
                      (["--robust", "nature_lr_final=1e-3"], "needs nature_lr_updates >= 1"),
                      (exact_annealed, "'exact' has no network"),
                      (["--robust", "nature_temperature=0"], "nature_temperature must be > 0"),
                      (["--init-actors-from", str(tmp_path / "none")], "no such run")):  # fmt: skip
        monkeypatch.setattr("sys.argv", ["mpe_experiment", *argv, "--out", str(out)])
        with pytest.raises(SystemExit, match=msg):
            mx.main()
        assert not out.exists()


def test_diagnosis_of_a_soft_min_nature_charges_within_its_temperature_bound() -> None:
    env = mx.make_env("simple_spread", "robust")
    tau = 0.2
    s = _settings("", nature_temperature=tau)
    s.nature_mode = "soft_min"
    lrn = mx.build("robust", env, 0, s)
    assert isinstance(lrn, RobustMADDPG) and lrn.config.nature_mode == "soft_min"
    train(lrn, env, 300)
    play = MPETerms("simple_spread", **mx.ENV_KW["simple_spread"])
    data = rd.record(lrn, play, 2, 5, explore=False)
    rep = rd.diagnose(lrn, play, data)
    for agent, row in rep.items():
        nat = row["nature"]
        assert nat["charged_per_step"] >= nat["exact_worst_per_step"] - 1e-9
        # Against the term critic's own values the soft-min pays at most tau * log(3) per
        # step over the worst vertex; against the realised terms it is a mixture of them.
        ws = mx.weight_sets("simple_spread", play.possible_agents)[agent]
        x = torch.from_numpy(data["x"])
        with torch.no_grad():
            pred = lrn.term_critics[agent]([x], torch.from_numpy(data["a"])).double().numpy()
        _, soft = ws.soft_worst_case(pred, tau)
        _, worst = ws.worst_case(pred)
        assert np.all(soft <= worst + tau * np.log(3) + 1e-9) and np.all(soft >= worst - 1e-9)
