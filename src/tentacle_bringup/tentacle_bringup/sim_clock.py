"""SimClock: the experiment runner's view of /clock (the one ROS adapter of the runner)."""

from __future__ import annotations

import os
import time

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock

from .graph import isolated_environment


class SimClock:
    """Follows /clock from the runner's own process (the mock driver publishes it when faster than real time)."""

    def __init__(self, domain_id: int):
        os.environ.update(isolated_environment(domain_id))
        self._context = rclpy.Context()
        rclpy.init(context=self._context)
        self._node = rclpy.create_node("experiment_runner", context=self._context)
        self._executor = SingleThreadedExecutor(context=self._context)
        self._executor.add_node(self._node)
        self.first_ns: int | None = None
        self.now_ns = 0
        self._node.create_subscription(Clock, "/clock", self._on_clock, QoSProfile(depth=10))

    def _on_clock(self, msg) -> None:
        ns = msg.clock.sec * 1_000_000_000 + msg.clock.nanosec
        if self.first_ns is None:
            self.first_ns = ns
        self.now_ns = ns

    @property
    def elapsed_s(self) -> float:
        return 0.0 if self.first_ns is None else (self.now_ns - self.first_ns) * 1e-9

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self._executor.spin_once(timeout_sec=max(0.0, min(0.05, end - time.monotonic())))

    def close(self) -> None:
        self._executor.shutdown()
        self._node.destroy_node()
        rclpy.shutdown(context=self._context)
