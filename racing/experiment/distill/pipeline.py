"""One ``race train`` of a camera preset: its state teacher, the camera student, an evaluation.

A camera preset with a ``[teacher]`` table (:mod:`racing.experiment.config.pipeline_tables`)
runs three phases into one run directory::

    RUN/teacher/       the teacher's own run directory (``race train`` of teacher.preset);
                       absent when teacher.run names a trained teacher
    RUN/pipeline.toml  this preset, resolved, with its [teacher] and [distill] (the resume's)
    RUN/config.toml    the student's config (the same less [teacher] and [distill])
    RUN/checkpoints/   the student's DAgger rounds (last.pt, best.pt): RUN is the student run,
    RUN/metrics.csv    so ``race eval RUN``, ``--video``, ``race export RUN`` and
    RUN/run.json       ``race train --init-from RUN`` work on it as on any run; run.json
                       also holds each phase's wall-clock and CPU seconds ("phases")
    RUN/eval/eval.json the final evaluation: random starts, ``eval.seed``, ``eval.episodes``
    RUN/pipeline.json  the phases so far (the resume reads it)

The teacher trains in one session, validated as it goes
(:mod:`racing.experiment.distill.teacher_validation`): every ``teacher.check_every``
steps its policy drives ``teacher.check_episodes`` random-start episodes of their own,
and once ``teacher.check_times`` validations in a row lap at least
``teacher.check_laps_pct`` percent with at most ``teacher.check_crashes`` crashes (and,
racing bots, win at least ``teacher.check_wins_pct`` percent) the teacher stops (else
at its budget, and its best validated policy is distilled): a teacher that laps at
90,000 steps is not trained to 240,000. The validations' seeds never meet the final
evaluation's, so the episodes that chose when to stop do not score the result.

The student's DAgger rounds can be validated the same way (``distill.check_episodes``:
:mod:`racing.experiment.distill.student_validation`): each round from
``distill.check_from`` on drives the same random starts of its own, and the run's
student is the round that ranks best, not simply the last.

Resume (``race train --resume --out RUN``, after Ctrl-C or kill -9): a finished phase
is kept; an interrupted teacher resumes from its last checkpoint (``race train
--resume`` of RUN/teacher); an interrupted student phase restarts from its
beginning (DAgger keeps its dataset in memory, so it cannot continue mid-way; its
rounds are minutes, the teacher's phase is kept). Wall-clock and CPU seconds of
every session of a phase add up.

Everything that can be checked is checked before anything is written: the run
directory, the teacher (its preset or run must load, and it must see what the
student needs: :func:`~racing.experiment.distill.pairs.check_pair`, same stage and
race), the DAgger settings.
"""

from __future__ import annotations

import json
import os
import resource
import shutil
import time
from collections.abc import Callable, Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from racing.experiment.config.presets import PresetError, dump_toml, load_preset
from racing.experiment.distill.pairs import check_pair
from racing.experiment.distill.student_run import distill_run, teacher_checkpoint
from racing.experiment.distill.student_validation import StudentValidation
from racing.experiment.distill.teacher_validation import TeacherValidation, validation_seed
from racing.experiment.runs.env_factory import make_eval_env
from racing.experiment.runs.eval_episodes import eval_scalars, run_evaluation
from racing.experiment.runs.learner_factory import restore_learner
from racing.experiment.runs.run_dir import RUN_ENTRIES, RunPaths, check_writable_path, write_text
from racing.experiment.runs.train_loop import train_run
from robust_marl.algos.distill import DAggerConfig

PHASES = ("teacher", "student", "eval")


@dataclass
class PipelineSummary:
    """What ``race train`` prints after a pipeline: status, phases, the final evaluation."""

    run_dir: Path
    status: str
    phases: dict[str, Any]
    final_eval: dict[str, float]
    signum: int | None


def pipeline_file(run_dir: Path) -> Path:
    """The phases so far."""
    return Path(run_dir) / "pipeline.json"


def pipeline_config(run_dir: Path) -> Path:
    """The pipeline's resolved preset (the student's config.toml lacks its [teacher])."""
    return Path(run_dir) / "pipeline.toml"


def teacher_config(config: Mapping[str, Any]) -> dict[str, Any]:
    """The resolved config of the teacher preset of ``config``'s ``[teacher]`` table,
    with ``config``'s seed: ``race train --seed 3`` of a pipeline trains another teacher
    as well as another student (the training seeds of a figure must not share one)."""
    t = config["teacher"]
    sets = [*(["train.total_steps=" + str(t["total_steps"])] if t["total_steps"] else []),
            *t["set"]]  # fmt: skip
    try:
        t_config = load_preset(t["preset"], sets, int(config["seed"]))
    except PresetError as exc:
        raise PresetError(f"teacher.preset {t['preset']!r}: {exc}") from exc
    if t_config.get("teacher"):
        raise PresetError(f"teacher.preset {t['preset']!r} is itself a pipeline (it has [teacher])")
    return t_config


def dagger_config(config: Mapping[str, Any]) -> DAggerConfig:
    """The DAgger settings of ``config``'s ``[distill]`` table."""
    d = config["distill"]
    return DAggerConfig(
        iterations=int(d["iterations"]),
        steps_per_iteration=int(d["steps"]) // int(d["iterations"]),
        beta0=float(d["beta0"]),
        beta_decay=float(d["beta_decay"]),
        updates_per_sample=float(d["updates_per_sample"]),
        batch_size=int(d["batch_size"]),
        lr=float(d["lr"]),
        seed=int(config["seed"]),
        fit_threads=int(d["fit_threads"]),
        fit_every=int(d["fit_every"]),
        average_rounds=int(d["average_rounds"]),
        action_noise=float(d["action_noise"]),
        aux_weight=float(d["aux_weight"]),
        loss=str(d["loss"]),
    )


def check_teacher(config: Mapping[str, Any]) -> dict[str, Any]:
    """The teacher's config, checked against the student; one line for a bad teacher."""
    t = config["teacher"]
    if t["run"]:
        cfg_path, _ = teacher_checkpoint(t["run"])
        t_config = load_preset(cfg_path)
        where = f"teacher run {t['run']}"
    else:
        t_config = teacher_config(config)
        where = f"teacher preset {t['preset']!r}"
    try:
        check_pair(t_config, config)
    except PresetError as exc:
        raise PresetError(f"{config['name']}: {where} cannot teach this student: {exc}") from exc
    if float(t["check_wins_pct"]) > 0 and not t_config["env"].get("bots"):
        raise PresetError(
            f"{config['name']}: teacher.check_wins_pct = {t['check_wins_pct']} needs a race "
            f"against bots (env.bots), and {where}'s has none: set it to 0"
        )
    if t["preset"] and t["check_every"]:
        checks = -(-int(t_config["train"]["total_steps"]) // int(t["check_every"]))
        first, last = validation_seed(t, 0), validation_seed(t, checks) - 1
        e_first = int(config["eval"]["seed"])
        e_last = e_first + int(config["eval"]["episodes"]) - 1
        if first <= e_last and e_first <= last:
            raise PresetError(
                f"{config['name']}: the teacher's validation episodes (seeds {first}-{last}, "
                f"{checks} validations of teacher.check_episodes) overlap the final "
                f"evaluation's (eval.seed {e_first}-{e_last}): move teacher.check_seed"
            )
    return t_config


@contextmanager
def timed(record: dict[str, Any]) -> Iterator[None]:
    """Add this session's wall-clock and CPU seconds (this process and its children:
    env subprocesses count) and the load average around it to a phase's record."""
    wall0, cpu0 = time.perf_counter(), time.process_time()
    kids0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    load0 = os.getloadavg()[0]
    try:
        yield
    finally:
        kids = resource.getrusage(resource.RUSAGE_CHILDREN)
        cpu = time.process_time() - cpu0 + (kids.ru_utime - kids0.ru_utime)
        cpu += kids.ru_stime - kids0.ru_stime
        record["wall_s"] = round(record.get("wall_s", 0.0) + time.perf_counter() - wall0, 2)
        record["cpu_s"] = round(record.get("cpu_s", 0.0) + cpu, 2)
        record["sessions"] = int(record.get("sessions", 0)) + 1
        record.setdefault("load_average_1min", []).append(
            [round(load0, 2), round(os.getloadavg()[0], 2)]
        )


class _State:
    """RUN/pipeline.json: the phases so far, written after every change."""

    def __init__(self, path: Path, data: dict[str, Any]) -> None:
        self.path, self.data = path, data

    @property
    def phases(self) -> dict[str, dict[str, Any]]:
        return self.data["phases"]

    def save(self) -> None:
        write_text(self.path, json.dumps(self.data, indent=2) + "\n")


def pipeline_run(
    config: dict[str, Any],
    run_dir: Path,
    *,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool = True,
    say: Callable[[str], None] = print,
) -> PipelineSummary:
    """Teacher, camera student and final evaluation of ``config`` into ``run_dir``
    (see the module docstring)."""
    run = RunPaths(run_dir)
    t_config = check_teacher(config)
    dcfg = dagger_config(config)
    check_writable_path(run.root, "--out", is_dir=True)
    state_path = pipeline_file(run.root)
    if resume:
        if not state_path.is_file():
            raise PresetError(f"--resume: {run.root} holds no camera pipeline (no pipeline.json)")
        state = _State(state_path, json.loads(state_path.read_text()))
    else:
        if (state_path.is_file() or run.checkpoint.is_file()) and not overwrite:
            raise PresetError(
                f"{run.root} already holds a run; continue it with --resume, "
                "or pick another --out, or start over with --overwrite"
            )
        if overwrite:
            for name in (*RUN_ENTRIES, "teacher", state_path.name, "pipeline.toml"):
                path = run.root / name
                if path.is_dir():
                    shutil.rmtree(path)
                elif path.exists():
                    path.unlink()
        run.root.mkdir(parents=True, exist_ok=True)
        write_text(pipeline_config(run.root), dump_toml(config))
        state = _State(state_path, {"phases": {p: {"status": "pending"} for p in PHASES}})
        state.save()
    phases = state.phases

    def phase_say(name: str) -> Callable[[str], None]:
        n = PHASES.index(name) + 1
        return lambda text: say(f"[{n}/{len(PHASES)} {name}] {text}")

    # 1. The teacher.
    rec = phases["teacher"]
    if config["teacher"]["run"]:
        t_ckpt = teacher_checkpoint(config["teacher"]["run"])[1]
        rec.update(status="finished", run=str(config["teacher"]["run"]), checkpoint=str(t_ckpt))
        state.save()
    elif rec["status"] != "finished":
        rec["status"] = "running"
        state.save()
        with timed(rec):
            signum = _train_teacher(t_config, config["teacher"], run.root / "teacher", rec,
                                    state, progress, phase_say("teacher"))  # fmt: skip
        if signum is not None:
            rec["status"] = "interrupted"
            state.save()
            return PipelineSummary(run.root, "interrupted", phases, {}, signum)
        rec["status"] = "finished"
        state.save()
    t_ckpt = Path(rec["checkpoint"])

    # 2. The camera student (DAgger); an unfinished one starts again.
    rec = phases["student"]
    if rec["status"] != "finished":
        restart = rec["status"] != "pending"
        rec["status"] = "running"
        state.save()
        if restart:
            phase_say("student")("restarting DAgger from its first round")
        with timed(rec):
            summary = distill_run(t_ckpt, config, run.root, dcfg, overwrite=restart,
                                  say=phase_say("student"),
                                  validation=StudentValidation.from_table(config["distill"]))  # fmt: skip
        rec.update(status="finished", env_steps=summary.env_steps,
                   dataset_size=summary.dataset_size, last_eval=summary.last_eval)  # fmt: skip
        if summary.validation is not None:
            rec["validation"] = summary.validation
        state.save()

    # 3. The final evaluation: random starts, eval.seed (never a validation's seed).
    rec = phases["eval"]
    if rec["status"] != "finished":
        rec["status"] = "running"
        state.save()
        with timed(rec):
            scalars = final_evaluation(config, run, phase_say("eval"))
        rec.update(status="finished", summary=scalars)
        state.save()
    _record_phases(run, phases)
    return PipelineSummary(run.root, "finished", phases, phases["eval"]["summary"], None)


def _train_teacher(
    t_config: dict[str, Any],
    table: Mapping[str, Any],
    t_dir: Path,
    rec: dict[str, Any],
    state: _State,
    progress: bool,
    say: Callable[[str], None],
) -> int | None:
    """Train the teacher into ``t_dir``, validated as it goes when ``check_every`` is set
    (:class:`TeacherValidation`); the signal that stopped it, or None once it is done
    (``rec["checkpoint"]``: the teacher to distil)."""
    resume = RunPaths(t_dir).checkpoint.is_file()
    budget = int(t_config["train"]["total_steps"])
    if not table["check_every"]:
        say(f"training the teacher for {budget:,} steps")
        summary = train_run(t_config, t_dir, resume=resume, progress=progress, say=say)
        if summary.signum is None:
            rec.update(checkpoint=str(teacher_checkpoint(t_dir)[1]), steps=summary.global_step)
        return summary.signum
    checks: list[dict[str, Any]] = rec.setdefault("checks", [])
    validated = RunPaths(t_dir).checkpoint.with_name("validated.pt")
    best = RunPaths(t_dir).checkpoint.with_name("best_validated.pt")
    validation = TeacherValidation(t_config, table, checks, state.save, validated, best, say)
    say(f"training the teacher, validated every {int(table['check_every']):,} of at most "
        f"{budget:,} steps")  # fmt: skip
    summary = train_run(t_config, t_dir, resume=resume, progress=progress, say=say,
                        callbacks=[validation])  # fmt: skip
    if summary.signum is not None:
        return summary.signum
    if validation.passed_at is not None:
        rec.update(checkpoint=str(validated), steps=validation.passed_at, stopped_early=True)
    elif validation.best_step is not None and best.is_file():
        rec.update(checkpoint=str(best), steps=summary.global_step, stopped_early=False,
                   best_validation_step=validation.best_step)  # fmt: skip
    else:
        rec.update(checkpoint=str(teacher_checkpoint(t_dir)[1]), steps=summary.global_step,
                   stopped_early=False)  # fmt: skip
    return None


def final_evaluation(config: Mapping[str, Any], run: RunPaths, say: Callable[[str], None]) -> Any:
    """``race eval RUN --random-start``: the student's last checkpoint on ``eval.episodes``
    random starts of ``eval.seed``; writes RUN/eval/eval.json."""
    cfg = {**config, "eval": {**config["eval"], "random_start": True}}
    episodes, seed = int(cfg["eval"]["episodes"]), int(cfg["eval"]["seed"])
    env = make_eval_env(cfg)
    try:
        learner = restore_learner(cfg, run.checkpoint, env)
        result = run_evaluation(learner, env, episodes, seed, str(cfg["env"]["observation"]))
    finally:
        env.close()
    result.extra = {"checkpoint": str(run.checkpoint), "config": str(run.config),
                    "global_step": int(learner.global_step), "seed": seed,
                    "random_start": True, "opponents": []}  # fmt: skip
    out = run.eval_dir / "eval.json"
    out.parent.mkdir(parents=True, exist_ok=True)
    result.write_json(out)
    say(f"{episodes} random-start episodes (seed {seed}):\n{result.table()}\njson: {out}")
    return eval_scalars(result)


def _record_phases(run: RunPaths, phases: Mapping[str, Any]) -> None:
    """The student's run.json, with every phase's time and the final evaluation."""
    record = json.loads(run.status.read_text()) if run.status.is_file() else {}
    record["made_by"] = "camera_pipeline"
    record["phases"] = {
        name: {k: v for k, v in rec.items() if k != "status"} for name, rec in phases.items()
    }
    record["wall_s"] = round(sum(float(p.get("wall_s", 0.0)) for p in phases.values()), 2)
    record["cpu_s"] = round(sum(float(p.get("cpu_s", 0.0)) for p in phases.values()), 2)
    record["final_eval"] = phases["eval"].get("summary", {})
    write_text(run.status, json.dumps(record, indent=2) + "\n")
