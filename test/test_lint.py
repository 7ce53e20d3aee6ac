"""flake8 on the project's own Python at ament's 99 columns (.flake8), as ament_flake8 runs in a
ROS package's tests: the code, the tests, the benchmarks and the tools."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def flake8(*paths: str | Path, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "flake8", "--config", str(ROOT / ".flake8"), *map(str, paths)]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=300)


def test_the_project_passes_flake8_at_99_columns():
    result = flake8("src", "test", "benchmarks", "tools", "conftest.py")
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]


def test_flake8_finds_a_long_line_and_an_unused_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import os\n\nVALUE = '" + "x" * 100 + "'\n")
    result = flake8(bad, cwd=tmp_path)
    assert result.returncode == 1, result.stdout
    assert "E501" in result.stdout and "F401" in result.stdout, result.stdout
