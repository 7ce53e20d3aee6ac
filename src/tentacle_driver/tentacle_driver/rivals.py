"""
A second driver on one bench: another publisher of the driver's sample topic.

Two drivers (a second mock started by mistake, a ``ros2 bag play`` of an old run, a driver in the
same namespace on another host) interleave their samples under one topic, and the controllers
close their loops on both at once. The DDS graph shows every publisher of a topic, so each driver
checks its own sample topic with its diagnostics: while anyone else publishes there it stops
publishing samples and holds every heater at 0 (``DutyGuard.hold``), says who on /diagnostics,
and resumes once it is alone again. ``allow_second_driver`` turns the check off for a lab that
means it (a replayed bag beside a live driver, on purpose).
"""

from __future__ import annotations

from rclpy.node import Node
from rclpy.publisher import Publisher

from .duty_guard import DutyGuard


class RivalDrivers:
    """Watches ``publisher``'s topic for publishers that are not ``node``."""

    def __init__(self, node: Node, publisher: Publisher, allowed: bool):
        self.node = node
        self.publisher = publisher
        self.allowed = allowed
        self.names: list[str] = []

    def _others(self) -> list[str]:
        topic = self.publisher.topic_name
        infos = self.node.get_publishers_info_by_topic(topic)
        names = [f"{info.node_namespace.rstrip('/')}/{info.node_name}" for info in infos]
        own = f"{self.node.get_namespace().rstrip('/')}/{self.node.get_name()}"
        if own in names:
            names.remove(own)  # this driver's own publisher, once
        return sorted(names)

    def check(self, guard: DutyGuard) -> None:
        """Hold ``guard`` while another publisher is on the topic, release it once none is."""
        if self.allowed:
            return
        names = self._others()
        # new, or its name now known (discovery names a node late)
        if names and names != self.names:
            message = (f"another publisher on {self.publisher.topic_name} ({', '.join(names)}): "
                       "two drivers "
                       "would mix their samples; samples stopped and every heater at 0 until it "
                       "is gone "
                       "(allow_second_driver:=true to run beside it)")
            guard.hold(message)
            self.node.get_logger().error(message)
        elif not names and self.names:
            guard.release_hold()
            self.node.get_logger().warning(f"{self.publisher.topic_name}: alone again, samples "
                                           "resume")
        self.names = names
