"""A run directory: its paths, finding a run's checkpoint, the metrics CSV, TensorBoard,
preparing the directory for a new, resumed or overwritten run."""

from __future__ import annotations

import csv
import fcntl
import json
import math
import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from racing.errors import RacingError
from racing.experiment.config.presets import PresetError, load_preset, read_toml
from robust_marl.common.checkpoint import load_checkpoint, remove_stale_temporaries


@dataclass(frozen=True)
class RunPaths:
    """The files of one run directory."""

    root: Path

    @property
    def config(self) -> Path:
        """The run's resolved preset (``config.toml``), read by ``--resume`` and ``race eval``."""
        return self.root / "config.toml"

    @property
    def metrics(self) -> Path:
        """The training and evaluation log (``metrics.csv``)."""
        return self.root / "metrics.csv"

    @property
    def checkpoint(self) -> Path:
        """The latest checkpoint, resumed from."""
        return self.root / "checkpoints" / "last.pt"

    @property
    def best_checkpoint(self) -> Path:
        """The best-evaluating checkpoint (``race eval --best``)."""
        return self.root / "checkpoints" / "best.pt"

    @property
    def curve(self) -> Path:
        """The learning-curve plot."""
        return self.root / "learning_curve.png"

    @property
    def status(self) -> Path:
        """``run.json``: finished or interrupted, steps and time, written as a session ends."""
        return self.root / "run.json"

    @property
    def best_record(self) -> Path:
        """``best.json``: score, scalars and step of ``best.pt`` (written after it)."""
        return self.root / "checkpoints" / "best.json"

    @property
    def eval_dir(self) -> Path:
        """Where ``race eval`` writes eval.json and videos by default."""
        return self.root / "eval"

    def exists(self) -> bool:
        """Whether the directory already holds a run (a config or a checkpoint)."""
        return self.config.exists() or self.checkpoint.exists()


def find_run(path: str | Path, best: bool = False) -> tuple[Path, Path]:
    """(config.toml, checkpoint) for a run directory (its last checkpoint, or with
    ``best`` the best evaluated one) or a checkpoint file."""
    p = Path(path)
    if p.is_dir():
        run = RunPaths(p)
        if not run.config.is_file():
            raise PresetError(f"{p}: not a run directory (no config.toml)")
        ckpt = run.best_checkpoint if best else run.checkpoint
        if not ckpt.is_file():
            what = "no evaluated checkpoint" if best else "no checkpoint yet"
            raise PresetError(f"{p}: the run has {what} ({ckpt})")
        return run.config, ckpt
    if p.is_file():
        for d in (p.parent, p.parent.parent):
            if (d / "config.toml").is_file():
                return d / "config.toml", p
        raise PresetError(f"{p}: no config.toml beside the checkpoint or one folder up")
    raise PresetError(f"{p}: no such run directory or checkpoint file")


def best_or_last(path: str | Path) -> tuple[Path, Path]:
    """(config.toml, checkpoint) of a run directory's best evaluated checkpoint if it
    has one, else its last; or of the checkpoint file given (see :func:`find_run`)."""
    p = Path(path)
    if p.is_dir() and RunPaths(p).best_checkpoint.is_file():
        return find_run(p, best=True)
    return find_run(p)


def warm_start_checkpoint(path: str | Path) -> Path:
    """The checkpoint ``--init-from RUN|CKPT`` starts from, in ``race train`` and
    ``race distill`` alike: a run directory's best evaluated checkpoint if it has one
    (else its last), or the checkpoint file itself (a missing or corrupt file is
    reported when it is loaded)."""
    p = Path(path)
    return best_or_last(p)[1] if p.is_dir() else p


def check_warm_start_observation(init_from: str | Path, config: dict[str, Any]) -> None:
    """Refuse ``--init-from`` a run whose policy reads another observation (a camera
    policy into a state run): its networks have other inputs, and loading them would
    fail on the first mismatched parameter's name instead of saying why. A checkpoint
    with no config.toml near it is not checked here (loading compares the shapes)."""
    p = Path(init_from)
    if p.is_dir():
        source = RunPaths(p).config
    else:
        beside = [d / "config.toml" for d in (p.parent, p.parent.parent)]
        source = next((c for c in beside if c.is_file()), beside[0])
    if not source.is_file():
        return
    env = read_toml(source).get("env")
    theirs = env.get("observation") if isinstance(env, dict) else None
    ours = config["env"]["observation"]
    if isinstance(theirs, str) and theirs != ours:
        raise PresetError(
            f"--init-from {init_from}: that run's policy reads observation {theirs!r}, this "
            f"run's reads {ours!r}; --init-from needs the same observation"
        )


class CsvLog:
    """metrics.csv: rows of scalars; a new column rewrites the file with a wider header."""

    def __init__(self, path: Path, keep_until: int | None = None) -> None:
        self.path = path
        self.rows: list[dict[str, float]] = []
        self.columns: list[str] = []
        #: Rows of a resumed log that could not be read (a write cut short, garbage).
        self.dropped = 0
        #: Where the damaged file was kept, when rows were dropped.
        self.damaged: Path | None = None
        if keep_until is not None and path.is_file():
            # Undecodable bytes are replaced, not a UnicodeDecodeError: their rows fail
            # to parse as numbers and are dropped like any damaged row.
            with path.open(newline="", encoding="utf-8", errors="replace") as fh:
                try:
                    for row in csv.DictReader(fh):
                        try:
                            vals = {
                                k: float(v) for k, v in row.items() if k and v not in ("", None)
                            }
                        except (TypeError, ValueError):
                            self.dropped += 1  # a damaged row (a write cut short): drop it
                            continue
                        if "global_step" not in vals:
                            self.dropped += 1
                        elif vals["global_step"] <= keep_until:
                            self.rows.append(vals)
                except csv.Error:
                    self.dropped += 1
            if self.dropped:
                self.damaged = path.with_name(path.name + ".damaged")
                shutil.copyfile(path, self.damaged)
            self._rewrite()
        elif path.exists():
            path.unlink()

    def _rewrite(self) -> None:
        rest = sorted({k for r in self.rows for k in r} - {"global_step", "time"})
        self.columns = ["global_step", "time", *rest]
        tmp = self.path.with_suffix(".csv.tmp")
        try:
            self.path.parent.mkdir(parents=True, exist_ok=True)
            with tmp.open("w", newline="") as fh:
                w = csv.DictWriter(fh, self.columns)
                w.writeheader()
                w.writerows(self.rows)
            tmp.replace(self.path)
        except OSError as exc:
            tmp.unlink(missing_ok=True)
            raise RacingError(f"{self.path}: cannot write ({exc.strerror or exc})") from exc

    def write(self, row: dict[str, float]) -> None:
        """Append a row; a row with new columns rewrites the file with the wider header."""
        self.rows.append(row)
        if set(row) - set(self.columns):
            self._rewrite()
            return
        try:
            with self.path.open("a", newline="") as fh:
                csv.DictWriter(fh, self.columns).writerow(row)
        except OSError as exc:
            raise RacingError(f"{self.path}: cannot write ({exc.strerror or exc})") from exc

    def last_step(self, prefix: str) -> int:
        """The global step of the last row with a ``prefix`` column (-1: none)."""
        steps = [int(r["global_step"]) for r in self.rows if any(k.startswith(prefix) for k in r)]
        return max(steps, default=-1)


def tensorboard_writer(root: Path) -> Any:
    """The run's TensorBoard SummaryWriter (``tensorboard`` is a dependency: always on)."""
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(root / "tensorboard"))


def write_text(path: Path, text: str) -> None:
    """Write a small file atomically (temporary file, then rename); a filesystem
    error (permissions, a full disk) is one line naming the file."""
    tmp = path.with_name(f".{path.name}.tmp")
    try:
        tmp.write_text(text)
        tmp.replace(path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise RacingError(f"{path}: cannot write ({exc.strerror or exc})") from exc


def check_writable_path(path: Path, flag: str, is_dir: bool = False) -> None:
    """Fail in one line, before any work, when ``path`` (a file to write, or with
    ``is_dir`` a folder to fill) cannot be created: it or a parent is a file, the
    nearest existing folder is not writable (tried with a temporary file, since
    root ignores permission bits but not an immutable folder)."""
    p = Path(path)
    if p.exists():
        if is_dir and not p.is_dir():
            raise RacingError(f"{flag} {p}: is a file, not a directory")
        if not is_dir and p.is_dir():
            raise RacingError(f"{flag} {p}: is a directory, not a file")
    folder = p if is_dir else p.parent
    existing = folder
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise RacingError(f"{flag} {p}: {existing} is a file, not a directory")
    try:
        fd, probe = tempfile.mkstemp(prefix=".race-probe-", dir=existing)
        os.close(fd)
        os.unlink(probe)
    except OSError as exc:
        raise RacingError(
            f"{flag} {p}: cannot write in {existing} ({exc.strerror or exc})"
        ) from exc
    if not is_dir and p.exists():
        try:
            with p.open("ab"):
                pass
        except OSError as exc:
            raise RacingError(f"{flag} {p}: cannot write ({exc.strerror or exc})") from exc


#: Where ``--overwrite`` keeps the old run until the new one has taken its first step.
ASIDE = ".replaced"
#: ``ASIDE`` renamed once the new run is committed (one rename, so a kill in the middle
#: of deleting the old run never leaves half an old run that looks restorable).
ASIDE_DONE = ".replaced.done"
#: The lock file a writing process holds (``fcntl.flock``; see :class:`RunLock`).
LOCK = ".lock"
#: The entries of a run directory that a new run replaces (anything else is left).
RUN_ENTRIES = ("config.toml", "metrics.csv", "learning_curve.png", "run.json",
               "checkpoints", "eval", "tensorboard")  # fmt: skip


#: Lock descriptors this process holds: a forked child (a rollout worker, the DAgger
#: fitter, a sub-env process) closes its copies at once, so the lock is the parent's
#: alone and ends with the parent, not with its slowest child.
_HELD_LOCKS: set[int] = set()


def _close_locks_in_child() -> None:
    for fd in _HELD_LOCKS:
        try:
            os.close(fd)
        except OSError:
            pass
    _HELD_LOCKS.clear()


os.register_at_fork(after_in_child=_close_locks_in_child)


class RunLock:
    """An exclusive lock on a run directory while a process writes it.

    ``fcntl.flock`` on ``<run>/.lock``, taken without waiting: a second writer (a
    second ``race train`` into the same ``--out``, a ``--resume`` or an
    ``--overwrite`` beside a running train) is refused in one line. The kernel
    drops the lock when the process exits, however it exits (``kill -9`` too), so
    a lock is never stale. Entering creates the folder if needed; leaving removes the
    folders it created when they hold nothing but the lock file (a failed start).
    """

    def __init__(self, root: Path, flag: str = "--out") -> None:
        self.root = Path(root)
        self.flag = flag
        self.created: list[Path] = []
        self._fd: int | None = None

    @property
    def path(self) -> Path:
        return self.root / LOCK

    def __enter__(self) -> RunLock:
        missing: list[Path] = []
        p = self.root
        while not p.exists() and p != p.parent:
            missing.append(p)
            p = p.parent
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            self.created = missing  # deepest first
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        except OSError as exc:
            self._remove_created()
            raise RacingError(
                f"{self.flag} {self.root}: cannot lock ({exc.strerror or exc})"
            ) from exc
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as exc:
            os.close(fd)
            raise RacingError(
                f"{self.flag} {self.root}: another process is writing this run "
                f"(it holds {self.path}); wait for it to end or pick another {self.flag}"
            ) from exc
        self._fd = fd
        _HELD_LOCKS.add(fd)
        return self

    def _remove_created(self) -> None:
        for folder in self.created:
            try:
                if folder.is_dir() and not any(folder.iterdir()):
                    folder.rmdir()
            except OSError:
                return

    def __exit__(self, *exc: object) -> None:
        if self._fd is None:
            return
        try:
            if self.created and self.root.is_dir():
                left = [e.name for e in self.root.iterdir()]
                if left == [LOCK]:
                    # Unlinked while still held, so no other process can lock it meanwhile.
                    self.path.unlink(missing_ok=True)
        finally:
            _HELD_LOCKS.discard(self._fd)
            os.close(self._fd)
            self._fd = None
        self._remove_created()


def recover_aside(run: RunPaths, say: Callable[[str], None] = print) -> None:
    """Finish what a killed ``--overwrite`` start left (call with the run locked).

    ``ASIDE_DONE``: the new run had committed, the old one was being deleted; finish
    that. ``ASIDE``: the new start never completed its first step, so the old run is
    put back in place of whatever the new start wrote."""
    done = run.root / ASIDE_DONE
    if done.is_dir():
        shutil.rmtree(done, ignore_errors=True)
    aside = run.root / ASIDE
    if not aside.is_dir():
        return
    for name in RUN_ENTRIES:
        old = aside / name
        _remove(run.root / name)
        if old.exists():
            old.replace(run.root / name)
    shutil.rmtree(aside, ignore_errors=True)
    say(f"{run.root}: restored the run that an interrupted --overwrite had set aside")


def _remove(p: Path) -> None:
    if p.is_dir() and not p.is_symlink():
        shutil.rmtree(p)
    elif p.exists() or p.is_symlink():
        p.unlink()


def check_run_dir(run: RunPaths, resume: bool, overwrite: bool) -> None:
    """Everything about ``--out`` that can fail, checked without changing it."""
    check_writable_path(run.root, "--out", is_dir=True)
    if resume:
        if not run.config.is_file():
            raise PresetError(f"--resume: {run.root} is not a run directory (no config.toml)")
        if not run.checkpoint.is_file():
            raise PresetError(
                f"--resume: {run.root} has no checkpoint to resume from; "
                "start it again without --resume"
            )
        return
    if run.checkpoint.is_file() and not overwrite:
        raise PresetError(
            f"{run.root} already holds a run; continue it with --resume, "
            "or pick another --out, or start over with --overwrite"
        )


def prepare_run_dir(run: RunPaths, resume: bool, overwrite: bool) -> None:
    """Check ``--out`` (:func:`check_run_dir`) and clear it for a new run at once.

    For commands whose start cannot fail half-way (``race distill``); ``race train``
    uses :class:`RunStart`, which keeps an overwritten run until the new one has
    taken its first training step. Call with the run locked (:class:`RunLock`)."""
    check_run_dir(run, resume, overwrite)
    try:
        if not resume:
            for name in RUN_ENTRIES:
                _remove(run.root / name)
        run.root.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RacingError(f"--out {run.root}: cannot prepare ({exc.strerror or exc})") from exc


class RunStart:
    """The disk side of starting a run, undone if the start fails.

    Entering (with the run locked) moves the old run's entries into ``ASIDE``
    (``overwrite``); :meth:`commit`, called once the new run has completed its first
    training step (the first env reset and reward calls behind it), deletes them.
    An exception before the commit, or :meth:`undo`, deletes what the new start wrote
    and puts the old run back: a failed start leaves the directory as it was, and a
    start killed before its commit is undone by :func:`recover_aside` on the next one.
    """

    def __init__(self, run: RunPaths, resume: bool) -> None:
        self.run = run
        self.resume = resume
        self.committed = resume
        self.aside = run.root / ASIDE

    @property
    def replacing(self) -> bool:
        """Whether an old run waits in ``ASIDE`` for this start's commit."""
        return not self.committed and self.aside.is_dir()

    def __enter__(self) -> RunStart:
        root = self.run.root
        try:
            root.mkdir(parents=True, exist_ok=True)
            if not self.resume:
                present = [n for n in RUN_ENTRIES if (root / n).exists()]
                if present:
                    self.aside.mkdir(exist_ok=True)
                    for name in present:
                        (root / name).replace(self.aside / name)
        except OSError as exc:
            self.undo()
            raise RacingError(f"--out {root}: cannot prepare ({exc.strerror or exc})") from exc
        return self

    def commit(self) -> None:
        """The new run stands: delete the old one (first renamed, in one step)."""
        if self.committed:
            return
        self.committed = True
        if self.aside.is_dir():
            done = self.run.root / ASIDE_DONE
            shutil.rmtree(done, ignore_errors=True)
            self.aside.replace(done)
            shutil.rmtree(done, ignore_errors=True)

    def undo(self) -> None:
        """Delete what this start wrote and put the old run (if any) back."""
        root = self.run.root
        for name in RUN_ENTRIES:
            old = self.aside / name
            try:
                _remove(root / name)
                if old.exists():
                    old.replace(root / name)
            except OSError:
                pass
        shutil.rmtree(self.aside, ignore_errors=True)
        self.committed = True  # nothing left to commit or undo

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc is not None and not self.committed:
            self.undo()


def tidy_checkpoints(run: RunPaths) -> list[Path]:
    """Remove temporary files that a killed save or log write left (on resume)."""
    removed = remove_stale_temporaries(run.root / "checkpoints")
    for p in run.root.glob(".*.tmp"):
        p.unlink(missing_ok=True)
        removed.append(p)
    for p in run.root.glob("*.csv.tmp"):
        p.unlink(missing_ok=True)
        removed.append(p)
    return removed


def resumed_config(run: RunPaths, overrides: list[str]) -> dict[str, Any]:
    """The run's saved config; on resume only ``train.*`` and ``learner.device`` (where
    the networks run, not what they are) may be overridden."""
    saved = load_preset(run.config)
    config = load_preset(run.config, overrides)
    for key in config:
        before, after = saved.get(key), config[key]
        if key == "learner" and isinstance(before, dict) and isinstance(after, dict):
            before = {k: v for k, v in before.items() if k != "device"}
            after = {k: v for k, v in after.items() if k != "device"}
        if key != "train" and after != before:
            raise PresetError(
                "--resume: only train.* settings and learner.device may change "
                f"(got a change of {key!r})"
            )
    return config


# ---------------------------------------------------------------------- the best evaluation
@dataclass
class BestEval:
    """The best evaluation so far: its score (higher is better), scalars and step."""

    score: tuple[float, ...]
    scalars: dict[str, float]
    step: int

    def to_json(self) -> dict[str, Any]:
        return {
            "score": [None if not math.isfinite(v) else v for v in self.score],
            "scalars": self.scalars,
            "step": self.step,
        }

    @classmethod
    def from_json(cls, d: Any) -> BestEval | None:
        try:
            score = tuple(-math.inf if v is None else float(v) for v in d["score"])
            return cls(score, {str(k): float(v) for k, v in d["scalars"].items()}, int(d["step"]))
        except (KeyError, TypeError, ValueError, AttributeError):
            return None


def read_best(run: RunPaths) -> BestEval | None:
    """The record of ``best.pt`` (``best.json``, written after it), or None when
    missing or unreadable."""
    try:
        return BestEval.from_json(json.loads(run.best_record.read_text()))
    except (OSError, ValueError):
        return None


def write_best(run: RunPaths, best: BestEval) -> None:
    write_text(run.best_record, json.dumps(best.to_json(), indent=2) + "\n")


def checkpoint_step(path: Path) -> int | None:
    """The global step stored in a checkpoint, or None when it cannot be read."""
    try:
        return int(load_checkpoint(path)["state"]["global_step"])
    except (ValueError, KeyError, TypeError):
        return None
