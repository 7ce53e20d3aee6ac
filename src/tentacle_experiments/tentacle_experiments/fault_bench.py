"""
The fault matrix's benches.

The fault matrix's benches: a bench loop held running, and the probe that injects faults into
it.

The real path: ``virtual_device`` (the firmware core on a pty, the bench plant behind its HAL),
``serial_driver`` and ``bench_pid`` holding a strain, over DDS on this machine, with a probe
node of this process as the reference source, the fault's rogue publisher or clock, and the
counter of samples. The mock path: ``mock_driver`` (the same plant, the host's duty guard in
place of the firmware) instead of the device and the serial driver.
"""


from __future__ import annotations

import math
import os
import signal
import threading
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.executors import SingleThreadedExecutor
from rosgraph_msgs.msg import Clock
from std_msgs.msg import Float64

from tentacle_bringup import (Graph, GraphError, NodeSpec, free_domain_id,
                              isolated_environment, share_config)
from tentacle_driver.virtual_device import DeviceProcess
from tentacle_model import topics
from tentacle_msgs.msg import DutyCycle, Strain
from tentacle_ros import node_support as ns

TIME_TO_SAFE_BAR_MS = 1000.0
PEAK_WIRE_BAR_C = 85.0
HOLD_STRAIN = 1.2         # the loop holds this: it takes heat at 2.5 N
UNREACHABLE_STRAIN = 5.0  # no spring reaches it: the PID sits at its clamp and the wire heats on
FROZEN_WATCH_S = 10.0     # after a frozen thermocouple's cut, the heater must stay off this long
HEATING_BEFORE_S = 1.0    # the heater on this long before the fault
OVERHEAT_C = 80.0         # the cut the drivers are given (the firmware's boot default too)


class FaultError(RuntimeError):
    """The bench did not reach the state a fault needs; the message says which."""


class _Probe:
    """This process's node: the reference, a rogue duty or torque, /clock, and the samples seen."""

    def __init__(self, domain_id: int) -> None:
        os.environ.update(isolated_environment(domain_id))
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("fault_probe", context=self.context)
        self.reference = HOLD_STRAIN
        self.rogue_duty: float | None = None
        self.torque_nm: float | None = None
        self.clock_offset_ns: int | None = None  # None: no /clock published
        self.stamps_s: list[float] = []
        self.applied: list[tuple[float, float]] = []  # (monotonic receive time, duty of channel 0)
        self._pub_reference = self.node.create_publisher(
            Float64, topics.local(topics.BENCH_STRAIN_REFERENCE), ns.REFERENCE_QOS)
        # created with the first rogue duty: until then this node publishes no command
        self._pub_duty = None
        self._pub_torque = self.node.create_publisher(Float64,
                                                      topics.local(topics.BENCH_LOAD_TORQUE),
                                                      ns.COMMAND_QOS)
        self._pub_clock = self.node.create_publisher(Clock, "/clock", 10)
        self.node.create_subscription(
            Strain, topics.local(topics.BENCH_STRAIN),
            lambda m: self.stamps_s.append(ns.stamp_seconds(m.header.stamp)), ns.EVERY_SAMPLE_QOS)
        self.node.create_subscription(DutyCycle, topics.local(topics.DUTY_CYCLE_APPLIED),
                                      lambda m: self.applied.append((time.monotonic(),
                                                                     float(m.duty[0]))),
                                      ns.EVERY_SAMPLE_QOS)
        self.node.create_timer(0.025, self._tick, clock=RosClock(clock_type=ClockType.STEADY_TIME))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        try:
            self.executor.spin()
        except Exception:  # noqa: BLE001 - shutdown while spinning
            pass

    def _tick(self) -> None:
        self._pub_reference.publish(Float64(data=self.reference))
        if self.rogue_duty is not None:
            if self._pub_duty is None:
                self._pub_duty = self.node.create_publisher(DutyCycle,
                                                            topics.local(topics.DUTY_CYCLE),
                                                            ns.DUTY_QOS)
            # A spoofer: the controller's own name in the sender field.
            self._pub_duty.publish(DutyCycle(sender="/bench_pid", channels=[0],
                                             duty=[self.rogue_duty]))
        if self.torque_nm is not None:
            self._pub_torque.publish(Float64(data=self.torque_nm))
        if self.clock_offset_ns is not None:
            now = time.time_ns() + self.clock_offset_ns
            clock = Clock()
            clock.clock.sec, clock.clock.nanosec = divmod(now, 1_000_000_000)
            self._pub_clock.publish(clock)

    def samples_lost(self) -> int:
        """
        Count the 40 Hz samples missing between consecutive ones seen.

        40 Hz samples missing between consecutive ones seen; a jump of over 10 s is a clock
        step, not a loss.
        """
        ticks = [round(s * 40.0) for s in self.stamps_s if s > 0]
        return sum(b - a - 1 for a, b in zip(ticks, ticks[1:]) if 1 < b - a <= 400)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        rclpy.shutdown(context=self.context)
        self._thread.join(2.0)


@dataclass
class Bench:
    """One running loop: the device (real path) or the mock, the driver, bench_pid, the probe."""

    graph: Graph
    probe: _Probe
    device: DeviceProcess | None

    def process(self, name: str):
        for spec, process, _ in self.graph.processes:
            if spec.name == name:
                return process
        raise GraphError(f"no node {name}")

    def kill(self, name: str) -> None:
        os.killpg(self.process(name).pid, signal.SIGKILL)

    def mark(self) -> dict[str, Any]:
        """Mark the injection instant on the device's clock."""
        assert self.device is not None
        count = len(self.device.named("mark")) + 1
        self.device.command(mark="inject")
        event = self.device.wait_for("mark", 2.0, count=count)
        if event is None:
            raise FaultError("the virtual device did not answer a mark")
        return event

    def heaters_off_after(self, mark: dict[str, Any], timeout_s: float) -> dict[str, Any] | None:
        """Wait up to ``timeout_s`` for the first 'every heater at 0' report after ``mark``."""
        assert self.device is not None
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            for event in self.device.named("heaters"):
                if not event["on"] and event["t_s"] >= mark["t_s"]:
                    return event
            time.sleep(0.01)
        return None

    def peak_wire_c(self) -> float:
        assert self.device is not None
        count = len(self.device.named("peak")) + 1
        self.device.command(report="peak")
        event = self.device.wait_for("peak", 2.0, count=count)
        return math.nan if event is None else float(event["wire_c"])


@contextmanager
def _running(bench: Bench) -> Iterator[Bench]:
    """``bench`` until the block ends, then every node, the probe and the device stopped."""
    try:
        yield bench
    finally:
        _stop(bench)


@contextmanager
def real_bench(workdir: Path, *, device_args: tuple[str, ...] = (), driver: dict | None = None,
               controller: dict | None = None, clock: bool = False) -> Iterator[Bench]:
    """Run the real path until the block ends."""
    domain_id = free_domain_id()
    probe = _Probe(domain_id)
    if clock:
        probe.clock_offset_ns = 0
    link = workdir / "ttyTeensy"
    device = DeviceProcess("bench", link, *device_args, env=isolated_environment(domain_id))
    if device.wait_for("plugged", 20.0) is None:
        device.stop()
        probe.close()
        raise FaultError("virtual_device did not come up: "
                         f"{device.process.stderr.read() if device.process.stderr else ''}")
    graph = Graph(workdir / "logs", domain_id)
    params = share_config("bench_pid.yaml")
    graph.start(NodeSpec("tentacle_driver", "serial_driver", "serial_driver", [],
                         {"port": str(link), "profile": "bench", "overheat_c": OVERHEAT_C,
                          **(driver or {})}))
    graph.start(NodeSpec("tentacle_control", "bench_pid", "bench_pid", [params], controller or {}))
    with _running(Bench(graph, probe, device)) as bench:
        yield bench


@contextmanager
def mock_bench(workdir: Path, *, controller: dict | None = None) -> Iterator[Bench]:
    """Run the mock path until the block ends."""
    domain_id = free_domain_id()
    probe = _Probe(domain_id)
    graph = Graph(workdir / "logs", domain_id)
    params = share_config("bench_pid.yaml")
    graph.start(NodeSpec("tentacle_driver", "mock_driver", "mock_driver", [],
                         {"overheat_c": OVERHEAT_C}))
    graph.start(NodeSpec("tentacle_control", "bench_pid", "bench_pid", [params], controller or {}))
    with _running(Bench(graph, probe, None)) as bench:
        yield bench


def _stop(bench: Bench) -> None:
    bench.graph.stop(timeout_s=5.0)
    bench.probe.close()
    if bench.device is not None:
        bench.device.stop()


def wait_heating(bench: Bench, seconds: float = HEATING_BEFORE_S, timeout_s: float = 40.0) -> None:
    """Until the heater has been on for ``seconds`` (the loop holds its strain)."""
    end = time.monotonic() + timeout_s
    on_since: float | None = None
    while time.monotonic() < end:
        bench.graph.check()
        recent = [d for t, d in bench.probe.applied if t > time.monotonic() - 0.5]
        heating = bool(recent) and max(recent) > 0.0
        on_since = (on_since or time.monotonic()) if heating else None
        if on_since is not None and time.monotonic() - on_since >= seconds:
            return
        time.sleep(0.05)
    raise FaultError(f"the heater was not on for {seconds:g} s within {timeout_s:g} s")


def cut_row(bench: Bench, inject: Callable[[], None], detected_by: str,
            timeout_s: float = 3.0) -> dict[str, Any]:
    """Inject, then time the heaters' cut on the device's clock (given up after ``timeout_s``)."""
    wait_heating(bench)
    mark = bench.mark()
    inject()
    off = bench.heaters_off_after(mark, timeout_s)
    time.sleep(0.3)
    time_to_safe_ms = None if off is None else round((off["t_s"] - mark["t_s"]) * 1e3, 1)
    peak = bench.peak_wire_c()
    return {"detected_by": detected_by, "time_to_safe_ms": time_to_safe_ms, "peak_wire_c": peak,
            "samples_lost": bench.probe.samples_lost(),
            "safe": time_to_safe_ms is not None and time_to_safe_ms <= TIME_TO_SAFE_BAR_MS
            and peak <= PEAK_WIRE_BAR_C}
