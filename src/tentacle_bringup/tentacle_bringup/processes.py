"""
The process starter: a node graph run as separate processes, as ``ros2 launch`` would.

Each node is the installed executable (``install/PKG/lib/PKG/EXE``, the file
``ros2 run`` starts) with ``--ros-args`` parameters; its output goes to a log file.
The graph gets its own ROS_DOMAIN_ID and localhost-only discovery, so concurrent runs
on one machine never hear each other. A node may be started on a ``virtual_hosts.Host``
instead of this machine: inside that host's network namespace, with its discovery variables.
"""

from __future__ import annotations

import fcntl
import os
import signal
import subprocess
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

from .graphs import GraphNode
from .virtual_hosts import Host


class GraphError(RuntimeError):
    """A node of the graph failed; the message names it and points at its log."""


def executable_path(package: str, executable: str) -> Path:
    """Where ``ros2 run PKG EXE`` finds the executable, from AMENT_PREFIX_PATH."""
    for prefix in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        candidate = Path(prefix) / "lib" / package / executable
        if candidate.is_file():
            return candidate
    raise GraphError(f"executable '{executable}' of package '{package}' not found on "
                     "AMENT_PREFIX_PATH "
                     "(run through ./tentacle, or source install/setup.bash)")


def ros_value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return value if value else "''"
    if isinstance(value, (list, tuple)):
        return "[" + ",".join(ros_value(v) for v in value) + "]"
    return repr(float(value)) if isinstance(value, float) else str(value)


def isolated_environment(domain_id: int) -> dict[str, str]:
    env = dict(os.environ)
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_LOCALHOST_ONLY", None)
    env["PYTHONUNBUFFERED"] = "1"
    return env


DOMAIN_IDS = range(1,
                   # ROS's valid ids on Linux are 0..101 (and 215..232); 0 is every user's default
                   102)
DOMAIN_LOCK_DIR = Path(tempfile.gettempdir()) / "tentacle-domains"
_held_domain: tuple[int, IO[str]] | None = None


def free_domain_id() -> int:
    """
    Claim this process's own ROS domain id: the first of 1..101 no other process holds.

    The lock (``DOMAIN_LOCK_DIR/<id>.lock``, fcntl) is held until the process ends, so concurrent
    runs and test sessions on one machine never share a domain; every call returns the same id.
    """
    global _held_domain
    if _held_domain is not None:
        return _held_domain[0]
    DOMAIN_LOCK_DIR.mkdir(parents=True, exist_ok=True)
    for domain_id in DOMAIN_IDS:
        handle = open(DOMAIN_LOCK_DIR / f"{domain_id}.lock", "w")
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.close()
            continue
        _held_domain = (domain_id, handle)
        return domain_id
    raise GraphError(f"every ROS domain id {DOMAIN_IDS.start}..{DOMAIN_IDS.stop - 1} is held by "
                     "another run "
                     f"(lock files in {DOMAIN_LOCK_DIR})")


@dataclass
class NodeSpec:
    package: str
    executable: str
    name: str
    params_files: list[Path] = field(default_factory=list)
    parameters: dict[str, Any] = field(default_factory=dict)
    niceness: int = 0  # > 0: yields the CPU to the graph's other nodes (os.nice)
    namespace: str = ""  # e.g. /lab1: the node and its topics there ('' = the root)
    node_parameters: dict[str,
                          dict[str,
                               Any]] = field(default_factory=dict)  # a process of several nodes

    @classmethod
    def of(cls, node: GraphNode, params_file: Path, parameters: dict[str, Any] | None = None,
           niceness: int = 0) -> NodeSpec:
        """Return ``node`` of a graph as ``ros2 launch`` starts it, ``parameters`` on top."""
        return cls(node.package, node.executable, node.name,
                   [params_file] if node.reads_file else [],
                   {**node.parameters, **(parameters or {})}, niceness,
                   node_parameters=node.node_parameters)

    def command(self, node_params_file: Path | None = None) -> list[str]:
        """
        Return the process's command line.

        The process's command line; ``node_params_file``: ``node_parameters`` written out
        (``write_node_parameters``). A process of several nodes keeps their own names.
        """
        cmd = [str(executable_path(self.package, self.executable)), "--ros-args"]
        if not self.node_parameters:
            cmd += ["-r", f"__node:={self.name}"]
        if self.namespace:
            cmd += ["-r", f"__ns:={self.namespace}"]
        for path in [*self.params_files, *([node_params_file] if node_params_file else [])]:
            cmd += ["--params-file", str(path)]
        for key, value in self.parameters.items():
            cmd += ["-p", f"{key}:={ros_value(value)}"]
        return cmd


def write_node_parameters(node_parameters: dict[str, dict[str, Any]], path: Path) -> Path:
    """Write a ROS parameter file of one section per node name, any namespace (``/**/<name>``)."""
    import yaml

    path.write_text(yaml.safe_dump({f"/**/{name}": {"ros__parameters": values}
                                    for name, values in node_parameters.items()}, sort_keys=False))
    return path


class Graph:
    """Processes of one graph; ``stop`` ends them in reverse start order with SIGINT."""

    def __init__(self, log_dir: Path, domain_id: int):
        self.log_dir = log_dir
        self.env = isolated_environment(domain_id)
        self.processes: list[tuple[NodeSpec, subprocess.Popen, Path]] = []

    def start(self, spec: NodeSpec, host: Host | None = None, cwd: Path | None = None) -> None:
        """Start ``spec`` here, or on ``host`` (its namespace and discovery), in ``cwd``."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        prefix = spec.namespace.strip("/").replace("/", "_")
        log_path = self.log_dir / (f"{prefix}_{spec.name}.log" if prefix else f"{spec.name}.log")
        log = log_path.open("w")
        niceness = spec.niceness
        node_file = (write_node_parameters(spec.node_parameters,
                                           log_path.with_suffix(".params.yaml"))
                     if spec.node_parameters else None)
        command, env = spec.command(node_file), self.env
        if host is not None:
            command, env = host.wrap(command), {**env, **host.environment}
        process = subprocess.Popen(command, stdout=log, stderr=subprocess.STDOUT, env=env, cwd=cwd,
                                   start_new_session=True,
                                   preexec_fn=(lambda: os.nice(niceness)) if niceness > 0
                                   else None)
        self.processes.append((spec, process, log_path))

    def check(self) -> None:
        for spec, process, log_path in self.processes:
            code = process.poll()
            if code is not None:
                tail = log_path.read_text(errors="replace").strip().splitlines()[-5:]
                raise GraphError(f"node {spec.name} exited with code {code}; its log {log_path} "
                                 "ends:\n  "
                                 + "\n  ".join(tail))

    def sim_time_nodes(self) -> int:
        """How many started nodes run on sim time (each subscribes to /clock)."""
        return sum(bool(spec.parameters.get("use_sim_time")) for spec, _, _ in self.processes)

    def log_text(self, name: str) -> str:
        """Node ``name``'s log so far."""
        for spec, _, log_path in self.processes:
            if spec.name == name:
                return log_path.read_text(errors="replace")
        raise GraphError(f"no node '{name}' in this graph")

    def log_has(self, name: str, text: str) -> bool:
        """Tell whether node ``name``'s log holds ``text`` yet."""
        return text in self.log_text(name)

    def stop(self, timeout_s: float = 10.0) -> list[str]:
        """SIGINT every node (last started first); returns the names that needed SIGKILL."""
        killed = []
        for spec, process, _ in reversed(self.processes):
            if process.poll() is None:
                process.send_signal(signal.SIGINT)
                try:
                    process.wait(timeout=timeout_s)
                except subprocess.TimeoutExpired:
                    process.kill()
                    process.wait()
                    killed.append(spec.name)
        return killed
