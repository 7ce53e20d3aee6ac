"""
reference_generator: publishes a reference trajectory.

``target: bench`` (default): one strain reference on ``topic`` (``references.parse_reference``).
``target: tentacle``: the six axis references /tentacle/<axis>/reference in rad
(``tentacle_references.parse_tentacle_reference``: sway:x:A:B, incremental:x:A:B:STEP,
conical:CONE_DEG:PERIOD_S, degrees in the spec).

Time starts at the first tick of the node's clock (with use_sim_time: once /clock has
arrived) at which the output has ``wait_for_subscribers`` subscribers: a reference nobody
hears yet (discovery can take seconds, across hosts or not) would lose its start. After the
trajectory ends the last value is held and ``finished`` is logged and said on /experiment/info
(transient local: what ran, and ``finished`` false from its start, true at its end, so that a
bag of a run cut short says so); its start is logged too
(``references.STARTED_MESSAGE``), for the runners' scoring, and, on the wall clock, the moment
its subscribers are all there (``references.LISTENING_MESSAGE``), which a runner under sim time
awaits before it starts the clock.

The node spins on rclpy's EventsExecutor. In real time it ticks on a steady-clock timer;
with use_sim_time it ticks on /clock itself (a tick per ``1 / rate_hz`` of sim time), not
on a sim-time timer: at the demo's 30x the default executor's timer and time-source
machinery cost this node enough that it fell behind by seconds of sim time, which the
controllers saw as a stalled, then jumping, reference.
"""

from __future__ import annotations

import json

from rclpy.node import Node
from rclpy.qos import QoSProfile
from rosgraph_msgs.msg import Clock as ClockMsg
from std_msgs.msg import Float64, String

from tentacle_model import topics
from tentacle_ros import node_support as ns

from .references import LISTENING_MESSAGE, STARTED_MESSAGE, ReferenceError, parse_reference
from .tentacle_references import AXES, parse_tentacle_reference


class ReferenceGenerator(Node):
    def __init__(self) -> None:
        super().__init__("reference_generator")
        spec = ns.declare(self, "reference", "step:1.0:1.5",
                          "step:A:B | steps:A:B:STEP | sine:C:AMP:PERIOD_S",
                          read_only=True)
        lead_s = ns.declare(self, "lead_s", 20.0, "time at the first level, s", read_only=True,
                            low=0.0)
        hold_s = ns.declare(self, "hold_s", 60.0, "time per later level (sine: duration), s",
                            read_only=True,
                            low=0.001)
        topic = ns.declare(self, "topic", topics.local(topics.BENCH_STRAIN_REFERENCE),
                           "output topic (std_msgs/Float64; a relative name is in this node's "
                           "namespace)",
                           read_only=True)
        rate_hz = ns.declare(self, "rate_hz", 40.0, "publish rate, Hz", read_only=True, low=0.1,
                             high=1000.0)
        self.target = ns.declare(self, "target", "bench",
                                 "bench (one strain topic) | tentacle (six axes)",
                                 read_only=True)
        switches = ns.declare(self, "switches", 4,
                              "tentacle steps:…: how many times the level changes",
                              read_only=True, low=1, high=1000)
        self.wait_for_subscribers = ns.declare(self, "wait_for_subscribers", 0,
                                               "start the trajectory once the "
                                               "output has this many subscribers", read_only=True,
                                               low=0, high=100)
        try:
            if self.target == "tentacle":
                self.reference = parse_tentacle_reference(spec, lead_s=lead_s, hold_s=hold_s,
                                                          switches=switches)
            elif self.target == "bench":
                self.reference = parse_reference(spec, lead_s=lead_s, hold_s=hold_s)
            else:
                raise ReferenceError(f"target '{self.target}' is not bench or tentacle")
        except ReferenceError as error:
            raise ValueError(str(error)) from None
        if self.target == "tentacle":
            self.axis_pubs = [self.create_publisher(Float64,
                                                    topics.local(topics.axis_reference_topic(a)),
                                                    ns.REFERENCE_QOS) for a in AXES]
            topic = f"{self.get_namespace().rstrip('/')}{topics.axis_reference_topic('<axis>')}"
        else:
            self.pub = self.create_publisher(Float64, topic, ns.REFERENCE_QOS)
        self.pub_info = self.create_publisher(String, topics.local(topics.EXPERIMENT_INFO),
                                              ns.REFERENCE_QOS)
        self.info = {"target": self.target, "reference": spec, "lead_s": lead_s,
                     "hold_s": hold_s, "duration_s": self.reference.duration_s}
        self.start_ns: int | None = None
        self.finished = False
        self.period_ns = int(round(1e9 / rate_hz))
        self._next_tick_ns: int | None = None
        self._heard = self.wait_for_subscribers == 0
        if not self._heard:
            self._listening_timer = ns.steady_timer(self, 0.05, self.check_listeners)
        if self.get_parameter("use_sim_time").value:
            self.create_subscription(ClockMsg, "/clock", self.on_clock, QoSProfile(depth=10))
        else:
            ns.steady_timer(self, 1.0 / rate_hz,
                            lambda: self.tick(self.get_clock().now().nanoseconds))
        self.get_logger().info(f"reference {spec}: {self.reference.duration_s:.1f} s on {topic}")

    def _listeners(self) -> int:
        return (self.axis_pubs[0] if self.target == "tentacle"
                else self.pub).get_subscription_count()

    def check_listeners(self) -> None:
        """Log LISTENING_MESSAGE once the output has subscribers (no /clock needed)."""
        if not self._heard and self._listeners() >= self.wait_for_subscribers:
            self._heard = True
            self._listening_timer.cancel()
            self.get_logger().info(LISTENING_MESSAGE)

    def on_clock(self, msg: ClockMsg) -> None:
        """Tick on sim time once a period has passed since the last tick (none replayed)."""
        now = ns.stamp_ns(msg.clock)
        if self._next_tick_ns is not None and now < self._next_tick_ns:
            return
        self._next_tick_ns = now + self.period_ns
        self.tick(now)

    def tick(self, now: int) -> None:
        """Publish the reference at ``now`` (ns on the node's clock)."""
        if now == 0:
            return  # use_sim_time and no /clock yet
        if self.start_ns is None:
            if self._listeners() < self.wait_for_subscribers:
                return
            self.start_ns = now
            self.get_logger().info(f"{STARTED_MESSAGE} {now}")
            self.publish_info(finished=False)
        t = (now - self.start_ns) * 1e-9
        if self.target == "tentacle":
            for pub, value in zip(self.axis_pubs, self.reference.values(t)):
                pub.publish(Float64(data=float(value)))
        else:
            self.pub.publish(Float64(data=self.reference.value(t)))
        if not self.finished and t >= self.reference.duration_s:
            self.finished = True
            self.publish_info(finished=True)
            self.get_logger().info("finished")

    def publish_info(self, finished: bool) -> None:
        """Say on /experiment/info what runs, and, at its end, that it ran to its end."""
        info = {**self.info, "start_ns": self.start_ns, "finished": finished}
        self.pub_info.publish(String(data=json.dumps(info)))


def main(args: list[str] | None = None) -> int:
    return ns.spin_node(ReferenceGenerator, "reference_generator", args, events_executor=True)


if __name__ == "__main__":
    raise SystemExit(main())
