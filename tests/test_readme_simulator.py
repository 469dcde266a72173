"""The README's simulator example runs as written."""

from __future__ import annotations

import re

from tests.paths import README


def test_readme_simulator_snippet_runs() -> None:
    text = README.read_text()
    section = text.split("## The simulator in Python", 1)[1]
    code = re.search(r"```python\n(.*?)```", section, re.S)
    assert code is not None
    namespace: dict = {}
    exec(compile(code.group(1), "README.md", "exec"), namespace)
    assert namespace["obs"] is not None
    for name in ("env", "s1", "s2", "s3"):
        namespace[name].close()
