"""bench_pid: PID on the bench's measured strain -> heater duty (thesis §3.4, eq. 3.6).

Runs on each strain sample's arrival (no extra timer latency), at most ``rate_hz``
on the node's clock; dt comes from the samples' stamps. Gains are parameters with
the names of ``tentacle_control.pid.Pid``; a new gain set is validated whole before it
is swapped in. Without a fresh sample for ``stale_after_s`` the node commands 0.
"""

from __future__ import annotations

import math

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from std_msgs.msg import Float64
from tentacle_msgs.msg import DutyCycle, Strain

from tentacle_model import node_support as ns

from .pid import ANTIWINDUP_STRATEGIES, Pid, PidGains

GAIN_NAMES = ("p", "i", "d", "u_clamp_max", "u_clamp_min", "i_clamp_max", "i_clamp_min",
              "antiwindup_strategy", "tracking_time_constant", "error_deadband")


def gains_from(values: dict) -> PidGains:
    """A validated PidGains from parameter values (numbers as float); raises ValueError."""
    gains = PidGains(**{k: (v if k == "antiwindup_strategy" else float(v)) for k, v in values.items()})
    gains.validate()
    return gains


def declare_pid_parameters(node: Node, defaults: PidGains) -> PidGains:
    """Declare the PID parameters (same names as Pid's arguments) and return the set."""
    values = {
        "p": ns.declare(node, "p", defaults.p, "proportional gain (duty per unit strain)"),
        "i": ns.declare(node, "i", defaults.i, "integral gain (duty per strain second)"),
        "d": ns.declare(node, "d", defaults.d, "derivative gain (duty per strain/s)"),
        "u_clamp_max": ns.declare(node, "u_clamp_max", defaults.u_clamp_max, "output maximum", low=0.0, high=1.0),
        "u_clamp_min": ns.declare(node, "u_clamp_min", defaults.u_clamp_min, "output minimum", low=0.0, high=1.0),
        "i_clamp_max": ns.declare(node, "i_clamp_max", defaults.i_clamp_max, "integral term maximum"),
        "i_clamp_min": ns.declare(node, "i_clamp_min", defaults.i_clamp_min, "integral term minimum"),
        "antiwindup_strategy": ns.declare(node, "antiwindup_strategy", defaults.antiwindup_strategy,
                                          f"one of {', '.join(ANTIWINDUP_STRATEGIES)}"),
        "tracking_time_constant": ns.declare(node, "tracking_time_constant", defaults.tracking_time_constant,
                                             "back-calculation Tt, s (0 = automatic)", low=0.0),
        "error_deadband": ns.declare(node, "error_deadband", defaults.error_deadband,
                                     "no integration while |error| <= this", low=0.0),
    }
    return gains_from(values)


class BenchPid(Node):
    def __init__(self, node_name: str = "bench_pid") -> None:
        super().__init__(node_name)
        defaults = PidGains(3.0, 0.5, 0.3, u_clamp_max=0.5, u_clamp_min=0.0, i_clamp_max=0.5, i_clamp_min=-0.5,
                            antiwindup_strategy="conditional_integration")
        gains = declare_pid_parameters(self, defaults)
        self.rate_hz = ns.declare(self, "rate_hz", 40.0, "maximum control rate on the node's clock, Hz",
                                  read_only=True, low=0.1, high=1000.0)
        self.channel = ns.declare(self, "channel", 0, "heater channel", read_only=True, low=0, high=255)
        self.stale_after_s = ns.declare(self, "stale_after_s", 0.5, "no sample this long: command 0",
                                        read_only=True, low=0.01, high=60.0)
        self.pid = Pid(**{name: getattr(gains, name) for name in GAIN_NAMES})
        self.controller = self.pid  # anything with Pid.compute's signature
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.reference: float | None = None
        self.last_stamp_s: float | None = None
        self.last_strain: float | None = None
        self.last_arrival_s = -math.inf
        self.pub_duty = self.create_publisher(DutyCycle, ns.DUTY_CYCLE, ns.COMMAND_QOS)
        self.create_subscription(Strain, ns.BENCH_STRAIN, self.on_strain, ns.SENSOR_QOS)
        self.create_subscription(Float64, ns.BENCH_STRAIN_REFERENCE, self.on_reference, ns.REFERENCE_QOS)
        self.create_timer(0.1, self.check_stale)

    def on_set_parameters(self, params):
        changes = {p.name: p.value for p in params if p.name in GAIN_NAMES}
        if not changes:
            return SetParametersResult(successful=True)
        current = self.pid.gains
        merged = {name: changes.get(name, getattr(current, name)) for name in GAIN_NAMES}
        try:
            candidate = gains_from(merged)
        except (TypeError, ValueError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        self.pid.set_gains(candidate)
        return SetParametersResult(successful=True)

    def on_reference(self, msg: Float64) -> None:
        if not math.isfinite(msg.data):
            self.get_logger().warning(f"non-finite strain reference {msg.data} ignored", throttle_duration_sec=5.0)
            return
        self.reference = msg.data

    def on_strain(self, msg: Strain) -> None:
        stamp_s = ns.stamp_seconds(msg.header.stamp)
        self.last_arrival_s = self.get_clock().now().nanoseconds * 1e-9
        if self.reference is None:
            return
        if self.last_stamp_s is None:
            self.last_stamp_s, self.last_strain = stamp_s, msg.strain
            return
        dt = stamp_s - self.last_stamp_s
        if dt < 1.0 / self.rate_hz - 1e-6:
            return  # faster than the configured rate (or a duplicate/out-of-order sample)
        strain_rate = (msg.strain - self.last_strain) / dt
        self.last_stamp_s, self.last_strain = stamp_s, msg.strain
        duty = self.controller.compute(self.reference - msg.strain, dt, error_dot=-strain_rate)
        self.publish(duty, msg.header.stamp)

    def publish(self, duty: float, stamp) -> None:
        out = DutyCycle()
        out.header.stamp = stamp
        out.channels = [self.channel]
        out.duty = [float(duty)]
        self.pub_duty.publish(out)

    def check_stale(self) -> None:
        now_s = self.get_clock().now().nanoseconds * 1e-9
        if self.reference is not None and now_s - self.last_arrival_s > self.stale_after_s and self.last_stamp_s:
            self.get_logger().warning("no strain sample: commanding duty 0", throttle_duration_sec=5.0)
            self.publish(0.0, self.get_clock().now().to_msg())
            self.pid.reset()
            self.last_stamp_s = None


def main(args: list[str] | None = None) -> int:
    return ns.spin_node(BenchPid, "bench_pid", args)


if __name__ == "__main__":
    raise SystemExit(main())
