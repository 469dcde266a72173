"""Fixtures of the tests that damage, overwrite, resume or stop a trained run."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest

from tests.budgets import train_demo


@pytest.fixture(scope="module")
def base_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A tiny demo run, trained once per test module."""
    out = tmp_path_factory.mktemp("trained") / "base"
    assert train_demo(out) == 0
    return out


@pytest.fixture
def run(base_run: Path, tmp_path: Path) -> Path:
    """A copy of the module's trained run for one test to change."""
    out = tmp_path / "run"
    shutil.copytree(base_run, out)
    return out
