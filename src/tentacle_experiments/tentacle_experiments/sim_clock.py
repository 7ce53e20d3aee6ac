"""
The experiment runner's own rclpy node: ``RunnerNode``, and ``SimClock``, its view of /clock.

The runner's ROS adapters (``SimClock`` here, ``program_graph_run.ProgramClient``) each take a
context of their own in the graph's domain, so that they never share rclpy's global one with a
caller that has its own.
"""

from __future__ import annotations

import os
import time

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock

from tentacle_bringup import isolated_environment


class RunnerNode:
    """An rclpy node of the runner's, on a context and executor of its own in ``domain_id``."""

    def __init__(self, domain_id: int, name: str):
        os.environ.update(isolated_environment(domain_id))
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        self._node = rclpy.create_node(name, context=self._context)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)

    def close(self) -> None:
        self._executor.shutdown()
        self._node.destroy_node()
        rclpy.shutdown(context=self._context)


class SimClock(RunnerNode):
    """
    /clock, followed from the runner's own process.

    Follows /clock from the runner's own process (the mock driver publishes it when faster than
    real time).

    ``elapsed_s`` counts from the mock's sim time 0, learnt from its diagnostics (their stamp less
    their ``sim_time_s``): the first /clock this process hears can come seconds of sim time after
    it, while discovery completes, and a run timed from it would outlast its experiment.
    """

    def __init__(self, domain_id: int):
        super().__init__(domain_id, "experiment_runner")
        self.first_ns: int | None = None
        self.origin_ns: int | None = None  # the mock's sim time 0
        self.now_ns = 0
        self._node.create_subscription(Clock, "/clock", self._on_clock, QoSProfile(depth=10))
        self._node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics,
                                       QoSProfile(depth=10))

    def _on_clock(self, msg) -> None:
        ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if self.first_ns is None:
            self.first_ns = ns
        self.now_ns = ns

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        if self.origin_ns is not None:
            return
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        for status in msg.status:
            sim_time_s = next((kv.value for kv in status.values if kv.key == "sim_time_s"), None)
            if sim_time_s is not None and stamp_ns > 0:
                self.origin_ns = stamp_ns - int(round(float(sim_time_s) * 1e9))
                return

    @property
    def elapsed_s(self) -> float:
        origin = self.origin_ns if self.origin_ns is not None else self.first_ns
        return 0.0 if origin is None else max(0.0, (self.now_ns - origin) * 1e-9)

    def spin(self, seconds: float, until_s: float | None = None) -> None:
        """Take messages for ``seconds`` of wall time, or until ``elapsed_s`` is ``until_s``."""
        end = time.monotonic() + seconds
        while time.monotonic() < end and (until_s is None or self.elapsed_s < until_s):
            self._executor.spin_once(timeout_sec=max(0.0, min(0.05, end - time.monotonic())))
