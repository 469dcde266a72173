"""The README's robust-game example runs as written."""

from __future__ import annotations

import contextlib
import io
import re

from tests.paths import README


def _snippet() -> str:
    text = README.read_text(encoding="utf-8")
    section = text.split("## Robust-game solvers (library)", 1)
    assert len(section) == 2, "README lacks the robust-game solvers section"
    blocks = re.findall(r"```python\n(.*?)```", section[1], flags=re.DOTALL)
    assert blocks, "no python block in the robust-game solvers section"
    return blocks[0]


def test_readme_snippet_runs() -> None:
    code = _snippet()
    assert "from robust_marl.games import solve_nash, solve_robust_nash" in code
    out = io.StringIO()
    namespace: dict[str, object] = {}
    with contextlib.redirect_stdout(out):
        exec(compile(code, str(README), "exec"), namespace)
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("3 ")
    assert "[2.5 1.5]" in lines[1]
    assert "97.0299" in lines[2]
