"""
serial_driver: the Teensy over USB serial.

serial_driver: the Teensy over USB serial, with the topics of docs/architecture.md on the ROS
side.

A thin node around ``SerialLink`` (port, reader thread, handshake, reconnect): samples
arrive on the reader thread and are published from there at once, so the executor never
blocks on the port and no timer period is added to the latency. Commands go the other
way: /duty_cycle (clamped and timed out by the same ``DutyGuard`` as the mock driver,
then forwarded at most ``max_command_rate_hz``), /bench/load_torque (ODrive), and the
firmware's current and temperature loops through /bench/current_setpoint and
/bench/temperature_setpoint (a duty command returns the channel to duty mode).
/diagnostics carries the link state and every counter of both ends.
"""

from __future__ import annotations

import glob
import math
import threading
import time
from collections.abc import Iterable
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from rclpy.time import Time
from serial.tools import list_ports
from serial.tools.list_ports_common import ListPortInfo
from std_msgs.msg import Float64
from tentacle_msgs.msg import DutyCycle

from tentacle_model import topics
from tentacle_model.bench import BenchGeometry, load_bench_params
from tentacle_model.hall import HallCalibration
from tentacle_model.parameters import ParameterError
from tentacle_model.thermal import ThermalModelError
from tentacle_ros import node_support as ns

from .command_owners import CommandPublishers
from .driver_parameters import declare_driver_parameters
from .firmware_forc import FirmwareForcServer
from .latency import LatencyHistogram
from .overheat_reset import create_overheat_reset
from .protocol import (DUTY_TIMEOUT_MAX_MS, MAX_CHANNELS, MODES, STATE_BITS, bench_sample,
                       configuration_frames, duty_raw)
from .publishers import (STREAMING_MESSAGE, BenchPublishers, TentaclePublishers,
                         diagnostics_publisher,
                         log_firmware_event)
from .rivals import RivalDrivers
from .serial_link import Receipt, SerialLink
from .virtual_firmware import driver_thermal_model

TEENSY_BY_ID = "/dev/serial/by-id/usb-Teensyduino_*"
TEENSY_USB_ID = (0x16C0, 0x0483)  # PJRC's vendor id, the Teensy's USB-serial product id
CHANNELS = {"bench": 1, "tentacle": MAX_CHANNELS}


def resolve_port(port: str, ports: Iterable[ListPortInfo] | None = None) -> str:
    """
    Resolve a serial port name; 'auto' finds the first Teensy.

    'auto' -> the first Teensy under /dev/serial/by-id (stable across replugs), else the first
    port whose USB id is a Teensy's (``serial.tools.list_ports``: works without udev's by-id
    links, as in containers); other names are used as given.
    """
    if port != "auto":
        return port
    found = sorted(glob.glob(TEENSY_BY_ID))
    if found:
        return found[0]
    listed = list_ports.comports() if ports is None else ports
    teensies = sorted(p.device for p in listed if (p.vid, p.pid) == TEENSY_USB_ID)
    return teensies[0] if teensies else TEENSY_BY_ID


class SerialDriver(Node):
    def __init__(self) -> None:
        super().__init__("serial_driver")
        port = ns.declare(self, "port", "auto",
                          "serial device; 'auto' = the first Teensy (by-id link, else USB id "
                          "16c0:0483)",
                          read_only=True)
        self.profile = ns.declare(self, "profile", "bench",
                                  "bench | tentacle (must match the firmware's)",
                                  read_only=True)
        if self.profile not in CHANNELS:
            raise ValueError(f"profile '{self.profile}' is not one of {sorted(CHANNELS)}")
        channels = CHANNELS[self.profile]
        shared = declare_driver_parameters(self, self.profile, [0.5] * channels,
                                           overheat_high_c=150.0)
        self.max_rate_hz = ns.declare(self, "max_command_rate_hz", 200.0,
                                      "duty frames per second at most",
                                      read_only=True, low=1.0, high=1000.0)
        heartbeat_s = ns.declare(self, "heartbeat_period_s", 0.05,
                                 "HEARTBEAT when idle this long (firmware "
                                 "watchdog: 150 ms)", read_only=True, low=0.005, high=0.12)
        self.firmware_duty_timeout_s = ns.declare(
            self, "firmware_duty_timeout_s", DUTY_TIMEOUT_MAX_MS / 1000.0,
            "the firmware zeroes a channel whose DUTY is not refreshed within this; the driver "
            "refreshes "
            "every non-zero duty three times as often", read_only=True, low=0.03,
            high=DUTY_TIMEOUT_MAX_MS / 1000.0)
        link_timeout_s = ns.declare(self, "link_timeout_s", 0.5,
                                    "reopen the port after this long without data",
                                    read_only=True, low=0.05, high=60.0)
        self.samples_timeout_s = ns.declare(
            self, "samples_timeout_s", 0.5,
            "no sample this long (wall time): every duty 0 and ERROR on /diagnostics",
            read_only=True, low=0.05, high=10.0)
        thermal_model_file = ns.declare(
            self, "thermal_model_file", "",
            "bench: the spring's thermal model that the firmware's overheat cut "
            "predicts the wire with (identify-thermal's JSON; 'none' or '': none, since a model "
            "of the virtual "
            "plant would mispredict a real spring)", read_only=True)
        bench_params_file = ns.declare(self, "bench_params_file", "",
                                       "bench: geometry (wheel, encoder, L0) "
                                       "from this plant file ('' = the shipped bench.yaml)",
                                       read_only=True)
        self.temperature_gains = ns.declare(self, "temperature_gains", [0.01, 0.0005, 0.0],
                                            "firmware temperature loop kp, ki, kd (duty per K, K "
                                            "s, K/s)",
                                            read_only=True)
        self.current_gains = ns.declare(self, "current_gains", [0.05, 2.0, 0.0],
                                        "firmware current loop kp, ki, kd (duty per A, A s, A/s)",
                                        read_only=True)
        if len(shared.duty_max) != channels:
            raise ValueError(f"duty_max: the {self.profile} has {channels} channel(s), got "
                             f"{len(shared.duty_max)} limits")
        for name, gains in (("temperature_gains", self.temperature_gains),
                            ("current_gains", self.current_gains)):
            if len(gains) != 3 or not all(math.isfinite(g) and g >= 0.0 for g in gains):
                raise ValueError(f"{name}: three finite gains >= 0 expected, got {list(gains)}")
        self.overheat_c = shared.overheat_c
        self.duty_max = shared.duty_max
        self.guard = shared.duty_guard(self.duty_max)
        self._guard_lock = threading.Lock()
        create_overheat_reset(self, self.guard, lambda: self.link.send("clear_fault"),
                              self._guard_lock)
        try:
            if self.profile == "bench":
                bench = load_bench_params(bench_params_file or None)
                self.bench = BenchPublishers(self, BenchGeometry.from_params(bench),
                                             bench.sensors.thermocouple_noise_c ** 2)
            else:
                self.calibration = HallCalibration.for_driver(shared.hall_calibration_file,
                                                              virtual_plant=False)
                self.tentacle = TentaclePublishers(self)
        except ParameterError as error:
            raise ValueError(str(error)) from None
        try:
            self.thermal_model = (driver_thermal_model(thermal_model_file, virtual_plant=False)
                                  if self.profile == "bench" else None)
        except ThermalModelError as error:
            raise ValueError(str(error)) from None
        if self.profile == "bench" and self.thermal_model is None:
            self.get_logger().warning("no thermal_model_file: the firmware's overheat cut reads "
                                      "the thermocouple "
                                      "alone, which trails a warm wire stepped to full duty "
                                      "(identify-thermal, "
                                      "then -p thermal_model_file:=FILE)")
        samples_out = (self.bench.publishers[topics.BENCH_STRAIN] if self.profile == "bench"
                       else self.tentacle.joint_states)
        self.rivals = RivalDrivers(self, samples_out, shared.allow_second_driver)
        self.pub_diagnostics = diagnostics_publisher(self)
        commands = self.create_subscription(DutyCycle, topics.local(topics.DUTY_CYCLE),
                                            self.on_duty, ns.DUTY_QOS)
        self.command_publishers = CommandPublishers(self, commands, self.guard.owners)
        if self.profile == "bench":
            self.create_subscription(Float64, topics.local(topics.BENCH_LOAD_TORQUE),
                                     self.on_load_torque, ns.COMMAND_QOS)
            self.create_subscription(Float64, topics.local(topics.BENCH_TEMPERATURE_SETPOINT),
                                     lambda m: self.on_setpoint("temperature", m.data, 1e3),
                                     ns.COMMAND_QOS)
            self.create_subscription(Float64, topics.local(topics.BENCH_CURRENT_SETPOINT),
                                     lambda m: self.on_setpoint("current", m.data, 1e3),
                                     ns.COMMAND_QOS)
        self.samples = 0
        self.firmware_status: dict[str, Any] = {}
        self.firmware_events: dict[str, int] = {}
        self.latency = LatencyHistogram()  # read -> published, the whole run
        self._last_forward_s = 0.0
        self._forward_pending = False
        self._torque_fields: dict[str,
                                  # the last torque commanded, resent on connect
                                  Any] | None = None
        self._forwarded: list[float] = [0.0] * channels
        self._pending_frames: dict[str,
                                   dict[str, Any]] = {}  # torque / mode: the newest waits its turn
        self._last_sent_s: dict[str, float] = {}
        self.link = SerialLink((lambda: resolve_port(port)) if port == "auto" else port,
                               self.profile, on_message=self.on_message,
                               on_event=self.on_link_event, host_clock_ns=self._host_ns,
                               heartbeat_s=heartbeat_s, link_timeout_s=link_timeout_s)
        # Wall-time timers: no ROS time step or missing /clock may stop the duty path or the
        # supervisor.
        self._last_sample_s = time.monotonic()
        self.reader_restarts = 0
        ns.steady_timer(self, 1.0 / self.max_rate_hz, self.on_command_timer)
        ns.steady_timer(self, 0.1, self.supervise)
        ns.steady_timer(self, shared.diagnostics_period_s, self.publish_diagnostics)
        self.forc = (FirmwareForcServer(self, lambda name, fields: self.link.send(name, fields),
                                        self.bench.geometry.strain, self.overheat_c,
                                        lambda: self.samples > 0
                                        and self.samples_silent_s() < self.samples_timeout_s)
                     if self.profile == "bench" else None)
        self.link.start()
        self.get_logger().info(f"{self.profile} on {self.link.port_name}, duty_max "
                               f"{self.duty_max}")

    def _host_ns(self) -> int:
        return self.get_clock().now().nanoseconds

    def destroy_node(self) -> None:
        # Heaters off before letting go (the firmware's watchdog would do it 150 ms later).
        self.link.send("duty", {"items": [(ch, 0) for ch in range(len(self._forwarded))]})
        self.link.stop()
        super().destroy_node()

    # --- device -> ROS (reader thread) ----------------------------------------------------
    def on_message(self, name: str, fields: dict[str, Any], receipt: Receipt) -> None:
        # a second driver on the bench: no samples
        if name.endswith("_sample") and self.guard.held:
            return
        if name == "bench_sample" and self.profile == "bench":
            sample = bench_sample(fields)
            with self._guard_lock:
                if math.isfinite(sample.thermocouple_c):
                    self.guard.observe_temperature(sample.thermocouple_c)
                self.guard.observe_firmware_cut(bool(fields["state"] & STATE_BITS["overheat"]))
            self.bench.publish(Time(nanoseconds=receipt.stamp_ns).to_msg(), sample)
            self.forc.on_state(fields["state"])
        elif name == "tentacle_sample" and self.profile == "tentacle":
            self.tentacle.publish(Time(nanoseconds=receipt.stamp_ns).to_msg(), fields,
                                  self.calibration)
        elif name == "status":
            self.firmware_status = fields
            return
        elif name == "event":
            self.on_firmware_event(fields)
            return
        elif name == "forc_point" and self.forc is not None:
            self.forc.on_point(fields, Time(nanoseconds=receipt.stamp_ns).to_msg())
            return
        else:
            return
        if self.samples == 0:
            self.get_logger().info(STREAMING_MESSAGE)
        self.samples += 1
        self._last_sample_s = time.monotonic()
        self.latency.add(time.monotonic() - receipt.read_monotonic_s)

    # --- supervision -------------------------------------------------------------------------
    def samples_silent_s(self) -> float:
        return time.monotonic() - self._last_sample_s

    def supervise(self) -> None:
        """Restart a dead reader thread; cut every duty while no sample arrives."""
        if not self.link.alive:
            self.reader_restarts += 1
            self.get_logger().error("the serial reader thread died: restarting it")
            self.link.restart()
        if self.samples_silent_s() > self.samples_timeout_s:
            self.get_logger().error(f"no sample for {self.samples_silent_s():.1f} s: every duty 0",
                                    throttle_duration_sec=5.0)

    def on_firmware_event(self, fields: dict[str, Any]) -> None:
        code = log_firmware_event(self, fields)
        self.firmware_events[code] = self.firmware_events.get(code, 0) + 1
        if self.forc is not None:
            self.forc.on_event(code, int(fields["arg"]))

    def on_link_event(self, kind: str, text: str) -> None:
        if kind == "connected":
            self.get_logger().info(text)
            self.configure_device()
        else:
            self.get_logger().warning(text, throttle_duration_sec=2.0)

    def configure_device(self) -> None:
        """After every (re)connect: the ceilings, the overheat cut, the loop gains, the duties."""
        for name, fields in configuration_frames(self.duty_max, self.overheat_c,
                                                 self.firmware_duty_timeout_s,
                                                 self.thermal_model,
                                                 bench=self.profile == "bench"):
            self.link.send(name, fields)
        if self.profile == "bench":
            for loop, gains in ((1, self.current_gains), (2, self.temperature_gains)):
                self.link.send("gains",
                               {"loop": loop, "kp": gains[0], "ki": gains[1], "kd": gains[2]})
            if self._torque_fields is not None:  # the firmware zeroes it on a watchdog or a fault
                # Queued for the executor's command timer: this runs on the reader thread.
                self._pending_frames["torque"] = self._torque_fields
        self._forward_pending = True

    # --- ROS -> device ------------------------------------------------------------------------
    @staticmethod
    def _guard_now_s() -> float:
        """Return the duty guard's clock: monotonic, so no ROS time step moves a timeout."""
        return time.monotonic()

    def on_duty(self, msg: DutyCycle) -> None:
        stamp_ns = ns.stamp_ns(msg.header.stamp)
        # The stamp is this host's own (the sample's device time mapped here), so its age needs no
        # clock sync.
        age_s = None if stamp_ns == 0 else (self._host_ns() - stamp_ns) * 1e-9
        trusted = self.command_publishers.trusted(msg.sender)
        with self._guard_lock:
            problems = self.guard.command(list(msg.channels), list(msg.duty), self._guard_now_s(),
                                          msg.sender, age_s, trusted)
        for problem in problems:
            self.get_logger().warning(problem, throttle_duration_sec=5.0)
        self._forward_pending = True
        self.on_command_timer()

    def _send_limited(self, name: str, fields: dict[str, Any] | None = None) -> None:
        """Send now, or keep it as the newest of its kind until max_command_rate_hz allows."""
        if fields is not None:
            self._pending_frames[name] = fields
        now = time.monotonic()
        if name in self._pending_frames and now - self._last_sent_s.get(name, -math.inf) \
                >= 1.0 / self.max_rate_hz:
            if self.link.send(name, self._pending_frames[name]):
                self._pending_frames.pop(name, None)
                self._last_sent_s[name] = now

    def on_command_timer(self) -> None:
        """
        Forward the guard's duties when they are due.

        Forward the guard's duties when new ones wait (rate-limited), a channel timed out, or a
        non-zero duty is due for its refresh (the firmware zeroes one not refreshed in time).
        """
        for name in list(self._pending_frames):
            self._send_limited(name)
        now = time.monotonic()
        with self._guard_lock:
            applied = self.guard.applied(self._guard_now_s())
        duties = [applied[ch] for ch in range(len(self._forwarded))]
        if self.samples_silent_s() > self.samples_timeout_s:
            duties = [0.0] * len(duties)  # nothing is measured: nothing is heated
        refresh_due = any(duties) and now - self._last_forward_s \
            >= self.firmware_duty_timeout_s / 3.0
        if duties != self._forwarded or refresh_due:
            self._forward_pending = True
        if not self._forward_pending or now - self._last_forward_s < 1.0 / self.max_rate_hz:
            return
        if self.forc is not None and self.forc.running and duties == self._forwarded:
            return  # a reconnect's or refresh's DUTY would abort the firmware's FORC
        if self.link.send("duty", {"items": [(ch, duty_raw(d)) for ch, d in enumerate(duties)]}):
            self._forwarded = duties
            self._forward_pending = False
            self._last_forward_s = now

    def on_load_torque(self, msg: Float64) -> None:
        if not math.isfinite(msg.data):
            self.get_logger().warning(f"load torque {msg.data} rejected (not finite)")
            return
        torque = min(max(msg.data, -1.0), 1.0)
        if torque != msg.data:
            self.get_logger().warning(f"load torque {msg.data:.3f} N m clamped to {torque:.3f}",
                                      throttle_duration_sec=5.0)
        self._torque_fields = {"torque_unm": int(round(torque * 1e6))}
        self._send_limited("torque", self._torque_fields)

    def on_setpoint(self, mode: str, value: float, scale: float) -> None:
        """Hand channel 0 to the firmware's current (A) or temperature (degC) loop."""
        limit = self.overheat_c - 5.0 if mode == "temperature" else 10.0
        if not math.isfinite(value) or not 0.0 <= value <= limit:
            self.get_logger().warning(f"{mode} setpoint {value} refused (0..{limit:g})")
            return
        self._send_limited("mode",
                           {"channel": 0, "mode": MODES[mode],
                            "setpoint": int(round(value * scale))})

    # --- health ----------------------------------------------------------------------------------
    def latency_ms(self) -> dict[str, float]:
        if not self.latency.samples:
            return {}
        p50, p99 = self.latency.percentiles_ms(50, 99)
        return {"driver_latency_ms_p50": round(p50, 4), "driver_latency_ms_p99": round(p99, 4),
                "driver_latency_ms_max": round(self.latency.max_s * 1e3, 4)}

    def publish_diagnostics(self) -> None:
        with self._guard_lock:
            self.rivals.check(self.guard)
        link = self.link
        state_bits = self.firmware_status.get("state", 0)
        firmware_state = [name for name, bit in STATE_BITS.items() if state_bits & bit]
        c = self.guard.counters
        silent_s = self.samples_silent_s()
        if self.guard.held:
            level, message = DiagnosticStatus.ERROR, self.guard.held
        elif link.state != "connected":
            level = DiagnosticStatus.WARN if link.state == "handshake" else DiagnosticStatus.ERROR
            message = f"{link.state}: {link.last_problem}" if link.last_problem else link.state
        elif silent_s > self.samples_timeout_s:
            level, message = (DiagnosticStatus.ERROR,
                              f"no sample for {silent_s:.1f} s: every duty held at 0")
        elif self.guard.overheated or "overheat" in firmware_state:
            level, message = DiagnosticStatus.ERROR, self.guard.last_problem \
                or "firmware overheat cut"
        elif "thermocouple" in firmware_state:
            level, message = (DiagnosticStatus.ERROR,
                              "thermocouple lost (or not read yet): the firmware holds every "
                              "output at 0")
        elif "watchdog" in firmware_state or c.clamped or c.rejected or c.stale or c.unowned \
                or c.timeouts:
            level, message = DiagnosticStatus.WARN, self.guard.last_problem \
                or "firmware watchdog tripped"
        else:
            level, message = DiagnosticStatus.OK, "connected"
        values: dict[str, Any] = {"link_state": link.state, "port": link.port_name,
                                  "samples": self.samples,
                                  "samples_silent_s": round(silent_s, 3),
                                  "reader_alive": link.alive,
                                  "reader_restarts": self.reader_restarts,
                                  "firmware_flags": ",".join(firmware_state) or "-",
                                  "command_strangers":
                                      ",".join(self.command_publishers.strangers) or "-"}
        values.update({f"device_{k}": v for k, v in link.device_info.items()})
        values.update({f"rx_{k}": v for k, v in link.rx_counts.items()})
        values.update({f"link_{k}": v for k, v in link.counters.items()})
        values.update({f"firmware_{k}": v for k, v in self.firmware_status.items() if k != "t_us"})
        values.update({f"firmware_event_{k}": v for k, v in self.firmware_events.items()})
        values.update(commands=c.commands, clamped=c.clamped, rejected=c.rejected, stale=c.stale,
                      unowned=c.unowned, conflicts=c.conflicts, timeouts=c.timeouts,
                      overheat_cuts=c.overheat_cuts, clock_offset_ns=link.clock.offset_ns)
        values.update(self.latency_ms())
        ns.publish_diagnostics(self, self.pub_diagnostics, f"serial_driver: {self.profile}", level,
                               message,
                               values, link.port_name)


def main(args: list[str] | None = None) -> int:
    return ns.spin_node(SerialDriver, "serial_driver", args)


if __name__ == "__main__":
    raise SystemExit(main())
