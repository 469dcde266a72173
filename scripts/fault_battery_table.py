"""The second bad-input battery against one source tree: each case's exit code and stderr.

Runs every case against the tree this process imports ``racing`` from (put it
first on ``PYTHONPATH``): the ``race`` command's ``main`` in this process, as
the console script calls it, with stdout and stderr captured, an escaping
exception printed as Python would (a traceback, rc 1); the Python API and the
track loader as snippets, where a raised exception is printed as
``module.Type: message`` (rc 1). One import of torch for the whole battery; the
cases that may crash the process or hang (a segfault, an O(N^2) load) run in a
process of their own, with a timeout. Run it on the tree before the changes
and on the tree after, then print the table::

    git archive OLD | tar -x -C /tmp/old        # the tree before, read-only
    PYTHONPATH=/tmp/old python scripts/fault_battery_table.py --out /tmp/bt_old --json old.json
    PYTHONPATH=. python scripts/fault_battery_table.py --out /tmp/bt_new --json new.json
    python scripts/fault_battery_table.py --table old.json new.json

Training cases use a 64-step demo budget, so a start that the old tree accepted
finishes in seconds. Cases whose old behaviour was to allocate gigabytes are run
through the config classes only (a 10000 x 10000 camera, ``frame_stack`` 1000).
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import io
import json
import os
import shutil
import subprocess
import sys
import time
import traceback
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from benchmarks.bench_track_load import figure_eight, wavy_loop
from scripts.fault_trial import TINY

#: Wraps a Python snippet: an exception becomes one "module.Type: message" on stderr, rc 1.
API = """import sys
try:
{body}
except BaseException as exc:
    print(f"{{type(exc).__module__}}.{{type(exc).__name__}}: {{exc}}", file=sys.stderr)
    sys.exit(1)
"""


@dataclass
class Case:
    """A command line (``race`` arguments) or a Python snippet (``code``)."""

    name: str
    race: list[str] | None = None
    code: str | None = None
    timeout: float = 300.0
    keep: str | None = None  # a file that must be intact afterwards (data-loss cases)
    isolate: bool = False  # run in a process of its own (it may crash or hang)


def _sets(overrides: list[str]) -> list[str]:
    return [a for o in overrides for a in ("--set", o)]


def _train(out: Path, *extra: str, overrides: tuple[str, ...] = ()) -> list[str]:
    return ["train", "--preset", "demo", "--out", str(out), "--no-progress",
            *_sets([*TINY, *overrides]), *extra]  # fmt: skip


def _lying_header(path: Path) -> None:
    """A 100-row route whose .npy header claims 10^10 rows (4.9 kB on disk)."""
    np.save(path, wavy_loop(100))
    data = path.read_bytes()
    end = data.index(b"\n") + 1
    head = data[: end - 1].replace(b"(100, 6)", b"(10000000000, 6)").rstrip(b" ")
    path.write_bytes(head.ljust(end - 1) + b"\n" + data[end:])


def _deepracer(tree: Path, files: Path, name: str, src: str, meta=None, hyper=None) -> Path:
    """A copy of a test DeepRacer folder with ``meta`` / ``hyper`` applied to its JSON."""
    folder = files / name
    shutil.copytree(tree / "tests" / "data" / src, folder)
    for fname, edit in (("model_metadata.json", meta), ("hyperparameters.json", hyper)):
        if edit is not None:
            data = json.loads((folder / fname).read_text())
            edit(data)
            (folder / fname).write_text(json.dumps(data))
    return folder


def _api(body: str) -> str:
    return API.format(body="".join(f"    {line}\n" for line in body.strip().splitlines()))


def cases(tree: Path, root: Path) -> list[Case]:
    """Every case, with its input files written under ``root``."""
    files = root / "files"
    files.mkdir(parents=True)
    runs = root / "runs"
    base = runs / "base"
    _lying_header(files / "huge_header.npy")
    np.save(files / "unclosed.npy", wavy_loop(600)[:-1])
    np.save(files / "eight.npy", figure_eight())
    np.save(files / "rows20k.npy", wavy_loop(20_000))
    rewards = {
        "big.py": "    return 1e308\n",
        "none.py": "    return None\n",
        "stops.py": "    raise KeyboardInterrupt\n",
    }
    for fname, body in rewards.items():
        (files / fname).write_text("def reward_function(params):\n" + body)
    demo = (tree / "presets" / "demo.toml").read_text()
    (files / "demo_bom.toml").write_text("\ufeff" + demo, encoding="utf-8")
    dr_c, dr_d = "deepracer_continuous_lidar", "deepracer_discrete"

    def space(key: str, low: float, high: float):
        return lambda m: m["action_space"].update({key: {"low": low, "high": high}})

    def entry(k: int, **kw: object):
        return lambda m: m["action_space"][k].update(kw)

    dr = {
        "lr 5.0": (dr_d, None, lambda h: h.update(lr=5.0)),
        "discount_factor 1.5": (dr_d, None, lambda h: h.update(discount_factor=1.5)),
        "speed range low > high": (dr_c, space("speed", 3.0, 1.0), None),
        "steering range low > high": (dr_c, space("steering_angle", 20.0, -20.0), None),
        "steering_angle 90": (dr_d, entry(1, steering_angle=90), None),
        "steering_angle -200": (dr_d, entry(1, steering_angle=-200), None),
        "speed 100": (dr_d, entry(2, speed=100), None),
        "speed -5": (dr_d, entry(2, speed=-5), None),
        "speed 0": (dr_d, entry(2, speed=0), None),
        "action index 'first'": (dr_d, entry(0, index="first"), None),
        "action index null": (dr_d, entry(0, index=None), None),
        "sensor []": (dr_d, lambda m: m.update(sensor=[]), None),
        "sensor LIDAR only": (dr_d, lambda m: m.update(sensor=["LIDAR"]), None),
        "num_episodes_between_training 1e8": (
            dr_d, None, lambda h: h.update(num_episodes_between_training=1e8)),
        "stack_size 100000": (dr_d, None, lambda h: h.update(stack_size=100000)),
    }  # fmt: skip
    out: list[Case] = []
    for i, (what, (src, meta, hyper)) in enumerate(dr.items()):
        folder = _deepracer(tree, files, f"dr{i}", src, meta, hyper)
        out.append(Case(f"import-deepracer: {what}", ["import-deepracer", str(folder)]))
    broken = _deepracer(tree, files, "dr_syntax", dr_c)
    (broken / "reward_function.py").write_text("def reward_function(params):\n    return (\n")
    out.append(Case("import-deepracer: reward file with a syntax error",
                    ["import-deepracer", str(broken)]))  # fmt: skip

    load = "from racing.sim.track import load_track\nload_track({!r})"
    out += [
        Case("track .npy whose header claims 10^10 rows", code=load.format(str(files / "huge_header.npy"))),
        Case("closed loop saved without its closing row", code=load.format(str(files / "unclosed.npy"))),
        Case("figure-8 track", code=load.format(str(files / "eight.npy"))),
        Case("20,000-row track (timeout 120 s)", code=load.format(str(files / "rows20k.npy")),
             timeout=120, isolate=True),
        Case("missing .npy by --set", _train(runs / "missing", overrides=("env.track=missing.npy",))),
        Case("race tracks --preview out.xyz", ["tracks", "oval", "--preview", str(root / "out.xyz")]),
        Case("race tracks --preview without extension", ["tracks", "oval", "--preview", str(root / "out")]),
        Case("race tracks --preview out.npy", ["tracks", "oval", "--preview", str(root / "p.npy")]),
        Case("--set env.action_space=discrete on stage 3",
             ["train", "--preset", "stage3_multicar_maddpg", "--out", str(runs / "s3a"),
              "--set", "env.action_space=discrete"]),
        Case("--set env.object_features=2 on stage 3",
             ["train", "--preset", "stage3_multicar_maddpg", "--out", str(runs / "s3b"),
              "--set", "env.object_features=2"]),
        Case("--set env.bots=[{lane=\"inner\"}] on demo",
             _train(runs / "bots", overrides=('env.bots=[{lane="inner"}]',))),
        Case("preset saved with a UTF-8 byte-order mark",
             ["train", "--preset", str(files / "demo_bom.toml"), "--out", str(runs / "bom"),
              "--no-progress", *_sets(TINY)]),
        Case("reward raising KeyboardInterrupt",
             _train(runs / "kbi", overrides=(f"env.reward={files / 'stops.py'}",))),
        Case("learner.hidden=[-1]", _train(runs / "h1", overrides=("learner.hidden=[-1]",))),
        Case("learner.hidden=[]", _train(runs / "h2", overrides=("learner.hidden=[]",))),
        Case("learner.hidden=[0]", _train(runs / "h3", overrides=("learner.hidden=[0]",))),
        Case("train.total_steps=0", _train(runs / "t0", overrides=("train.total_steps=0",))),
        Case("name = an absolute path",
             _train(runs / "nm", overrides=(f"name='{root / 'outside'}'",))),
        Case("train --seed 2**80", _train(runs / "seed", "--seed", str(2**80))),
        Case("train --resume --overwrite", _train(runs / "copy4", "--resume", "--overwrite")),
        Case("eval --seed -1", ["eval", str(base), "--seed", "-1"]),
        Case("eval --threads 100000", ["eval", str(base), "--threads", "100000"], isolate=True),
        Case("eval --json onto the run's last.pt",
             ["eval", str(base), "--json", str(base / "checkpoints" / "last.pt")],
             keep=str(base / "checkpoints" / "last.pt")),
        Case("export --onnx onto the run's last.pt",
             ["export", str(base), "--onnx", str(base / "checkpoints" / "last.pt")],
             keep=str(base / "checkpoints" / "last.pt")),
        Case("distill --iterations 0",
             ["distill", "--teacher", str(base), "--out", str(runs / "d0"), "--iterations", "0"]),
        Case("distill --updates-per-sample nan",
             ["distill", "--teacher", str(base), "--out", str(runs / "d1"),
              "--updates-per-sample", "nan"]),
        Case("train --overwrite with a reward of 1e308",
             _train(runs / "copy1", "--overwrite", overrides=(f"env.reward={files / 'big.py'}",)),
             keep=str(runs / "copy1" / "metrics.csv")),
        Case("train --overwrite with a reward of None",
             _train(runs / "copy2", "--overwrite", overrides=(f"env.reward={files / 'none.py'}",)),
             keep=str(runs / "copy2" / "metrics.csv")),
        Case("distill --teacher X --out X --overwrite",
             ["distill", "--teacher", str(runs / "copy3"), "--out", str(runs / "copy3"),
              "--overwrite"], keep=str(runs / "copy3" / "metrics.csv")),
    ]  # fmt: skip
    env = "from racing.envs.race_env import RaceEnv\n"
    multi = "from racing.envs.multicar_env import MultiCarRaceEnv\nimport numpy as np\n"
    disc = (
        env + "e = RaceEnv('oval', observation='state', action_space='discrete')\ne.reset(seed=0)\n"
    )
    state = env + "e = RaceEnv('oval', observation='state')\n"
    pz = multi + "e = MultiCarRaceEnv('oval', observation='state', num_cars=2)\ne.reset(seed=0)\n"
    cam = "from racing.sensing.camera_config import CameraConfig\n"
    box = (
        env
        + "e = RaceEnv('oval', observation='state', random_start=False, obstacles={})\ne.reset(seed=0)"
    )
    out += [
        Case("API: RaceEnv(frame_stack=-2)", code=env + "RaceEnv('oval', frame_stack=-2)"),
        Case("API: RaceEnv(frame_stack=1000) (config only)",
             code=env + "RaceEnv('oval', observation='state', frame_stack=1000).close()"),
        Case("API: discrete action [1, 2]", code=disc + "e.step([1, 2])"),
        Case("API: discrete action NaN", code=disc + "e.step(float('nan'))"),
        Case("API: discrete action 1.7", code=disc + "e.step(1.7)"),
        Case("API: reset pose 'abc'", code=state + "e.reset(options={'pose': 'abc'})"),
        Case("API: reset pose with NaN", code=state + "e.reset(options={'pose': [float('nan'), 0, 0]})"),
        Case("API: PettingZoo step({})", code=pz + "e.step({})"),
        Case("API: PettingZoo step with one agent's action",
             code=pz + "e.step({'car_0': np.zeros(2, dtype=np.float32)})"),
        Case("API: camera near > far", code=cam + "CameraConfig(near=5.0, far=1.0)"),
        Case("API: camera 10000 x 10000 (config only)", code=cam + "CameraConfig(width=10000, height=10000)"),
        Case("API: a box on the start line",
             code=box.format("{'placement': 'explicit', 'positions': [(0.0, 'inner')]}")),
        Case("API: two boxes on top of each other",
             code=box.format("{'placement': 'explicit', 'positions': [(40.0, 'inner'), (40.1, 'inner')]}")),
        Case("API: one 50 x 50 m box", code=box.format("{'count': 1, 'size': (50.0, 50.0)}")),
    ]  # fmt: skip
    return out


def _digest(path: str | None) -> str | None:
    if path is None or not Path(path).is_file():
        return None
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _race_main() -> Any:
    """The ``race`` command's ``main`` (a module of the ``cli`` package, or, in older
    trees, a function of the ``cli`` module)."""
    import importlib

    try:
        return importlib.import_module("racing.experiment.cli.main").main
    except ModuleNotFoundError:
        return importlib.import_module("racing.experiment.cli").main


def _in_process(case: Case) -> tuple[int, str]:
    """The case run here: its exit code and stderr."""
    err = io.StringIO()
    with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(err):
        try:
            if case.race is not None:
                rc = _race_main()(case.race)
            else:
                exec(compile(_api(case.code or ""), case.name, "exec"), {})
                rc = 0
        except SystemExit as exc:
            rc = exc.code if isinstance(exc.code, int) else 1
        except BaseException:
            traceback.print_exc(file=err)
            rc = 1
    return int(rc or 0), err.getvalue()


def _in_a_process(case: Case) -> tuple[int | None, str]:
    """The case in a fresh interpreter: its exit code (None: timed out) and stderr."""
    if case.race is not None:
        cmd = [sys.executable, "-m", "racing.experiment.cli", *case.race]
    else:
        cmd = [sys.executable, "-c", _api(case.code or "")]
    try:
        proc = subprocess.run(cmd, capture_output=True, text=True, timeout=case.timeout)
    except subprocess.TimeoutExpired:
        return None, ""
    return proc.returncode, proc.stderr


def run_case(case: Case) -> dict[str, object]:
    """One case: rc, seconds, stderr lines, the first one, whether the kept file is intact."""
    before = _digest(case.keep)
    t0 = time.perf_counter()
    rc, stderr = _in_a_process(case) if case.isolate else _in_process(case)
    err = [line for line in stderr.splitlines() if line.strip()]
    row: dict[str, object] = {
        "case": case.name,
        "command": "race " + " ".join(case.race) if case.race else "python: " + (case.code or ""),
        "rc": rc,
        "timed_out": rc is None,
        "seconds": round(time.perf_counter() - t0, 1),
        "stderr_lines": len(err),
        "isolated": case.isolate,
        "first_line": err[0] if err else "",
        "last_line": err[-1] if err else "",
        "error_lines": [line for line in err if line.startswith("race: error:")][:2],
    }
    if case.keep is not None:
        row["kept_intact"] = before is not None and _digest(case.keep) == before
    return row


def _base_runs(root: Path) -> None:
    """A finished tiny run (``runs/base``) and four copies the cases may spoil."""
    base = root / "runs" / "base"
    cmd = [sys.executable, "-m", "racing.experiment.cli", *_train(base)]
    subprocess.run(cmd, check=True, capture_output=True, timeout=900)
    for k in (1, 2, 3, 4):
        shutil.copytree(base, root / "runs" / f"copy{k}")
        (root / "runs" / f"copy{k}" / ".lock").unlink(missing_ok=True)


def table(before: list[dict[str, object]], after: list[dict[str, object]]) -> str:
    """The markdown table: per case, rc and stderr lines before -> after, and the line after."""

    def cell(r: dict[str, object]) -> str:
        rc = "timeout" if r["timed_out"] else str(r["rc"])
        kept = "" if "kept_intact" not in r else f", kept {'yes' if r['kept_intact'] else 'NO'}"
        return f"{rc} / {r['stderr_lines']}{kept}"

    def text(r: dict[str, object], width: int = 150) -> str:
        line = str(r["first_line"])
        line = line if len(line) <= width else line[:width] + f"... ({len(line):,} chars)"
        if line.startswith("Traceback") and r.get("last_line"):
            line += f" ... {str(r['last_line'])[:width]}"  # the exception itself
        return line.replace("|", "\\|")

    old = {str(r["case"]): r for r in before}
    rows = [
        "| case | before: rc / stderr lines | after: rc / stderr lines | stderr first line before | after |",
        "|---|---|---|---|---|",
    ]
    for r in after:
        b = old.get(str(r["case"]))
        rows.append(
            f"| {r['case']} | {cell(b) if b else 'not run'} | {cell(r)} | "
            f"{text(b) if b else ''} | {text(r)} |"
        )
    return "\n".join(rows) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, help="an empty scratch directory")
    parser.add_argument("--json", type=Path, help="where to write the rows")
    parser.add_argument("--only", default="", help="run only cases whose name holds this")
    parser.add_argument("--table", nargs=2, type=Path, metavar=("BEFORE", "AFTER"))
    args = parser.parse_args()
    if args.table:
        before, after = (json.loads(p.read_text())["rows"] for p in args.table)
        sys.stdout.write(table(before, after))
        return
    import racing

    tree, root = Path(racing.__file__).resolve().parents[1], args.out.resolve()
    root.mkdir(parents=True, exist_ok=False)
    os.chdir(root)  # relative paths a case writes land in the scratch directory
    chosen = [c for c in cases(tree, root) if args.only in c.name]
    if any((c.race and str(root / "runs" / "base") in " ".join(c.race)) or c.keep for c in chosen):
        _base_runs(root)
    rows = []
    for case in chosen:
        rows.append(run_case(case))
        print(json.dumps(rows[-1])[:300], file=sys.stderr, flush=True)
    report = {"tree": str(tree), "load_average_1min": os.getloadavg()[0], "rows": rows}
    if args.json:
        args.json.write_text(json.dumps(report, indent=1) + "\n")


if __name__ == "__main__":
    main()
