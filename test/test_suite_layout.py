"""
The suite's own rules.

The suite's own rules: a module whose tests share a module-scoped fixture is one xdist group
(conftest.py), so that two workers do not build the fixture twice.
"""

from __future__ import annotations

import re
from pathlib import Path

from conftest import XDIST_GROUPS

ROOT = Path(__file__).resolve().parents[1]
MODULE_FIXTURE = re.compile(r"@pytest\.fixture\(scope=[\"'](module|package|session)[\"']")


def test_every_module_sharing_a_fixture_runs_on_one_worker():
    sharing = sorted(path.name for path in [*ROOT.glob("test/test_*.py"),
                                            *ROOT.glob("src/*/test/test_*.py")]
                     if MODULE_FIXTURE.search(path.read_text()))
    assert sharing, "no module-scoped fixture found: the pattern no longer matches the suite"
    assert [name for name in sharing if name not in XDIST_GROUPS] == [], sharing


def test_every_package_test_folder_is_collected():
    """pytest.ini's testpaths name every package's test/ folder, so a moved test still runs."""
    import configparser

    root = Path(__file__).resolve().parents[1]
    config = configparser.ConfigParser()
    config.read(root / "pytest.ini")
    listed = set(config["pytest"]["testpaths"].split())
    folders = {p.relative_to(root).as_posix() for p in (root / "src").glob("*/test")
               if any(p.glob("test_*.py"))}
    assert folders \
        <= listed, f"add to pytest.ini's testpaths: {', '.join(sorted(folders - listed))}"
