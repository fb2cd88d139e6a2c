"""The code stays clean under the project's ruff configuration (pyproject.toml [tool.ruff]), when ruff is installed."""

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(shutil.which("ruff") is None, reason="ruff is not installed (pip install ruff)")
def test_ruff_finds_nothing():
    proc = subprocess.run(["ruff", "check", "src", "tests", "examples", "benchmarks"], cwd=ROOT, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stdout[-3000:]
