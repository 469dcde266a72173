"""Start-up cost: the package and ``race --help`` load none of the heavy libraries, and
a missing pip extra is one line naming the extra (each check in a fresh interpreter, so
what earlier tests imported does not count)."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from tests.paths import REPO

HEAVY = ("torch", "pybullet", "ray", "pygambit")


def _python(code: str) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO)}
    return subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=REPO, env=env, timeout=120
    )


def _loaded_after(statements: str) -> list[str]:
    code = f"import sys\n{statements}\nprint('loaded:' + ','.join(m for m in {HEAVY!r} if m in sys.modules))"
    done = _python(code)
    assert done.returncode == 0, done.stderr
    last = done.stdout.strip().splitlines()[-1]
    assert last.startswith("loaded:"), done.stdout
    return [m for m in last.removeprefix("loaded:").split(",") if m]


def test_import_racing_loads_no_heavy_library() -> None:
    assert _loaded_after("import racing, robust_marl") == []


def test_race_help_loads_no_heavy_library() -> None:
    statements = (
        "from racing.experiment.cli.main import main\n"
        "try:\n    main(['--help'])\nexcept SystemExit:\n    pass"
    )
    assert _loaded_after(statements) == []


def test_the_check_sees_a_heavy_import() -> None:
    # The negative case: the probe reports what a command really loads.
    assert _loaded_after("import pybullet") == ["pybullet"]


MISSING = {
    "pygambit": (
        "import numpy as np\n"
        "from robust_marl.games.matrix_game import MatrixGame\n"
        "from robust_marl.games.nash import solve_nash\n"
        "solve_nash(MatrixGame([np.eye(2), -np.eye(2)]), method='lcp')"
    ),
    "ray": "from robust_marl.common.ray_rollouts import import_ray\nimport_ray()",
}
EXTRA = {"pygambit": "games", "ray": "ray"}


@pytest.mark.parametrize("module", sorted(MISSING))
def test_a_missing_extra_is_one_line_naming_it(module: str) -> None:
    code = (
        f"import sys\nsys.modules[{module!r}] = None  # what an install without the extra sees\n"
        "from robust_marl.errors import MissingExtraError\n"
        f"try:\n    exec({MISSING[module]!r})\n"
        "except MissingExtraError as exc:\n    print(exc)\nelse:\n    print('no error')"
    )
    done = _python(code)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.strip().splitlines()
    assert len(lines) == 1, done.stdout
    assert f"pip install 'racing-robust-marl[{EXTRA[module]}]'" in lines[0]
    assert module in lines[0]


#: What ``race presets`` and ``race tracks`` run, in process: the command modules,
#: the config package with every shipped preset loaded and summarised (the robust
#: presets build their weight sets), and the track list. None of it may load torch,
#: PyBullet or the other heavy libraries (each took seconds before the first line).
LISTING = (
    "from racing.experiment.cli import presets, tracks\n"
    "from racing.experiment.config.presets import load_preset, preset_names, summarize\n"
    "for name in preset_names():\n"
    "    summarize(load_preset(name))\n"
    "from racing.sim.track import shipped_track_names\n"
    "assert shipped_track_names()\n"
)


def test_race_presets_and_tracks_load_no_heavy_library() -> None:
    assert _loaded_after(LISTING) == []


@pytest.mark.parametrize("command", [["presets"], ["tracks"], ["eval", "--help"]])
def test_listing_commands_load_no_heavy_library(command: list[str]) -> None:
    statements = (
        "import contextlib, io\n"
        "from racing.experiment.cli.main import main\n"
        "with contextlib.redirect_stdout(io.StringIO()):\n"
        "    try:\n"
        f"        main({command!r})\n"
        "    except SystemExit:\n"
        "        pass"
    )
    assert _loaded_after(statements) == []


def test_the_registry_names_each_learner_class_by_its_kind() -> None:
    # The registry names the learner classes without importing them; the names must
    # be the classes' own checkpoint kinds (this imports torch, in its own process).
    code = (
        "from racing.experiment.config.learner_registry import LEARNERS, learner_class\n"
        "for name, entry in LEARNERS.items():\n"
        "    cls = learner_class(name)\n"
        "    assert cls.kind == entry.class_name, (name, cls.kind, entry.class_name)\n"
        "    assert cls.__module__.startswith('robust_marl.')\n"
        "print('ok')"
    )
    done = _python(code)
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == "ok"
