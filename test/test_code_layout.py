"""
The house rules of docs/architecture.md that code can check.

The house rules of docs/architecture.md ("Where things live") that code can check: no module
of a package imports one that imports it back (at any depth, function-level imports included:
those are how a circle hides), and no file runs past ~500 lines unless the architecture names it
with its reason.
"""

from __future__ import annotations

import ast
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"
LINES_MAX = 500
ARCHITECTURE = ROOT / "docs" / "architecture.md"


def package_imports(package_dir: Path) -> dict[str, set[str]]:
    """
    Map each module of the package to the package's modules it imports.

    Each module of the package (by name) -> the package's modules it imports, anywhere in it
    but under ``if TYPE_CHECKING:`` (an annotation's import, which never runs).
    """
    package = package_dir.name
    modules = {p.stem: p for p in package_dir.glob("*.py") if p.stem != "__init__"}
    graph: dict[str, set[str]] = {}
    for name, path in modules.items():
        found: set[str] = set()
        tree = ast.parse(path.read_text(), str(path))
        guards = [block for block in ast.walk(tree) if isinstance(block, ast.If)
                  and ast.unparse(block.test) in ("TYPE_CHECKING", "typing.TYPE_CHECKING")]
        typing_only = {id(n) for block in guards for n in ast.walk(block)}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and id(node) not in typing_only:
                if node.level == 1:
                    target = node.module or ""
                elif node.level == 0 and node.module and node.module.startswith(package + "."):
                    target = node.module.split(".")[1]
                else:
                    continue
                if target:
                    found.add(target.split(".")[0])
                else:  # from . import module
                    found.update(alias.name for alias in node.names)
        graph[name] = {m for m in found if m in modules and m != name}
    return graph


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Return every elementary circle by depth-first search, each once (from its least member)."""
    found: list[list[str]] = []

    def visit(start: str, node: str, path: list[str]) -> None:
        for nxt in sorted(graph[node]):
            if nxt == start:
                found.append(path + [start])
            elif nxt > start and nxt not in path:
                visit(start, nxt, path + [nxt])

    for start in sorted(graph):
        visit(start, start, [start])
    return found


def python_packages() -> list[Path]:
    return sorted(p.parent for p in SRC.glob("*/*/__init__.py") if p.parent.name
                  == p.parent.parent.name)


def test_the_package_list_is_found():
    names = [p.name for p in python_packages()]
    assert {"tentacle_bag", "tentacle_bringup", "tentacle_experiments",
            "tentacle_model"} <= set(names), names


def test_no_package_has_an_import_circle():
    circles = [f"{package.name}: {' -> '.join(c)}" for package in python_packages()
               for c in cycles(package_imports(package))]
    assert not circles, ("modules that import each other (move the shared part to a lower "
                         "module): " + "; ".join(circles))


def test_a_circle_is_caught_and_an_annotation_import_is_not_one(tmp_path):
    package = tmp_path / "pkg"
    package.mkdir()
    (package / "__init__.py").write_text("")
    (package / "a.py").write_text("from .b import x\n")
    (package / "b.py").write_text("def f():\n    from pkg.c import y\n")
    (package / "c.py").write_text("from . import a\n")
    (package / "d.py").write_text("from typing import TYPE_CHECKING\n"
                                  "if TYPE_CHECKING:\n    from .e import E\n")
    (package / "e.py").write_text("from .d import x\n")
    assert cycles(package_imports(package)) == [["a", "b", "c", "a"]]


def test_a_long_file_is_justified_in_the_architecture():
    text = ARCHITECTURE.read_text()
    files = [p for p in ROOT.glob("*/**/*.py")
             if p.relative_to(ROOT).parts[0] in ("src", "benchmarks", "test",
                                                 "tools")]
    long = {p.relative_to(ROOT).as_posix(): len(p.read_text().splitlines()) for p in files}
    unexplained = [f"{path} ({lines} lines)" for path, lines in sorted(long.items())
                   if lines > LINES_MAX and not re.search(rf"`{re.escape(Path(path).name)}`",
                                                          text)]
    assert not unexplained, (f"over {LINES_MAX} lines and not named in docs/architecture.md with "
                             "its reason "
                             "(split it by concept, or say there why not): "
                             + ", ".join(unexplained))
