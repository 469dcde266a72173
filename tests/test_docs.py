"""Every code block of the README and docs/*.md runs: Python blocks are executed, and every
`race ...` line of a shell block parses with the real `race` parser."""

from __future__ import annotations

import argparse
import contextlib
import importlib
import io
import re
import shlex
from pathlib import Path

import pytest

from tests.paths import DOCS, README, REPO

PAGES = [README, *sorted(DOCS.glob("*.md"))]
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
#: Where the `race` command's parser is built (the front end's module).
CLI_MODULE = "racing.experiment.cli.main"


def _blocks(kind: set[str]) -> list[tuple[str, int, str]]:
    found = []
    for page in PAGES:
        for k, match in enumerate(FENCE.finditer(page.read_text(encoding="utf-8"))):
            if match.group(1) in kind:
                found.append((str(page.relative_to(REPO)), k, match.group(2)))
    return found


PYTHON = _blocks({"python"})
SHELL = _blocks({"sh", "bash", "shell"})


def test_the_pages_have_code() -> None:
    assert any(name == "README.md" for name, _, _ in PYTHON)
    assert any(name == "README.md" for name, _, _ in SHELL)


@pytest.mark.parametrize(("page", "index", "code"), PYTHON, ids=[f"{p}:{i}" for p, i, _ in PYTHON])
def test_python_block_runs(page: str, index: int, code: str) -> None:
    namespace: dict[str, object] = {}
    with contextlib.redirect_stdout(io.StringIO()):
        exec(compile(code, f"{page} block {index}", "exec"), namespace)
    for value in namespace.values():  # close any env a block left open
        if hasattr(value, "step") and hasattr(value, "close"):
            value.close()


def _commands(code: str) -> list[str]:
    """The block's commands, continuation lines joined, comments dropped."""
    joined = re.sub(r"\\\n\s*", " ", code)
    return [line.split(" #", 1)[0].strip() for line in joined.splitlines() if line.strip()]


def _race_argv(command: str) -> list[str] | None:
    """The arguments of a `race` command line (after any VAR=value prefix), else None."""
    words = shlex.split(command.split(">", 1)[0].split("&&", 1)[0])
    while words and re.fullmatch(r"[A-Z_]+=\S*", words[0]):
        words = words[1:]
    if not words or Path(words[0]).name != "race":
        return None
    return words[1:]


def _parser() -> argparse.ArgumentParser:
    """The real parser, imported only when a test needs it."""
    cli = importlib.import_module(CLI_MODULE)
    parser: argparse.ArgumentParser = cli._parser()
    return parser


RACE_LINES = [
    (page, argv)
    for page, _, code in SHELL
    for command in _commands(code)
    if (argv := _race_argv(command)) is not None
]


def test_shell_blocks_hold_race_commands() -> None:
    assert len(RACE_LINES) >= 10


@pytest.mark.parametrize(
    ("page", "argv"), RACE_LINES, ids=[f"{p}:{' '.join(a)[:60]}" for p, a in RACE_LINES]
)
def test_race_line_parses(page: str, argv: list[str]) -> None:
    parser = _parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exit_:
        pytest.fail(f"{page}: `race {' '.join(argv)}` is refused by the parser ({exit_.code})")
    assert args.command == argv[0]


# `python -m experiments.X ...` (or benchmarks., scripts.) and `python tools/X.py ...`.
TOOL_LINE = re.compile(
    r"^(?:\S*python3?\s+)(?:-m\s+((?:experiments|benchmarks|scripts)\.\w+)|(tools/\w+\.py))(.*)$"
)
TOOL_LINES = [
    (page, m.group(2) or m.group(1).replace(".", "/") + ".py", m.group(3))
    for page, _, code in SHELL
    for command in _commands(code)
    if (m := TOOL_LINE.match(command))
]


@pytest.mark.parametrize(("page", "tool", "rest"), TOOL_LINES, ids=[t for _, t, _ in TOOL_LINES])
def test_tool_line_names_real_options(page: str, tool: str, rest: str) -> None:
    """A `python -m experiments.X --flag ...` line names an existing tool and flags it defines
    (the tools' parsers import torch and more, so their source is read, not run; an
    experiment's shared options are ``experiments/multi_seed.py``'s)."""
    source = (REPO / tool).read_text(encoding="utf-8")
    if "from experiments import multi_seed" in source:
        source += (REPO / "experiments" / "multi_seed.py").read_text(encoding="utf-8")
    for flag in re.findall(r"(?<!\S)(--[\w-]+)", rest):
        assert f'"{flag}"' in source, f"{page}: {tool} has no option {flag}"


LINK = re.compile(r"\]\(([^)#\s]+)(?:#[^)]*)?\)")


@pytest.mark.parametrize("page", PAGES, ids=[p.name for p in PAGES])
def test_links_resolve(page: Path) -> None:
    """Every relative link and every `results/...` or `docs/...` path a page names exists."""
    text = page.read_text(encoding="utf-8")
    targets = [t for t in LINK.findall(text) if "://" not in t]
    targets += re.findall(r"`((?:docs/)?results/[\w.\-]+\.(?:md|json|png))`", text)
    for target in targets:
        path = (page.parent / target) if not target.startswith("docs/") else REPO / target
        assert path.exists(), f"{page.name}: {target} does not exist"
