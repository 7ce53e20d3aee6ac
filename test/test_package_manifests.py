"""
Every import of a package's code is declared in its package.xml.

Every import of a package's code is declared in its package.xml with a rosdep key, so that
`rosdep install --from-paths src` on a normal ROS install brings everything the code needs.
"""

from __future__ import annotations

import ast
import sys
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
PACKAGES = sorted(p.parent.name for p in SRC.glob("*/package.xml")
                  if (p.parent / p.parent.name).is_dir())
# Python modules that are not ROS packages, and their rosdep keys (rosdistro's python.yaml).
ROSDEP_KEYS = {
    "numpy": "python3-numpy", "scipy": "python3-scipy", "yaml": "python3-yaml",
    "serial": "python3-serial",
    "matplotlib": "python3-matplotlib", "rosbags": "python3-rosbags-pip",
    "pytest": "python3-pytest",
    "hypothesis": "python3-hypothesis", "tqdm": "python3-tqdm",
}
# ROS packages whose Python module has the package's name.
ROS_MODULES = {"rclpy", "builtin_interfaces", "std_msgs", "std_srvs", "sensor_msgs",
               "diagnostic_msgs", "rosgraph_msgs", "rcl_interfaces",
               "ament_index_python", "launch", "launch_ros", "tentacle_msgs",
               *(p for p in PACKAGES)}


def imported_modules(files: list[Path]) -> set[str]:
    names: set[str] = set()
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, ast.Import):
                names.update(alias.name.split(".")[0] for alias in node.names)
            elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                names.add(node.module.split(".")[0])
    return {n for n in names if n not in sys.stdlib_module_names and n != "__future__"}


def declared(package: str, *tags: str) -> set[str]:
    root = ET.parse(SRC / package / "package.xml").getroot()
    return {element.text.strip() for tag in tags for element in root.iter(tag) if element.text}


def keys_for(package: str, modules: set[str]) -> set[str]:
    unknown = sorted(m for m in modules if m not in ROSDEP_KEYS and m not in ROS_MODULES)
    assert not unknown, (
        f"{package}: no rosdep key known for {', '.join(unknown)} (add it to ROSDEP_KEYS)")
    return {ROSDEP_KEYS.get(m, m) for m in modules} - {package}


@pytest.mark.parametrize("package", PACKAGES)
def test_every_import_is_a_declared_dependency(package):
    code = [p for p in (SRC / package / package).rglob("*.py")]
    code += [p for p in (SRC / package / "launch").glob("*.py")]
    needed = keys_for(package, imported_modules(code))
    missing = needed - declared(package, "depend", "exec_depend")
    assert not missing, (
        f"src/{package}/package.xml: add <exec_depend> for {', '.join(sorted(missing))}")
    tests = list((SRC / package / "test").glob("*.py"))
    needed_by_tests = keys_for(package, imported_modules(tests))
    missing = needed_by_tests - declared(package, "depend", "exec_depend", "test_depend")
    assert not missing, (
        f"src/{package}/package.xml: add <test_depend> for {', '.join(sorted(missing))}")


def test_the_manifests_are_format_3():
    for package in PACKAGES:
        assert ET.parse(SRC / package / "package.xml").getroot().get("format") == "3", package


def test_the_model_package_is_plain_python():
    """
    The model package is plain Python.

    tentacle_model (plant, models, identification, topic names) runs without ROS: no rclpy and
    no message package, in its code or its package.xml.
    """
    code = list((SRC / "tentacle_model" / "tentacle_model").rglob("*.py"))
    ros = sorted(m for m in imported_modules(code) if m in ROS_MODULES - {"tentacle_model"})
    assert not ros, (
        f"tentacle_model imports {', '.join(ros)}; ROS belongs in tentacle_ros or the node "
        "packages")
    declared_ros = declared("tentacle_model", "depend",
                            "exec_depend") & (ROS_MODULES - {"tentacle_model"})
    assert not declared_ros, (
        f"src/tentacle_model/package.xml depends on {', '.join(sorted(declared_ros))}")


def public_packages() -> list[str]:
    """Return the packages whose ``__init__.py`` names what others may import (``__all__``)."""
    found = []
    for package in PACKAGES:
        init = SRC / package / package / "__init__.py"
        if init.is_file() and any(isinstance(node,
                                             ast.Assign) and any(getattr(t, "id", "") == "__all__"
                                                                 for t in node.targets)
                                  for node in ast.parse(init.read_text()).body):
            found.append(package)
    return found


def test_a_package_with_public_names_is_imported_only_through_them():
    """
    A package with public names is imported only through them.

    docs/architecture.md, "Public names": outside its own folder, a package that lists its
    public names in ``__init__`` is imported as ``from pkg import name``, never ``pkg.module``.
    """
    root = SRC.parent
    public = public_packages()
    assert "tentacle_bag" in public
    files = [p for p in root.glob("*/**/*.py")
             if p.relative_to(root).parts[0] not in (".venv", "build", "install", "log")]
    reaching = []
    for path in files:
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            modules = ([alias.name for alias in node.names] if isinstance(node, ast.Import)
                       else [node.module] if isinstance(node,
                                                        ast.ImportFrom) and node.level == 0
                       and node.module
                       else [])
            for module in modules:
                head, _, rest = module.partition(".")
                if head in public and rest and SRC / head not in path.parents:
                    reaching.append(f"{path.relative_to(root)}: {module}")
    assert not reaching, "import through the package's __init__ instead: " + "; ".join(reaching)
