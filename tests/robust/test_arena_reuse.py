"""The arena experiment's remedies (``--robust KEY=VALUE``) and its robust-only runs
(``--reuse-from RUN``: every other method's jobs linked from an earlier run)."""

from __future__ import annotations

import json
from pathlib import Path
from types import ModuleType

import pytest

from racing import make_env
from robust_marl.errors import ConfigError
from robust_marl.robust.learner import RobustMADDPG

#: A whole experiment in seconds: 1 seed, 60 env steps, 2 test episodes of 20 steps.
TINY = ["--seeds", "1", "--steps", "60", "--learning-starts", "30", "--episode-steps", "20",
        "--eval-episodes", "2", "--nature-episodes", "1", "--nature-steps", "5", "--hidden", "16",
        "--batch-size", "16", "--jobs", "1", "--log-every", "30"]  # fmt: skip


#: An exact nature (no network) given a schedule for the network's rate.
EXACT_ANNEALED = ["--robust", "nature_mode='exact'", "--robust", "nature_lr_final=1e-3",
                  "--robust", "nature_lr_updates=10"]  # fmt: skip


def load_tool() -> ModuleType:
    from experiments import robust_experiment

    return robust_experiment


def run(rx: ModuleType, monkeypatch: pytest.MonkeyPatch, *argv: str) -> None:
    monkeypatch.setattr("sys.argv", ["robust_experiment", *argv])
    rx.main()


def tiny_settings(rx: ModuleType, out: str, **robust: object) -> object:
    return rx.Settings(
        rx.read_preset(), steps=60, batch_size=16, hidden=16, learning_starts=30,
        episode_steps=20, eval_episodes=2, nature_episodes=1, nature_steps=5,
        eval_seed=50_000, log_every=30, out=out, robust=robust,
    )  # fmt: skip


def test_robust_overrides_reach_the_robust_learner_only() -> None:
    rx = load_tool()
    over = rx.robust_overrides.parse_robust_overrides(
        ["nature_lr=3e-5", 'nature_target="replay"'], rx.FIXED_ROBUST_FIELDS
    )
    assert over == {"nature_lr": 3e-5, "nature_target": "replay"}
    s = tiny_settings(rx, "", **over)
    cfg = rx.learner_config("robust", 0, s)
    assert cfg.nature_lr == 3e-5 and cfg.nature_target == "replay"
    # The rest is the preset's with this run's budget, as without overrides.
    plain = rx.learner_config("robust", 0, tiny_settings(rx, ""))
    assert plain.nature_lr == rx.read_preset()["learner"]["nature_lr"] != 3e-5
    assert cfg.batch_size == plain.batch_size == 16 and cfg.term_critic_hidden == (16, 16)
    # MADDPG has no nature: its config is the same with or without them.
    bare = tiny_settings(rx, "")
    assert rx.learner_config("maddpg", 0, s) == rx.learner_config("maddpg", 0, bare)


@pytest.mark.parametrize(
    ("item", "msg"),
    [
        ("nature_lrr=1", "not a settable field"),
        ("batch_size=3", "not a settable field"),  # shared by every method: --batch-size
        ("uncertainty={}", "not a settable field"),  # the arenas every method is scored in
        ("nature_target=replay", "not a TOML value"),
        ("nature_lr", "expected KEY=VALUE"),
    ],
)
def test_a_bad_override_is_one_line(item: str, msg: str) -> None:
    rx = load_tool()
    with pytest.raises(SystemExit, match=msg) as err:
        rx.robust_overrides.parse_robust_overrides([item], rx.FIXED_ROBUST_FIELDS)
    assert "\n" not in str(err.value)


@pytest.mark.parametrize(
    ("argv", "msg"),
    [
        (["--robust", "nature_lr=-1"], "--robust: RobustMADDPGConfig.nature_lr must be > 0"),
        (["--robust", "nature_lr_final=1e-3"], "needs nature_lr_updates >= 1"),
        (EXACT_ANNEALED, "'exact' has no network"),
        (["--robust", "seed=1"], "not a settable field"),
        (["--reuse-from", "no/such/run"], "--reuse-from no/such/run: no such run directory"),
        (
            ["--methods", "maddpg", "mappo"],
            "--methods: unknown mappo; the methods are maddpg, robust, arena_progress_heavy",
        ),
    ],
)
def test_bad_options_stop_the_experiment_before_it_writes(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, argv: list[str], msg: str
) -> None:
    rx = load_tool()
    out = tmp_path / "run"
    with pytest.raises(SystemExit, match=msg) as err:
        run(rx, monkeypatch, *TINY, *argv, "--out", str(out))
    assert "\n" not in str(err.value)
    assert not out.exists()


def test_methods_trains_and_reports_only_the_methods_named(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rx = load_tool()
    out = tmp_path / "run"
    run(rx, monkeypatch, *TINY, "--methods", "robust", "maddpg", "--out", str(out))
    assert sorted(p.name for p in out.iterdir() if p.is_dir()) == ["maddpg_s0", "robust_s0"]
    report = json.loads((out / "results.json").read_text())
    # The methods' own order, whatever the order named; robust is the reference.
    assert list(report["summary"]["methods"]) == ["maddpg", "robust"]
    assert list(report["summary"]["paired"]) == ["maddpg"]
    assert "robust − maddpg" in (out / "table.md").read_text()


def test_a_linked_job_is_never_trained_into(tmp_path: Path) -> None:
    rx = load_tool()
    (tmp_path / "earlier" / "maddpg_s0").mkdir(parents=True)
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "maddpg_s0").symlink_to("../earlier/maddpg_s0")
    with pytest.raises(ConfigError, match="links to another run's job"):
        rx.train_job("maddpg", 0, tiny_settings(rx, str(tmp_path / "run")))
    assert list((tmp_path / "earlier" / "maddpg_s0").iterdir()) == []


def files_of(run: Path) -> dict[str, bytes]:
    """Every file under ``run`` with its bytes (links not followed: the run's own files)."""
    return {str(p.relative_to(run)): p.read_bytes() for p in run.rglob("*") if p.is_file()}


@pytest.mark.slow
def test_a_robust_only_run_links_the_other_jobs_and_reports_them_all(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    rx = load_tool()
    earlier, out = tmp_path / "earlier", tmp_path / "slow"
    run(rx, monkeypatch, *TINY, "--cross-play", "--out", str(earlier))
    before = files_of(earlier)
    reuse = [*TINY, "--cross-play", "--robust", "nature_lr=3e-5", "--reuse-from", str(earlier)]
    run(rx, monkeypatch, *reuse, "--out", str(out))
    others = ["maddpg", "arena_progress_heavy", "arena_center_heavy", "arena_collision_averse"]
    for m in others:  # linked, not trained: the earlier run's own job
        job = rx.job_dir(out, m, 0)
        assert job.is_symlink() and job.resolve() == rx.job_dir(earlier, m, 0).resolve()
    robust = rx.job_dir(out, "robust", 0)
    assert robust.is_dir() and not robust.is_symlink()
    env = make_env("multicar", **rx.env_options(tiny_settings(rx, str(out))))
    assert RobustMADDPG.from_checkpoint(robust / "final.pt", env).config.nature_lr == 3e-5
    env.close()
    # Cross-play: pairs without the robust learner linked, those with it played here.
    for pair in ("maddpg~arena_center_heavy", "arena_progress_heavy~maddpg"):
        assert (out / "cross" / f"{pair}_s0").is_symlink()
    for pair in ("robust~maddpg", "maddpg~robust", "arena_center_heavy~robust"):
        job = out / "cross" / f"{pair}_s0"
        assert job.is_dir() and not job.is_symlink() and (job / "result.json").is_file()
    # The earlier run is untouched.
    assert files_of(earlier) == before
    # The report holds every method and every pair; the linked ones score as they did.
    report = json.loads((out / "results.json").read_text())
    old = json.loads((earlier / "results.json").read_text())
    assert set(report["summary"]["methods"]) == {"robust", *others}
    for m in others:
        assert report["summary"]["methods"][m] == old["summary"]["methods"][m]
    assert len(report["cross_play"]["methods"]) == 20
    pair = "maddpg~arena_center_heavy"
    assert report["cross_play"]["methods"][pair] == old["cross_play"]["methods"][pair]
    assert report["meta"]["settings"]["robust"] == {"nature_lr": 3e-5}
    assert report["meta"]["settings"]["reuse_from"] == str(earlier)
    # Run again: it resumes over the links, trains nothing and still reports every method.
    made = (robust / "result.json").stat().st_mtime_ns
    run(rx, monkeypatch, *reuse, "--out", str(out))
    assert (robust / "result.json").stat().st_mtime_ns == made
    assert files_of(earlier) == before
    # --summarise-only reads the linked jobs too.
    run(rx, monkeypatch, *reuse, "--summarise-only", "--out", str(out))
    again = json.loads((out / "results.json").read_text())
    assert again["summary"] == report["summary"]
    # A run whose settings differ, or that asks for seeds the earlier run lacks, or whose
    # job folder is its own, is one line and writes nothing.
    for argv, msg in (
        ([*reuse, "--hidden", "32"], "settings.hidden is 32 here, 16 there"),
        ([*reuse, "--seeds", "2"], "has no finished job maddpg_s1"),
    ):
        new = tmp_path / "new"
        with pytest.raises(SystemExit, match=msg) as err:
            run(rx, monkeypatch, *argv, "--out", str(new))
        assert "\n" not in str(err.value) and not new.exists()
    own = tmp_path / "own"
    (own / "maddpg_s0").mkdir(parents=True)
    with pytest.raises(SystemExit, match="already exists and is not a link"):
        run(rx, monkeypatch, *reuse, "--out", str(own))
    assert sorted(p.name for p in own.iterdir()) == ["maddpg_s0"]
