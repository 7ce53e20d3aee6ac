"""flake8 at ament's 99 columns and ament_pep257 on the project's own Python, as tests."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CODE = ("src", "test", "benchmarks", "tools", "conftest.py")
# ament_pep257's default: pydocstyle's every check but these.
AMENT_PEP257_IGNORE = ("D100", "D101", "D102", "D103", "D104", "D105", "D106", "D107", "D203",
                       "D212", "D404")


def flake8(*paths: str | Path, cwd: Path = ROOT) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "flake8", "--config", str(ROOT / ".flake8"), *map(str, paths)]
    return subprocess.run(command, cwd=cwd, capture_output=True, text=True, timeout=300)


def test_the_project_passes_flake8_at_99_columns():
    result = flake8(*CODE)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]


def test_flake8_finds_a_long_line_and_an_unused_import(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text("import os\n\nVALUE = '" + "x" * 100 + "'\n")
    result = flake8(bad, cwd=tmp_path)
    assert result.returncode == 1, result.stdout
    assert "E501" in result.stdout and "F401" in result.stdout, result.stdout


def pydocstyle(*paths: str | Path, ignore: tuple[str, ...]) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "pydocstyle", f"--ignore={','.join(ignore)}",
               "--match=.*\\.py", "--match-dir=[^\\._].*", *map(str, paths)]
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, timeout=600)


def test_the_docstrings_pass_ament_pep257():
    paths = [p for p in CODE if (ROOT / p).exists()]
    result = pydocstyle(*paths, ignore=AMENT_PEP257_IGNORE)
    assert result.returncode == 0, result.stdout[-4000:] + result.stderr[-2000:]


def test_pydocstyle_finds_a_summary_on_the_quotes_line(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text('def f():\n    """Two lines,\n    the summary on the first."""\n')
    result = pydocstyle(bad, ignore=AMENT_PEP257_IGNORE)
    assert result.returncode == 1, result.stdout
    assert "D213" in result.stdout and "D209" in result.stdout, result.stdout


def test_pydocstyle_finds_a_summary_that_runs_on_and_one_not_imperative(tmp_path):
    bad = tmp_path / "bad.py"
    bad.write_text('def f():\n    """\n    Returns a value that a summary\n    carries onto its'
                   ' next line.\n    """\n')
    result = pydocstyle(bad, ignore=AMENT_PEP257_IGNORE)
    assert result.returncode == 1, result.stdout
    for code in ("D205", "D400", "D401"):
        assert code in result.stdout, result.stdout
