"""``race distill``: a camera student from a state-trained run, by DAgger.

The teacher is a single-car PPO run that learned from the state vector (with
box features for stage 1), or a multi-agent run on the state vector (stage 3's
MADDPG / MATD3 / MAPPO / robust MADDPG): then every car gets a camera student
taught by its own car's actor (:mod:`racing.experiment.distill.multi_car`). The
student drives the teacher's race from its own camera; the teacher labels every state the student visits (it reads the
privileged state of the same env step); the student regresses onto all labels
gathered so far (:mod:`robust_marl.algos.distill`). The student is a normal
run directory (``config.toml`` with ``env.observation = "camera"``,
``checkpoints/last.pt`` and ``best.pt``, ``metrics.csv``, ``run.json``), so
``race eval``, ``--video`` and ``--init-from`` work on it and PPO can fine-tune it.

A single-car student is a PPO learner of the student config. With ``learner.critic_obs =
"state"`` (the camera presets) its value function reads the same state vector
and box features as the teacher's, so it starts from the teacher's value head:
RL fine-tuning then begins with a critic that already knows the race.
"""

from __future__ import annotations

import copy
import json
import shutil
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from racing.experiment.config.pipeline_tables import without_pipeline
from racing.experiment.config.presets import dump_toml, load_preset
from racing.experiment.distill.multi_car import derive_student, multicar_setup
from racing.experiment.distill.pair_setup import PairInputs
from racing.experiment.distill.pairs import check_pair, is_multi_agent
from racing.experiment.distill.single_car import single_car_setup
from racing.experiment.distill.student_validation import StudentValidation
from racing.experiment.runs.env_factory import make_eval_env
from racing.experiment.runs.eval_episodes import eval_scalars, run_evaluation
from racing.experiment.runs.plots import plot_curve
from racing.experiment.runs.run_dir import CsvLog, RunPaths, best_or_last, prepare_run_dir
from robust_marl.algos.distill import DAggerConfig, RoundReport, dagger

#: The student's camera when the student config is derived from the teacher's.
DEFAULT_STUDENT_ENV: dict[str, Any] = {
    "observation": "camera",
    "camera": {"width": 64, "height": 48},
    "frame_stack": 2,
}


@dataclass
class DistillSummary:
    """What ``race distill`` reports: the run, env steps, time, dataset size and bytes, evals."""

    run_dir: Path
    env_steps: int
    seconds: float
    dataset_size: int
    dataset_bytes: int
    last_eval: dict[str, float]
    best_eval: dict[str, float]
    #: The rounds' validations and the round chosen (None: the student is the last round).
    validation: dict[str, Any] | None = None


def teacher_checkpoint(path: str | Path) -> tuple[Path, Path]:
    """(config, checkpoint) of a teacher: the checkpoint file given; or, of a run
    directory, the policy a camera pipeline's validations chose (``validated.pt``, the
    one that passed them, else ``best_validated.pt``, the best of them), else the run's
    best evaluated checkpoint (a few episodes each), else its last. So ``--teacher
    RUN/teacher`` reuses the very teacher that RUN's student was distilled from."""
    config, checkpoint = best_or_last(path)
    if Path(path).is_dir():
        for name in ("validated.pt", "best_validated.pt"):
            chosen = RunPaths(Path(path)).checkpoint.with_name(name)
            if chosen.is_file():
                return config, chosen
    return config, checkpoint


def student_config(teacher: Mapping[str, Any], preset: str | None, overrides: list[str],
                   seed: int | None) -> dict[str, Any]:  # fmt: skip
    """The student's resolved config: ``preset`` (plus overrides), or the teacher's
    own config seen through a 64x48 camera with a privileged value function."""
    if preset is not None:
        config = load_preset(preset, overrides, seed)
    elif is_multi_agent(teacher):
        config = load_preset_dict(derive_student(teacher, DEFAULT_STUDENT_ENV), overrides, seed)
    else:
        base = copy.deepcopy(dict(teacher))
        base["env"] = {**base["env"], **DEFAULT_STUDENT_ENV}
        base["learner"] = {**base["learner"], "critic_obs": "state"}
        base["name"] = f"{teacher['name']}_camera"
        base["description"] = f"camera student of {teacher['name']} (race distill)"
        base["train"] = {**base["train"], "eval_random_start": True}
        config = load_preset_dict(base, overrides, seed)
    check_pair(teacher, config)
    return config


def load_preset_dict(config: Mapping[str, Any], overrides: list[str], seed: int | None) -> Any:
    """A config dict validated as a preset (through a temporary TOML file)."""
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "student.toml"
        path.write_text(dump_toml(config))
        return load_preset(path, overrides, seed)


def distill_run(
    teacher_path: str | Path,
    config: dict[str, Any],
    run_dir: Path,
    dcfg: DAggerConfig,
    *,
    init_from: str | Path | None = None,
    overwrite: bool = False,
    say: Callable[[str], None] = print,
    validation: StudentValidation | None = None,
) -> DistillSummary:
    """Distil the teacher at ``teacher_path`` into a camera student run at ``run_dir``;
    ``init_from`` (a student run or checkpoint) continues from that student's
    network instead of a fresh one (a new dataset, gathered where it drives).
    ``validation``: the rounds it validates choose the run's student (``last.pt`` and
    ``best.pt``; :mod:`racing.experiment.distill.student_validation`); without, the
    student (``last.pt`` and ``best.pt`` alike) is the last round."""
    t_cfg_path, t_ckpt = teacher_checkpoint(teacher_path)
    t_config = load_preset(t_cfg_path)
    config = without_pipeline(config)  # the student run is a plain camera run
    check_pair(t_config, config)
    run = RunPaths(run_dir)
    prepare_run_dir(run, resume=False, overwrite=overwrite)
    run.config.write_text(dump_toml(config))
    episodes: list[dict[str, float]] = []
    make = multicar_setup if is_multi_agent(t_config) else single_car_setup
    setup = make(PairInputs(config, t_config, t_ckpt, dcfg, episodes, init_from))
    check_env = None
    if validation is not None:
        check_env = make_eval_env({**config, "eval": {**config["eval"], "random_start": True}})
    try:
        student = setup.student
        say(
            f"teacher {t_ckpt} (step {setup.teacher_step:,}); "
            f"student starts with its {', '.join(setup.copied)}"
        )
        log = CsvLog(run.metrics)
        n_eval = int(config["train"]["eval_episodes"])
        eval_seed = int(config["eval"]["seed"])
        state: dict[str, Any] = {"steps": 0, "rows": 0, "best_eval": {},
                                 "last_eval": {}, "best_step": -1, "size": 0,
                                 "bytes": 0}  # fmt: skip
        t0 = time.perf_counter()

        def on_round(r: RoundReport) -> None:
            state["steps"] += r.env_steps // setup.streams_per_step
            state["rows"] += r.env_steps
            state["size"], state["bytes"] = r.dataset_size, r.dataset_bytes
            student.global_step = state["steps"]
            new, episodes[:] = list(episodes), []
            row: dict[str, float] = {
                "global_step": float(state["steps"]),
                "time": time.perf_counter() - t0,
                "distill/iteration": float(r.iteration),
                "distill/beta": r.beta,
                "distill/loss": r.loss,
                "distill/disagreement": r.disagreement,
                "distill/teacher_share": r.teacher_share,
                "distill/fit_wait_s": r.fit_wait_seconds,
                "distill/dataset_size": float(r.dataset_size),
                "distill/dataset_mb": r.dataset_bytes / 2**20,
                "train/steps_per_s": r.env_steps / setup.streams_per_step / max(r.seconds, 1e-9),
            }
            if setup.regressor.auxiliary is not None:
                row["distill/aux_loss"] = r.aux_loss
            if new:
                for key in ("return", "completion_pct", "lap_complete", "crashes", "offtrack"):
                    row[f"train/{key}"] = float(np.mean([e[key] for e in new]))
            result = run_evaluation(student, setup.eval_env, n_eval, eval_seed, "camera")
            scalars = eval_scalars(result)
            row.update({f"eval/{k}": v for k, v in scalars.items()})
            state["last_eval"] = scalars
            setup.before_save()
            student.save(run.checkpoint)
            say(
                f"round {r.iteration} (beta {r.beta:.2f}): {state['steps']:,} steps, "
                f"dataset {r.dataset_size:,} ({r.dataset_bytes / 2**20:.1f} MB), loss {r.loss:.4f}, "
                f"|student - teacher| {r.disagreement:.3f}; eval completion "
                f"{scalars['completion_pct']:.1f}%, laps {scalars['laps_completed_pct']:.0f}%, "
                f"crashes {scalars['crashes']:.0f}"
            )
            if validation is None:
                # Without validations the run's student is its last round, best.pt too:
                # the periodic evaluation's few episodes cannot rank the rounds
                # (docs/results/stage1_student_crashes.md), and --init-from, race export
                # and race eval --best take best.pt.
                state["best_eval"], state["best_step"] = scalars, state["steps"]
                student.save(run.best_checkpoint)
            elif validation.due(r.iteration):
                if validation.check(student, check_env, "camera", r.iteration, state["steps"]):
                    student.save(run.best_checkpoint)
                    state["best_eval"], state["best_step"] = (
                        validation.checks[-1], state["steps"])  # fmt: skip
                v = validation.checks[-1]
                row.update({f"validation/{k}": float(v[k]) for k in scalars if k in v})
                wins = f", wins {v['win_rate_pct']:.0f}%" if "win_rate_pct" in v else ""
                say(
                    f"round {r.iteration} validation: laps {v['laps_completed_pct']:.0f}% of "
                    f"{validation.episodes} random starts{wins}, crashes {v['crashes']:.0f} "
                    f"(best so far: round {validation.best_round})"
                )
            log.write(row)

        stack = int(config["env"]["frame_stack"])
        dagger(setup.env, "camera", setup.teacher, setup.regressor, dcfg, on_round, stack)
        if validation is not None and validation.best_round is not None:
            # The run's student is the round its validations chose.
            shutil.copyfile(run.best_checkpoint, run.checkpoint)
            say(f"the student is round {validation.best_round} (its validation ranks best)")
        seconds = time.perf_counter() - t0
        plot_curve(log.rows, run.curve, f"{config['name']} (distilled from {t_config['name']})")
        record = {
            "status": "finished",
            "made_by": "distill",  # the command that wrote this run
            "global_step": state["steps"],
            "total_steps": state["steps"],
            "car_steps": state["rows"],
            "seconds": round(seconds, 2),
            "seconds_this_session": round(seconds, 2),
            "last_eval": state["last_eval"],
            "last_eval_step": state["steps"],
            "best_eval": state["best_eval"],
            "best_eval_step": state["best_step"],
            "best_checkpoint": str(run.best_checkpoint),
            "checkpoint": str(run.checkpoint),
            "signal": None,
            "teacher": str(t_ckpt),
            "dataset_size": state["size"],
            "dataset_bytes": state["bytes"],
            "distill": asdict(dcfg),
            "validation": validation.record() if validation is not None else None,
        }
        run.status.write_text(json.dumps(record, indent=2) + "\n")
        return DistillSummary(run.root, state["steps"], seconds, state["size"], state["bytes"],
                              state["last_eval"], state["best_eval"],
                              validation.record() if validation is not None else None)  # fmt: skip
    finally:
        setup.close()
        if check_env is not None:
            check_env.close()
