"""Helpers for tests that run real nodes over DDS (the session's isolated domain)."""

from __future__ import annotations

import os
import time
from pathlib import Path

import rclpy
from rclpy.executors import SingleThreadedExecutor

from tentacle_bringup import Graph, NodeSpec


# A probe's /duty_cycle commands name their sender, as the drivers' owner rule requires.
SENDER = "probe"


def start_graph(tmp_path: Path, *specs: NodeSpec) -> Graph:
    graph = Graph(tmp_path / "logs", int(os.environ["ROS_DOMAIN_ID"]))
    for spec in specs:
        graph.start(spec)
    return graph


class Probe:
    """An in-process rclpy node with its own context, spun on demand."""

    def __init__(self, name: str):
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node(name, context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition, timeout_s: float) -> bool:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.02)
            if condition():
                return True
        return False

    def spin_for(self, seconds: float) -> None:
        self.spin_until(lambda: False, seconds)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
