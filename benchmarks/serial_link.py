"""
The serial path, measured: serial_driver <-> pty <-> the firmware core (virtual_device).

    ./tentacle exec python benchmarks/serial_link.py [--seconds 20]

Prints, for the tentacle profile: the /tentacle/joint_states rate; the driver-added
latency (bytes read -> messages published, p50/p99, bar p99 <= 2 ms); the device-stamp ->
subscriber latency (p50/p99: the virtual device's clock is CLOCK_MONOTONIC from its boot,
so the true sample time is known); the command round trip (/duty_cycle publish -> the
firmware's applied duty back on /duty_cycle/applied); the pty + core round trip and
sustained frame rate without ROS; the time for data to flow again after each of five
replugs (bar <= 1 s); and the firmware watchdog after the driver is killed (bar <= 200 ms).
"""

from __future__ import annotations

import argparse
import os
import signal
import tempfile
import time
from pathlib import Path

import numpy as np
import serial
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import JointState
from tentacle_msgs.msg import DutyCycle

from tentacle_bringup import Graph, NodeSpec, free_domain_id, isolated_environment
from tentacle_driver import protocol as p
from tentacle_driver.virtual_device import DeviceProcess
from tentacle_model import topics
from tentacle_ros import node_support as ns

SENDER = "serial_link_benchmark"  # the drivers refuse commands that name no sender


def percentiles(values_s: list[float]) -> str:
    a = np.asarray(values_s) * 1e3
    return (f"p50 {np.percentile(a, 50):.3f} ms, p99 {np.percentile(a, 99):.3f} ms, max "
            f"{a.max():.3f} ms (n={a.size})")


class Probe:
    def __init__(self) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("serial_benchmark", context=self.context)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.joints: list[tuple[int, float, JointState]] = []  # (wall ns, monotonic s, msg)
        self.applied: list[tuple[float, DutyCycle]] = []
        self.diag: dict[str, str] = {}
        self.node.create_subscription(JointState, topics.JOINT_STATES, self._joint, ns.SENSOR_QOS)
        self.node.create_subscription(DutyCycle, topics.DUTY_CYCLE_APPLIED,
                                      lambda m: self.applied.append((time.monotonic(), m)),
                                      ns.SENSOR_QOS)
        self.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self._diag, 10)
        self.duty = self.node.create_publisher(DutyCycle, topics.DUTY_CYCLE, ns.DUTY_QOS)

    def _joint(self, msg: JointState) -> None:
        self.joints.append((time.time_ns(), time.monotonic(), msg))

    def _diag(self, msg: DiagnosticArray) -> None:
        if msg.status and msg.status[0].name.startswith("serial_driver"):
            self.diag = {kv.key: kv.value for kv in msg.status[0].values}

    def spin(self, seconds: float, each=None) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.002)
            if each:
                each()


def direct_link(link: Path, count: int = 500) -> None:
    """Time HELLO round trips and a DUTY burst over a pty + firmware core, without ROS."""
    port = serial.Serial(str(link), timeout=0.5)
    decoder = p.FrameDecoder()
    rtts = []
    for seq in range(count):
        start = time.perf_counter()
        port.write(p.encode_frame("hello", seq, {"protocol": 1}))
        got = False
        while not got and time.perf_counter() - start < 0.5:
            for item in decoder.feed(port.read(max(1, port.in_waiting))):
                if isinstance(item, p.Frame) and item.type == p.LAYOUTS["hello_reply"][0]:
                    got = True
        rtts.append(time.perf_counter() - start)
    print(f"pty + firmware core round trip (HELLO -> HELLO_REPLY): {percentiles(rtts)}")

    def latest_status(seconds: float) -> dict | None:
        status, end = None, time.perf_counter() + seconds
        while time.perf_counter() < end:
            for item in decoder.feed(port.read(max(1, port.in_waiting))):
                if isinstance(item, p.Frame) and item.type == p.LAYOUTS["status"][0]:
                    status = item.decode()[1]
        return status

    before = latest_status(1.2)
    frames = 20000
    burst = b"".join(p.encode_frame("duty", count + k,
                                    {"items": [(ch, k % 65536) for ch in range(12)]})
                     for k in range(frames))
    start = time.perf_counter()
    port.write(burst)
    port.flush()
    elapsed = time.perf_counter() - start
    after = latest_status(2.5)  # STATUS at 1 Hz: these count what the core accepted meanwhile
    accepted = after["rx_ok"] - before["rx_ok"] if before and after else float("nan")
    print(f"sustained host -> device: {frames} DUTY frames of 12 channels ({len(burst)} bytes) "
          "through the pty "
          f"in {elapsed:.3f} s = {frames / elapsed:.0f} frames/s; the core accepted {accepted} of "
          "them "
          f"(crc errors {after['rx_crc'] if after else '?'})")
    port.close()


def main() -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=20.0)
    args = parser.parse_args()
    domain = free_domain_id()
    os.environ.update(isolated_environment(domain))
    folder = Path(tempfile.mkdtemp(prefix="serial_bench_"))
    link = folder / "ttyTeensy"
    device = DeviceProcess("tentacle", link)
    assert device.wait_for("plugged", 30.0), "the virtual device did not start"
    boot = device.wait_for("boot", 1.0)
    wall_minus_mono_ns = time.time_ns() - time.monotonic_ns()
    graph = Graph(folder / "logs", domain)
    graph.start(NodeSpec("tentacle_driver", "serial_driver", "serial_driver", [],
                         {"port": str(link), "profile": "tentacle", "diagnostics_period_s": 0.5,
                          "hall_calibration_file": "virtual"}))
    probe = Probe()
    try:
        probe.spin(5.0)
        if not probe.joints:
            print("no joint_states: see", folder / "logs")
            return 1
        start = len(probe.joints)
        probe.spin(args.seconds)
        window = probe.joints[start:]
        rate = (len(window) - 1) / (window[-1][1] - window[0][1])
        print(f"/tentacle/joint_states through serial_driver: {rate:.2f} Hz over "
              f"{args.seconds:.0f} s "
              f"({len(window)} messages)")
        d = probe.diag
        print("driver-added latency (read -> published, in the driver, last "
              f"{min(4096, int(d['samples']))} "
              f"samples): p50 {d['driver_latency_ms_p50']} ms, p99 {d['driver_latency_ms_p99']} "
              "ms, "
              f"max {d['driver_latency_ms_max']} ms")
        offset_ns = int(d["clock_offset_ns"])
        latencies = []
        for wall_ns, _, msg in window:
            stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            device_us = (stamp_ns - offset_ns) / 1000.0
            true_wall_ns = boot["monotonic_boot_ns"] + device_us * 1000.0 + wall_minus_mono_ns
            latencies.append((wall_ns - true_wall_ns) * 1e-9)
        print(f"device stamp -> subscriber callback (pty, driver, DDS): {percentiles(latencies)}")
        print(f"link counters: rx_crc {d['rx_crc']}, rx_lost {d['rx_lost']}, rx_duplicate "
              f"{d['rx_duplicate']}, "
              f"firmware_rx_crc {d['firmware_rx_crc']}, firmware watchdog trips "
              f"{d['firmware_watchdog_trips']}")

        # Command round trip: a new duty published -> the firmware reports it applied.
        rtts = []
        for k in range(60):
            value = 0.05 + 0.01 * (k % 5)
            sent = time.monotonic()
            probe.duty.publish(DutyCycle(sender=SENDER, channels=[0], duty=[value]))
            seen = len(probe.applied)
            probe.spin(0.15)
            back = next((t for t, m in probe.applied[seen:] if abs(m.duty[0] - value) < 1e-4),
                        None)
            if back is not None:
                rtts.append(back - sent)
        print("command round trip (/duty_cycle -> firmware -> /duty_cycle/applied, includes the "
              "wait for the "
              f"next 100 Hz sample): {percentiles(rtts)} ({60 - len(rtts)} not seen)")

        gaps = []
        for k in range(5):
            device.replug()
            plugged = device.wait_for("plugged", 5.0, count=k + 2)
            if plugged is None:
                print("replug: the device did not come back")
                break
            end = time.monotonic() + 5.0
            while time.monotonic() < end and probe.joints[-1][1] \
                    <= plugged["received_monotonic_s"]:
                probe.spin(0.005)
            gaps.append(probe.joints[-1][1] - plugged["received_monotonic_s"])
            probe.spin(1.0)
        print("replug -> data flowing again: " + ", ".join(f"{g:.3f} s" for g in gaps)
              + f" (max {max(gaps):.3f} s)")

        probe.spin(1.0,
                   each=lambda: probe.duty.publish(DutyCycle(sender=SENDER,
                                                             channels=list(range(12)),
                                                             duty=[0.2] * 12)))
        process = graph.processes[0][1]
        trips_before = len(device.named("watchdog"))  # each replug's silence tripped it too
        os.killpg(process.pid, signal.SIGKILL)
        killed = time.monotonic()
        watchdog = device.wait_for("watchdog", 3.0, count=trips_before + 1)
        if watchdog:
            print("driver killed -> firmware watchdog zeroed every PWM after "
                  f"{watchdog['after_ms']} ms of silence "
                  f"(device clock; seen {1e3 * (watchdog['received_monotonic_s'] - killed):.0f} "
                  "ms after the kill)")
        else:
            print("driver killed -> no watchdog event within 3 s")
        direct_link(link)
    finally:
        probe.executor.shutdown()
        graph.stop()
        device.stop()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
