"""
bench_controller: the bench's controller node, one law from strain to heater duty.

bench_controller: the bench's controller node, one law on the measured strain -> heater duty:
``law`` pid (the thesis's PID, §3.4, eq. 3.6), gs (its gain scheduled on the model's dε/dT, §3.6)
or ffb (the feedforward-feedback cascade, §3.5, its T_ff from preisach_server). bench_pid,
bench_gs and bench_ffb are this node under their own names with their law by default.

A thin adapter around ``tentacle_control.bench_loop.BenchLoop``, which holds the law, the
thermal observer, the heating cap and the coast: each message's value and stamp go in, the
duty and the status come out. The loop steps on each strain sample's arrival (no extra timer
latency), at most ``rate_hz`` on the samples' stamps. Gains are parameters with the names of
``tentacle_control.pid.Pid``; a new gain set is validated whole before it is swapped in.
Without a fresh sample for ``stale_after_s`` of wall time the node commands 0.
``falling_lead_s`` (0 here, the thesis's PID; bench_gs's and bench_ffb's configs set it) cuts
the heat early on a falling reference (``tentacle_control.coasting``). ``feedback`` picks the
strain: the encoder's (/bench/strain, default) or self_sensing_estimator's from the heater's
resistance (/bench/strain_self_sensed).

Thermal protection (on by default, every bench controller has it, thesis §4.4): the observer
estimates the wire's temperature from the measured power (/bench/power), the strain and the
identified thermal model, corrected by the thermocouple; the cap limits the duty so that the
estimate settles at ``temperature_limit_c`` (austenite saturation + margin) however hard the
law pushes. The estimate goes out on /bench/temperature_estimate; its state and every cap
event on /diagnostics. When the thermocouple and the estimate's expected reading disagree by
more than ``disagreement_cut_c`` (a frozen or detached thermocouple reads cold while the wire
heats), the controller commands 0 and reports ERROR, latched: the ``~/reset_thermal_fault``
service (std_srvs/Trigger) releases it once they agree within half of it.

The node spins on rclpy's EventsExecutor (it takes four sensor streams at 40 Hz times the
mock driver's rate factor); its timers run on the steady clock, which that executor
supports, so the stale check and the diagnostics are in wall time.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import BatteryState, Temperature
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from tentacle_msgs.msg import BenchStatus, DutyCycle, Strain

from tentacle_model import topics
from tentacle_model.hysteresis import ModelError
from tentacle_model.model_files import load_model
from tentacle_ros import node_support as ns

from .bench_loop import LoopStep, PidLaw
from .bench_settings import FFB, GS, LAWS, LOOP, PID_DEFAULTS, Setting, bench_loop, gs_law
from .model_service import ModelServiceFeedforward
from .pid import Pid
from .pid_parameters import GAIN_NAMES, declare_pid_parameters, update_gains

# The strain each ``feedback`` closes the loop on; the encoder's /bench/strain scores either.
FEEDBACK_TOPICS = {"encoder": topics.BENCH_STRAIN, "self_sensing": topics.BENCH_STRAIN_SELF_SENSED}
DISAGREEMENT_WARN_C = 5.0  # |thermocouple - expected reading| that flags the thermal model as off


def declare_settings(node: Node, settings: Mapping[str, Setting]) -> dict[str, Any]:
    """Every entry of a ``bench_settings`` table as a read-only parameter; their values."""
    return {name: ns.declare(node, name, s.default, s.description, read_only=True, low=s.low,
                             high=s.high)
            for name, s in settings.items()}


class BenchController(Node):
    def __init__(self, node_name: str = "bench_controller", default_law: str = "pid") -> None:
        super().__init__(node_name)
        law = ns.declare(self, "law", default_law, f"control law: {' | '.join(LAWS)}",
                         read_only=True)
        if law not in LAWS:
            raise ValueError(f"law '{law}' is not one of {', '.join(LAWS)}")
        feedback = ns.declare(self, "feedback", "encoder",
                              f"the strain it closes the loop on: {' | '.join(FEEDBACK_TOPICS)} "
                              "(self_sensing: self_sensing_estimator's, from the heater's "
                              "resistance)", read_only=True)
        if feedback not in FEEDBACK_TOPICS:
            raise ValueError(f"feedback '{feedback}' is not one of "
                             f"{', '.join(FEEDBACK_TOPICS)}")
        gains = declare_pid_parameters(self, PID_DEFAULTS)
        settings = declare_settings(self, LOOP)
        self.channel, self.stale_after_s = settings["channel"], settings["stale_after_s"]
        self.pid = Pid(**{name: getattr(gains, name) for name in GAIN_NAMES})
        self.add_on_set_parameters_callback(self.on_set_parameters)
        self._reference_time_s: float | None = None  # node clock, of the last accepted reference
        self.reference_interval_s = 0.0  # since the one before it (0 for the first)
        self.last_arrival_s = -math.inf
        self.pub_duty = self.create_publisher(DutyCycle, topics.local(topics.DUTY_CYCLE),
                                              ns.DUTY_QOS)
        self.pub_status = self.create_publisher(BenchStatus,
                                                topics.local(topics.BENCH_CONTROLLER_STATUS),
                                                ns.SENSOR_QOS)
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.loop = bench_loop(PidLaw(self.pid), settings, on_cut=self._log_cut)
        self.pub_diagnostics = self.create_publisher(DiagnosticArray,
                                                     topics.local(topics.DIAGNOSTICS), 10)
        self.model_service: ModelServiceFeedforward | None = None  # ffb: its T_ff queries
        if law == "gs":
            gs = declare_settings(self, GS)
            if not gs["model_file"]:
                raise ValueError("parameter 'model_file' is required")
            try:
                self.loop.law = gs_law(self.pid, gs, load_model(gs["model_file"]))
            except ModelError as error:
                raise ValueError(str(error)) from None
        elif law == "ffb":
            self.model_service = ModelServiceFeedforward(self, declare_settings(self, FFB))
        self.create_subscription(Strain, topics.local(FEEDBACK_TOPICS[feedback]), self.on_strain,
                                 ns.SENSOR_QOS)
        ns.subscribe_reference(self, topics.BENCH_STRAIN_REFERENCE, self.on_reference)
        ns.steady_timer(self, 0.1, self.check_stale)
        self.pub_estimate = self.create_publisher(Temperature,
                                                  topics.local(topics.BENCH_TEMPERATURE_ESTIMATE),
                                                  ns.SENSOR_QOS)
        self.create_subscription(BatteryState, topics.local(topics.BENCH_POWER), self.on_power,
                                 ns.SENSOR_QOS)
        self.create_subscription(Temperature, topics.local(topics.BENCH_TEMPERATURE),
                                 self.on_thermocouple,
                                 ns.SENSOR_QOS)
        self.create_subscription(DutyCycle, topics.local(topics.DUTY_CYCLE_APPLIED),
                                 self.on_applied, ns.SENSOR_QOS)
        ns.steady_timer(self, 1.0, self.publish_diagnostics)
        self.create_service(Trigger, "~/reset_thermal_fault", self.on_reset_fault)
        if not self.loop.protect:
            self.get_logger().warning("thermal_protection is off: only the driver's overheat cut "
                                      "is left")

    # --- thermal protection -------------------------------------------------------------
    def _log_cut(self, innovation_c: float) -> None:
        self.get_logger().error(f"thermocouple and thermal model disagree by {innovation_c:+.1f} "
                                f"degC: heater off, latched (check the thermocouple, then call "
                                f"{self.get_fully_qualified_name()}/reset_thermal_fault)")

    def on_reset_fault(self, request: Trigger.Request,
                       response: Trigger.Response) -> Trigger.Response:
        response.success, response.message = self.loop.reset_fault()
        (self.get_logger().info if response.success else self.get_logger().warning)(
            f"reset_thermal_fault: {response.message}")
        return response

    def on_applied(self, msg: DutyCycle) -> None:
        if self.channel in msg.channels:
            self.loop.observe_applied(ns.stamp_seconds(msg.header.stamp),
                                      float(msg.duty[list(msg.channels).index(self.channel)]))

    def on_power(self, msg: BatteryState) -> None:
        self.loop.observe_power(ns.stamp_seconds(msg.header.stamp), msg.voltage,
                                topics.heater_current_a(msg.current))

    def on_thermocouple(self, msg: Temperature) -> None:
        estimate = self.loop.observe_thermocouple(ns.stamp_seconds(msg.header.stamp),
                                                  msg.temperature)
        if estimate is not None:
            out = Temperature()
            out.header = msg.header
            out.header.frame_id = "actuator_estimate"
            out.temperature = estimate
            out.variance = math.nan
            self.pub_estimate.publish(out)

    def publish_diagnostics(self) -> None:
        loop = self.loop
        observer, cap = loop.observer, loop.cap
        disagree = abs(observer.innovation_c) > DISAGREEMENT_WARN_C
        if loop.disagreement_cut:
            level, message = DiagnosticStatus.ERROR, ("heater off (latched, "
                                                      "~/reset_thermal_fault): thermocouple "
                                                      "and thermal model disagree by "
                                                      f"{observer.innovation_c:+.1f} degC")
        elif cap.active:
            level, message = (DiagnosticStatus.WARN,
                              f"heating capped at {cap.limit_c:g} degC (estimated)")
        elif disagree:
            level, message = DiagnosticStatus.WARN, (f"thermocouple and thermal model disagree by "
                                                     f"{observer.innovation_c:+.1f} degC")
        else:
            level, message = DiagnosticStatus.OK, "ok" if loop.protect \
                else "thermal protection off"
        values = {"protection": loop.protect, "estimate_c": round(observer.estimate_c, 2),
                  "expected_reading_c": round(observer.sensor_estimate_c, 2),
                  "innovation_c": round(observer.innovation_c, 2), "limit_c": cap.limit_c,
                  "ceiling": round(cap.ceiling(loop.length_m), 3), "cap_active": cap.active,
                  "cap_events": cap.events, "full_power_w": round(cap.full_power_w, 2),
                  "disagreement_cut": loop.disagreement_cut,
                  "disagreement_cuts": loop.disagreement_cuts,
                  "current_zero_ma": round(loop.current_zero.offset_a * 1e3, 2)}
        ns.publish_diagnostics(self, self.pub_diagnostics,
                               f"{self.get_name()}: thermal protection", level,
                               message, values)
        if self.model_service is not None:
            self.model_service.publish_diagnostics()

    # --- reference and control ------------------------------------------------------------
    def on_set_parameters(self, params):
        return update_gains(self.pid, params)

    def on_reference(self, msg: Float64) -> None:
        if not math.isfinite(msg.data):
            self.get_logger().warning(f"non-finite strain reference {msg.data} ignored",
                                      throttle_duration_sec=5.0)
            return
        now_s = self.get_clock().now().nanoseconds * 1e-9
        self.reference_interval_s = 0.0 if self._reference_time_s is None else now_s \
            - self._reference_time_s
        self._reference_time_s = now_s
        self.loop.set_reference(msg.data, self.reference_interval_s)

    def on_strain(self, msg: Strain) -> None:
        self.last_arrival_s = self.steady.now().nanoseconds * 1e-9
        if self.model_service is not None:
            self.model_service.observe_measured(msg)
        step = self.loop.step(msg.strain, ns.stamp_seconds(msg.header.stamp))
        if step is not None:
            self.publish(step.duty, msg.header.stamp)
            self.publish_status(msg, step)

    def publish_status(self, sample: Strain, step: LoopStep) -> None:
        loop = self.loop
        status = BenchStatus(header=sample.header, controller=loop.law.status_name,
                             reference=float(loop.reference),
                             strain=sample.strain, duty_requested=float(step.requested),
                             duty=float(step.duty),
                             capped=step.duty < step.requested, compute_time_s=step.compute_time_s,
                             temperature_estimate_c=loop.observer.estimate_c if loop.protect
                             else math.nan)
        status.feedforward_c, status.setpoint_c, status.gain_factor = loop.status_extras()
        self.pub_status.publish(status)

    def publish(self, duty: float, stamp) -> None:
        out = DutyCycle()
        out.header.stamp = stamp
        out.sender = self.get_fully_qualified_name()  # the driver's one-owner rule
        out.channels = [self.channel]
        out.duty = [float(duty)]
        self.pub_duty.publish(out)

    def check_stale(self) -> None:
        now_s = self.steady.now().nanoseconds * 1e-9
        if self.loop.reference is not None and now_s - self.last_arrival_s > self.stale_after_s \
                and self.loop.last_stamp_s:
            self.get_logger().warning("no strain sample: commanding duty 0",
                                      throttle_duration_sec=5.0)
            self.publish(0.0, self.get_clock().now().to_msg())
            self.loop.stale()


def main(args: list[str] | None = None) -> int:
    return ns.spin_node(BenchController, "bench_controller", args, events_executor=True)


def alias(node_name: str, law: str, args: list[str] | None) -> int:
    """Run bench_pid / bench_gs / bench_ffb: this node under that name, ``law`` by default."""
    return ns.spin_node(lambda: BenchController(node_name, law), node_name, args,
                        events_executor=True)


if __name__ == "__main__":
    raise SystemExit(main())
