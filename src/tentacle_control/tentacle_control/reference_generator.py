"""reference_generator: publishes a reference trajectory (``references.parse_reference``).

Time starts at the first tick of the node's clock (with use_sim_time: once /clock has
arrived). After the trajectory ends the last value is held and ``finished`` is logged.
"""

from __future__ import annotations

from rclpy.node import Node
from std_msgs.msg import Float64

from tentacle_model import node_support as ns

from .references import ReferenceError, parse_reference


class ReferenceGenerator(Node):
    def __init__(self) -> None:
        super().__init__("reference_generator")
        spec = ns.declare(self, "reference", "step:1.0:1.5", "step:A:B | steps:A:B:STEP | sine:C:AMP:PERIOD_S",
                          read_only=True)
        lead_s = ns.declare(self, "lead_s", 20.0, "time at the first level, s", read_only=True, low=0.0)
        hold_s = ns.declare(self, "hold_s", 60.0, "time per later level (sine: duration), s", read_only=True,
                            low=0.001)
        topic = ns.declare(self, "topic", ns.BENCH_STRAIN_REFERENCE, "output topic (std_msgs/Float64)",
                           read_only=True)
        rate_hz = ns.declare(self, "rate_hz", 40.0, "publish rate, Hz", read_only=True, low=0.1, high=1000.0)
        try:
            self.reference = parse_reference(spec, lead_s=lead_s, hold_s=hold_s)
        except ReferenceError as error:
            raise ValueError(str(error)) from None
        self.pub = self.create_publisher(Float64, topic, ns.REFERENCE_QOS)
        self.start_ns: int | None = None
        self.finished = False
        self.create_timer(1.0 / rate_hz, self.on_tick)
        self.get_logger().info(f"reference {spec}: {self.reference.duration_s:.1f} s on {topic}")

    def on_tick(self) -> None:
        now = self.get_clock().now().nanoseconds
        if now == 0:
            return  # use_sim_time and no /clock yet
        if self.start_ns is None:
            self.start_ns = now
        t = (now - self.start_ns) * 1e-9
        self.pub.publish(Float64(data=self.reference.value(t)))
        if not self.finished and t >= self.reference.duration_s:
            self.finished = True
            self.get_logger().info("finished")


def main(args: list[str] | None = None) -> int:
    return ns.spin_node(ReferenceGenerator, "reference_generator", args)


if __name__ == "__main__":
    raise SystemExit(main())
