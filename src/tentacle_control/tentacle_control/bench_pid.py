"""bench_pid: PID on the bench's measured strain -> heater duty (thesis §3.4, eq. 3.6).

Runs on each strain sample's arrival (no extra timer latency), at most ``rate_hz``
on the node's clock; dt comes from the samples' stamps. Gains are parameters with
the names of ``tentacle_control.pid.Pid``; a new gain set is validated whole before it
is swapped in. Without a fresh sample for ``stale_after_s`` of wall time the node commands 0.
``falling_lead_s`` (0 here, the thesis's PID; bench_gs's and bench_ffb's configs set it)
cuts the heat early on a falling reference (``tentacle_control.coasting``).

Thermal protection (on by default, every bench controller inherits it, thesis §4.4):
a ``ThermalObserver`` estimates the wire's temperature from the measured power
(/bench/power), the strain and the identified thermal model, corrected by the
thermocouple; a ``HeatingCap`` limits the duty so that the estimate settles at
``temperature_limit_c`` (austenite saturation + margin) however hard the controller
pushes. The estimate goes out on /bench/temperature_estimate; its state and every cap
event on /diagnostics. When the thermocouple and the estimate's expected reading disagree by
more than ``disagreement_cut_c`` (a frozen or detached thermocouple reads cold while the wire
heats), the controller commands 0 and reports ERROR until they agree within half of it.

The node spins on rclpy's EventsExecutor (it takes four sensor streams at 40 Hz times the
mock driver's rate factor); its timers run on the steady clock, which that executor
supports, so the stale check and the diagnostics are in wall time.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import BatteryState, Temperature
from std_msgs.msg import Float64
from tentacle_msgs.msg import BenchStatus, DutyCycle, Strain

from tentacle_model import node_support as ns
from tentacle_model.bench import heater_current_a
from tentacle_model.thermal import DEFAULT_THERMAL_MODEL, HeatingCap, ThermalModel, ThermalModelError, ThermalObserver

from .coasting import FallingReferenceCoast
from .pid import ANTIWINDUP_STRATEGIES, Pid, PidGains

DISAGREEMENT_WARN_C = 5.0  # |thermocouple - expected reading| that flags the thermal model as off
GAIN_NAMES = ("p", "i", "d", "u_clamp_max", "u_clamp_min", "i_clamp_max", "i_clamp_min",
              "antiwindup_strategy", "tracking_time_constant", "error_deadband")


def gains_from(values: dict) -> PidGains:
    """A validated PidGains from parameter values (numbers as float); raises ValueError."""
    gains = PidGains(**{k: (v if k == "antiwindup_strategy" else float(v)) for k, v in values.items()})
    gains.validate()
    return gains


def declare_pid_parameters(node: Node, defaults: PidGains, output_low: float = 0.0) -> PidGains:
    """Declare the PID parameters (same names as Pid's arguments) and return the set; the
    output clamps range over ``output_low`` .. 1 (a heater: 0; an antagonistic pair: -1)."""
    values = {
        "p": ns.declare(node, "p", defaults.p, "proportional gain (duty per unit strain)"),
        "i": ns.declare(node, "i", defaults.i, "integral gain (duty per strain second)"),
        "d": ns.declare(node, "d", defaults.d, "derivative gain (duty per strain/s)"),
        "u_clamp_max": ns.declare(node, "u_clamp_max", defaults.u_clamp_max, "output maximum", low=output_low,
                                  high=1.0),
        "u_clamp_min": ns.declare(node, "u_clamp_min", defaults.u_clamp_min, "output minimum", low=output_low,
                                  high=1.0),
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


def update_gains(pid: Pid, params) -> SetParametersResult:
    """A set-parameters callback's body for a node's Pid: validate the whole new gain set
    (changed names merged over the current ones) before swapping it in; keep the old on error."""
    changes = {p.name: p.value for p in params if p.name in GAIN_NAMES}
    if not changes:
        return SetParametersResult(successful=True)
    merged = {name: changes.get(name, getattr(pid.gains, name)) for name in GAIN_NAMES}
    try:
        candidate = gains_from(merged)
    except (TypeError, ValueError) as error:
        return SetParametersResult(successful=False, reason=str(error))
    pid.set_gains(candidate)
    return SetParametersResult(successful=True)


class BenchPid(Node):
    def __init__(self, node_name: str = "bench_pid") -> None:
        super().__init__(node_name)
        defaults = PidGains(3.0, 0.5, 0.3, u_clamp_max=0.5, u_clamp_min=0.0, i_clamp_max=0.5, i_clamp_min=-0.5,
                            antiwindup_strategy="conditional_integration")
        gains = declare_pid_parameters(self, defaults)
        self.rate_hz = ns.declare(self, "rate_hz", 40.0, "maximum control rate on the node's clock, Hz",
                                  read_only=True, low=0.1, high=1000.0)
        self.channel = ns.declare(self, "channel", 0, "heater channel", read_only=True, low=0, high=255)
        self.stale_after_s = ns.declare(self, "stale_after_s", 0.5, "no sample this long (wall time): command 0",
                                        read_only=True, low=0.01, high=60.0)
        self.coast = FallingReferenceCoast(
            ns.declare(self, "falling_lead_s", 0.0, "on a falling reference, heat off while the strain is above "
                       "reference - this x |slope|, s (0 = off; see tentacle_control.coasting)",
                       read_only=True, low=0.0, high=60.0),
            ns.declare(self, "falling_lead_excess_k", 0.0, "the lead shrinks as this / (estimate - ambient) "
                       "above this excess, K (0 = a constant lead)", read_only=True, low=0.0, high=100.0))
        self.pid = Pid(**{name: getattr(gains, name) for name in GAIN_NAMES})
        self.controller = self.pid  # anything with Pid's compute(error, dt, error_dot) and reset()
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self.reference: float | None = None
        self._reference_time_s: float | None = None  # node clock, of the last accepted reference
        self.reference_interval_s = 0.0  # since the one before it (0 for the first)
        self.last_stamp_s: float | None = None
        self.last_strain: float | None = None
        self.last_arrival_s = -math.inf
        self.pub_duty = self.create_publisher(DutyCycle, ns.local(ns.DUTY_CYCLE), ns.DUTY_QOS)
        self.pub_status = self.create_publisher(BenchStatus, ns.local(ns.BENCH_CONTROLLER_STATUS), ns.SENSOR_QOS)
        self.create_subscription(Strain, ns.local(ns.BENCH_STRAIN), self.on_strain, ns.SENSOR_QOS)
        ns.subscribe_reference(self, ns.BENCH_STRAIN_REFERENCE, self.on_reference)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        ns.steady_timer(self, 0.1, self.check_stale)
        self._setup_thermal_protection()

    # --- thermal protection -------------------------------------------------------------
    def _setup_thermal_protection(self) -> None:
        self.protect = ns.declare(self, "thermal_protection", True,
                                  "cap the duty on the thermal observer's estimate (leave on)", read_only=True)
        model_file = ns.declare(self, "thermal_model_file", "",
                                "./tentacle identify-thermal output ('' = the shipped virtual-bench model)",
                                read_only=True)
        ambient_c = ns.declare(self, "ambient_c", math.nan, "ambient temperature, degC (NaN = the model's)",
                               read_only=True)
        self.temperature_limit_c = ns.declare(
            self, "temperature_limit_c", 69.0,
            "the cap holds the estimated wire temperature here: austenite saturation (thesis: 64) + 5 K",
            read_only=True, low=30.0, high=150.0)
        settle_s = ns.declare(self, "cap_settle_s", 1.0, "the cap lets the estimate reach the limit in this time, s",
                              read_only=True, low=0.05, high=60.0)
        self.disagreement_cut_c = ns.declare(
            self, "disagreement_cut_c", 10.0, "thermocouple and observer this far apart: duty 0 (normal runs stay "
            "within a few K)", read_only=True, low=1.0, high=100.0)
        self.disagreement_cut = False
        self.disagreement_cuts = 0
        correction_s = ns.declare(self, "observer_correction_s", 3.0,
                                  "time constant of the thermocouple correction, s", read_only=True,
                                  low=0.05, high=600.0)
        path = model_file or str(DEFAULT_THERMAL_MODEL)
        try:
            model = ThermalModel.load(path)
        except ThermalModelError as error:
            raise ValueError(str(error)) from None
        self.observer = ThermalObserver(model, correction_s, None if math.isnan(ambient_c) else ambient_c)
        self.cap = HeatingCap(self.observer, self.temperature_limit_c, settle_s)
        self.length_m = math.nan
        self._last_power_s: float | None = None
        self._last_power_w = math.nan
        self._last_tc_s: float | None = None
        self.pub_estimate = self.create_publisher(Temperature, ns.local(ns.BENCH_TEMPERATURE_ESTIMATE), ns.SENSOR_QOS)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray, ns.local(ns.DIAGNOSTICS), 10)
        self.create_subscription(BatteryState, ns.local(ns.BENCH_POWER), self.on_power, ns.SENSOR_QOS)
        self.create_subscription(Temperature, ns.local(ns.BENCH_TEMPERATURE), self.on_thermocouple, ns.SENSOR_QOS)
        self.create_subscription(DutyCycle, ns.local(ns.DUTY_CYCLE_APPLIED), self.on_applied, ns.SENSOR_QOS)
        ns.steady_timer(self, 1.0, self.publish_diagnostics)
        if not self.protect:
            self.get_logger().warning("thermal_protection is off: only the driver's overheat cut is left")

    def on_applied(self, msg: DutyCycle) -> None:
        """The duty of the sample whose power came just before (same stamp): the pair teaches
        the cap the power at full duty."""
        if self.channel not in msg.channels:
            return
        if self._last_power_s is not None and ns.stamp_seconds(msg.header.stamp) == self._last_power_s:
            self.cap.observe_power(self._last_power_w, float(msg.duty[list(msg.channels).index(self.channel)]))

    def on_power(self, msg: BatteryState) -> None:
        stamp_s = ns.stamp_seconds(msg.header.stamp)
        power_w = msg.voltage * heater_current_a(msg.current)
        if self._last_power_s is not None and stamp_s > self._last_power_s:
            self.observer.predict(power_w, self.length_m, stamp_s - self._last_power_s)
        self._last_power_s, self._last_power_w = stamp_s, power_w

    def on_thermocouple(self, msg: Temperature) -> None:
        stamp_s = ns.stamp_seconds(msg.header.stamp)
        dt = 0.0 if self._last_tc_s is None else max(stamp_s - self._last_tc_s, 0.0)
        self._last_tc_s = stamp_s
        self.observe_temperature(msg.temperature)
        self.observer.correct(msg.temperature, dt)
        if self.observer.initialised:
            out = Temperature()
            out.header = msg.header
            out.header.frame_id = "actuator_estimate"
            out.temperature = self.observer.estimate_c
            out.variance = math.nan
            self.pub_estimate.publish(out)

    def observe_temperature(self, temperature_c: float) -> None:
        """Subclasses that use the thermocouple hook in here."""

    def limit_duty(self, duty: float) -> float:
        """The controller's duty under the heating cap, and 0 while the thermocouple and the
        observer disagree beyond ``disagreement_cut_c`` (released below half of it)."""
        if not self.protect:
            return duty
        disagreement = abs(self.observer.innovation_c)
        if not self.disagreement_cut and disagreement > self.disagreement_cut_c:
            self.disagreement_cut = True
            self.disagreement_cuts += 1
            self.get_logger().error(f"thermocouple and thermal model disagree by {self.observer.innovation_c:+.1f} "
                                    "degC: heater off until they agree")
        elif self.disagreement_cut and disagreement < 0.5 * self.disagreement_cut_c:
            self.disagreement_cut = False
        return 0.0 if self.disagreement_cut else self.cap.apply(duty, self.length_m)

    def publish_diagnostics(self) -> None:
        observer, cap = self.observer, self.cap
        disagree = abs(observer.innovation_c) > DISAGREEMENT_WARN_C
        if self.disagreement_cut:
            level, message = DiagnosticStatus.ERROR, (f"heater off: thermocouple and thermal model disagree by "
                                                      f"{observer.innovation_c:+.1f} degC")
        elif cap.active:
            level, message = DiagnosticStatus.WARN, f"heating capped at {cap.limit_c:g} degC (estimated)"
        elif disagree:
            level, message = DiagnosticStatus.WARN, (f"thermocouple and thermal model disagree by "
                                                     f"{observer.innovation_c:+.1f} degC")
        else:
            level, message = DiagnosticStatus.OK, "ok" if self.protect else "thermal protection off"
        values = {"protection": self.protect, "estimate_c": round(observer.estimate_c, 2),
                  "expected_reading_c": round(observer.sensor_estimate_c, 2),
                  "innovation_c": round(observer.innovation_c, 2), "limit_c": cap.limit_c,
                  "ceiling": round(cap.ceiling(self.length_m), 3), "cap_active": cap.active,
                  "cap_events": cap.events, "full_power_w": round(cap.full_power_w, 2),
                  "disagreement_cut": self.disagreement_cut, "disagreement_cuts": self.disagreement_cuts}
        ns.publish_diagnostics(self, self.pub_diagnostics, f"{self.get_name()}: thermal protection", level,
                               message, values)

    def on_set_parameters(self, params):
        return update_gains(self.pid, params)

    def on_reference(self, msg: Float64) -> None:
        if not math.isfinite(msg.data):
            self.get_logger().warning(f"non-finite strain reference {msg.data} ignored", throttle_duration_sec=5.0)
            return
        now_s = self.get_clock().now().nanoseconds * 1e-9
        self.reference_interval_s = 0.0 if self._reference_time_s is None else now_s - self._reference_time_s
        self._reference_time_s = now_s
        self.reference = msg.data
        self.coast.observe_reference(msg.data, self.reference_interval_s)

    def on_strain(self, msg: Strain) -> None:
        stamp_s = ns.stamp_seconds(msg.header.stamp)
        self.last_arrival_s = self.steady.now().nanoseconds * 1e-9
        self.length_m = float(self.observer.model.length_m(msg.strain))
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
        started = time.perf_counter()
        error = self.reference - msg.strain
        if self.coast.coasting(error, self.observer.estimate_c - self.observer.ambient_c):
            self.on_coast()
            requested = 0.0
        else:
            requested = max(self.controller.compute(error, dt, error_dot=-strain_rate), self.duty_floor())
        duty = self.limit_duty(requested)
        compute_time_s = time.perf_counter() - started
        self.publish(duty, msg.header.stamp)
        self.publish_status(msg, requested, duty, compute_time_s)

    STATUS_NAME = "pid"

    def on_coast(self) -> None:
        """The heat is cut early (``coasting``): here the PID's integral goes."""
        self.controller.reset()

    def publish_status(self, sample: Strain, requested: float, duty: float, compute_time_s: float) -> None:
        status = BenchStatus(header=sample.header, controller=self.STATUS_NAME, reference=float(self.reference),
                             strain=sample.strain, duty_requested=float(requested), duty=float(duty),
                             capped=duty < requested, compute_time_s=compute_time_s,
                             temperature_estimate_c=self.observer.estimate_c if self.protect else math.nan)
        status.feedforward_c, status.setpoint_c, status.gain_factor = self.status_extras()
        self.pub_status.publish(status)

    def status_extras(self) -> tuple[float, float, float]:
        """(feedforward_c, setpoint_c, gain_factor) of this controller; NaN where it has none."""
        return math.nan, math.nan, math.nan

    def duty_floor(self) -> float:
        """A duty the controller holds at least (bench_gs's pre-heating); 0 here."""
        return 0.0

    def publish(self, duty: float, stamp) -> None:
        out = DutyCycle()
        out.header.stamp = stamp
        out.sender = self.get_fully_qualified_name()  # the driver's one-owner rule
        out.channels = [self.channel]
        out.duty = [float(duty)]
        self.pub_duty.publish(out)

    def check_stale(self) -> None:
        now_s = self.steady.now().nanoseconds * 1e-9
        if self.reference is not None and now_s - self.last_arrival_s > self.stale_after_s and self.last_stamp_s:
            self.get_logger().warning("no strain sample: commanding duty 0", throttle_duration_sec=5.0)
            self.publish(0.0, self.get_clock().now().to_msg())
            self.controller.reset()
            self.last_stamp_s = None


def main(args: list[str] | None = None) -> int:
    return ns.spin_node(BenchPid, "bench_pid", args, events_executor=True)


if __name__ == "__main__":
    raise SystemExit(main())
