"""Every launch file names executables that the packages install and parameter files that exist.

``launch`` is not installable here, so the files are read as Python source (AST) instead.
"""

import ast
import re
from pathlib import Path

import pytest
import yaml

SRC = Path(__file__).resolve().parents[1] / "src"
LAUNCH_FILES = sorted((SRC / "tentacle_bringup" / "launch").glob("*.launch.py"))


def entry_points(package: str) -> set[str]:
    text = (SRC / package / "setup.py").read_text()
    return set(re.findall(r'"(\w+) = ' + package + r"\.", text))


def launched_nodes(path: Path):
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Call) and getattr(node.func, "id", "") == "Node":
            yield {kw.arg: kw.value for kw in node.keywords}


def test_there_are_launch_files():
    assert LAUNCH_FILES


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_launch_file_executables_and_parameters_exist(path):
    yaml_names = {m for m in re.findall(r'"(\w+\.yaml)"', path.read_text())}
    for name in yaml_names:
        config = SRC / "tentacle_bringup" / "config" / name
        assert config.is_file(), f"{path.name}: {name} missing"
        assert isinstance(yaml.safe_load(config.read_text()), dict)
    nodes = list(launched_nodes(path))
    assert nodes
    params = {}
    for name in yaml_names:
        params.update(yaml.safe_load((SRC / "tentacle_bringup" / "config" / name).read_text()))
    for node in nodes:
        package = node["package"].value
        executable = node["executable"]
        if isinstance(executable, ast.Constant):
            assert executable.value in entry_points(package), f"{package} has no {executable.value}"
        name_node = node["name"]
        if isinstance(name_node, ast.Constant):
            assert f"/**/{name_node.value}" in params, f"{path.name}: no parameters for node {name_node.value} " \
                "in any namespace (a section /**/<name>)"
        elif isinstance(name_node, ast.Name) and name_node.id == "driver":  # named after its executable
            for driver in entry_points("tentacle_driver") & {"mock_driver", "serial_driver"}:
                assert f"/**/{driver}" in params, f"{path.name}: no parameters for driver:={driver}"
        else:  # a name built per instance (the six axis controllers): their shared sections are checked below
            assert isinstance(name_node, ast.JoinedStr), f"{path.name}: unexpected node name"
    # The driver argument's default is a real executable too.
    default = re.search(r'"driver", default_value="(\w+)"', path.read_text())
    if default:
        assert default.group(1) in entry_points("tentacle_driver")


def test_tentacle_launch_picks_an_existing_controller_section_for_six_axes():
    text = (SRC / "tentacle_bringup" / "launch" / "tentacle.launch.py").read_text()
    config = yaml.safe_load((SRC / "tentacle_bringup" / "config" / "tentacle.yaml").read_text())
    for controller in re.findall(r'chosen not in \(([^)]*)\)', text)[0].replace('"', "").split(","):
        section = config[controller.strip()]["ros__parameters"]
        assert section["controller"] == controller.strip()
    assert "AXES = TENTACLE_AXES" in text  # the six axes, named in one place
    from tentacle_model.topics import TENTACLE_AXES
    assert TENTACLE_AXES == ("x1", "y1", "x2", "y2", "x3", "y3")
    assert "/**/mock_driver" in config and "/**/serial_driver" in config


@pytest.mark.parametrize("path", LAUNCH_FILES, ids=lambda p: p.name)
def test_every_node_runs_on_one_host_of_the_split_the_driver_beside_the_bench(path):
    text = path.read_text()
    assert "*network_arguments()" in text, f"{path.name}: no discovery / host arguments"
    assert "*graph_arguments()" in text, f"{path.name}: no namespace / use_sim_time / port arguments"
    for node in launched_nodes(path):
        condition = node.get("condition")
        assert isinstance(condition, ast.Call) and condition.func.id == "on_host", \
            f"{path.name}: node {ast.unparse(node['executable'])} has no host"
        role = condition.args[0].value
        assert role == ("bench" if node["package"].value == "tentacle_driver" else "workstation"), \
            f"{path.name}: {node['package'].value} on host {role}"


def test_launch_support_defaults_to_localhost_discovery_and_the_whole_graph():
    tree = ast.parse((SRC / "tentacle_bringup" / "tentacle_bringup" / "launch_support.py").read_text())
    defaults = {call.args[0].value: kw.value.value for call in ast.walk(tree)
                if isinstance(call, ast.Call) and getattr(call.func, "id", "") == "DeclareLaunchArgument"
                for kw in call.keywords if kw.arg == "default_value"}
    assert defaults == {"discovery_range": "LOCALHOST", "static_peers": "", "host": "all",
                        "namespace": "", "use_sim_time": "false", "port": ""}
