"""A run directory: its paths, finding a run's checkpoint, the metrics CSV, TensorBoard,
preparing the directory for a new, resumed or overwritten run."""

from __future__ import annotations

import csv
import shutil
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from racing.experiment.presets import PresetError, load_preset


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


class CsvLog:
    """metrics.csv: rows of scalars; a new column rewrites the file with a wider header."""

    def __init__(self, path: Path, keep_until: int | None = None) -> None:
        self.path = path
        self.rows: list[dict[str, float]] = []
        self.columns: list[str] = []
        if keep_until is not None and path.is_file():
            with path.open(newline="") as fh:
                for row in csv.DictReader(fh):
                    vals = {k: float(v) for k, v in row.items() if v not in ("", None)}
                    if vals.get("global_step", 0.0) <= keep_until:
                        self.rows.append(vals)
            self._rewrite()
        elif path.exists():
            path.unlink()

    def _rewrite(self) -> None:
        rest = sorted({k for r in self.rows for k in r} - {"global_step", "time"})
        self.columns = ["global_step", "time", *rest]
        self.path.parent.mkdir(parents=True, exist_ok=True)
        tmp = self.path.with_suffix(".csv.tmp")
        with tmp.open("w", newline="") as fh:
            w = csv.DictWriter(fh, self.columns)
            w.writeheader()
            w.writerows(self.rows)
        tmp.replace(self.path)

    def write(self, row: dict[str, float]) -> None:
        """Append a row; a row with new columns rewrites the file with the wider header."""
        self.rows.append(row)
        if set(row) - set(self.columns):
            self._rewrite()
            return
        with self.path.open("a", newline="") as fh:
            csv.DictWriter(fh, self.columns).writerow(row)


def tensorboard_writer(root: Path) -> Any:
    """The run's TensorBoard SummaryWriter (``tensorboard`` is a dependency: always on)."""
    from torch.utils.tensorboard import SummaryWriter

    return SummaryWriter(str(root / "tensorboard"))


def prepare_run_dir(run: RunPaths, resume: bool, overwrite: bool) -> None:
    """Check the directory for a new, resumed or overwritten run (clearing an old run's files).

    An existing run is never cleared without ``overwrite``: that is the user's training time.
    """
    if resume:
        if not run.config.is_file():
            raise PresetError(f"--resume: {run.root} is not a run directory (no config.toml)")
        if not run.checkpoint.is_file():
            raise PresetError(f"--resume: {run.root} has no checkpoint to resume from")
        return
    if run.exists():
        if not overwrite:
            raise PresetError(
                f"{run.root} already holds a run; continue it with --resume, "
                "or pick another --out, or start over with --overwrite"
            )
        for p in (run.config, run.metrics, run.curve, run.status):
            p.unlink(missing_ok=True)
        for d in (run.root / "checkpoints", run.eval_dir, run.root / "tensorboard"):
            shutil.rmtree(d, ignore_errors=True)
    run.root.mkdir(parents=True, exist_ok=True)


def resumed_config(run: RunPaths, overrides: list[str]) -> dict[str, Any]:
    """The run's saved config; on resume only ``train.*`` may be overridden."""
    saved = load_preset(run.config)
    config = load_preset(run.config, overrides)
    for key in config:
        if key != "train" and config[key] != saved[key]:
            raise PresetError(
                f"--resume: only train.* settings may change (got a change of {key!r})"
            )
    return config
