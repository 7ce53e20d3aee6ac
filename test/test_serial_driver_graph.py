"""
serial_driver against the firmware core on a real pty (virtual_device), over DDS.

And against a scripted peer on a pty of the test's own, for the faults the real firmware
never makes: duplicates, reordering, truncation, garbage, another protocol version.
"""

from __future__ import annotations

import os
import signal
import threading
import time
import tty
from pathlib import Path

import numpy as np
import pytest
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from sensor_msgs.msg import JointState, Temperature
from std_msgs.msg import Float64
from tentacle_msgs.msg import DutyCycle, Strain

from graph_helpers import SENDER, Probe, start_graph
from tentacle_bringup import TENTACLE_CONFIG, NodeSpec, by_role, share_config, tentacle_graph
from tentacle_driver import protocol as p
from tentacle_driver.virtual_device import DeviceProcess
from tentacle_model import topics
from tentacle_ros import node_support as ns

pytestmark = pytest.mark.graph


def driver_spec(link: Path, profile: str, **parameters) -> NodeSpec:
    # The virtual device's tentacle is the virtual one: its calibration, named.
    hall = {"hall_calibration_file": "virtual"} if profile == "tentacle" else {}
    return NodeSpec("tentacle_driver", "serial_driver", "serial_driver", [],
                    {"port": str(link), "profile": profile, "diagnostics_period_s": 0.2,
                     "owners": [f"{SENDER}|bench_pid"], **hall,
                     **parameters})


def diagnostics_values(messages: list[DiagnosticArray]) -> dict[str, str]:
    return {kv.key: kv.value for kv in messages[-1].status[0].values} if messages else {}


class Subscribed:
    """A probe with joint_states / applied / diagnostics collected (with arrival times)."""

    def __init__(self, probe: Probe):
        self.probe = probe
        self.joints: list[tuple[float, JointState]] = []
        self.applied: list[DutyCycle] = []
        self.diagnostics: list[DiagnosticArray] = []
        node = probe.node
        # Best effort like the controllers, with a deep queue: the tests count the driver's
        # samples, and on a busy machine a queue of 5 lost one to the probe itself.
        self.joint_subscription = node.create_subscription(
            JointState, topics.JOINT_STATES, lambda m: self.joints.append((time.monotonic(), m)),
            ns.EVERY_SAMPLE_QOS)
        node.create_subscription(DutyCycle, topics.DUTY_CYCLE_APPLIED, self.applied.append,
                                 ns.SENSOR_QOS)
        node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, self.diagnostics.append, 10)
        self.duty = node.create_publisher(DutyCycle, topics.DUTY_CYCLE, ns.DUTY_QOS)

    def diag(self) -> dict[str, str]:
        return diagnostics_values(self.diagnostics)


@pytest.fixture
def tentacle_link(tmp_path):
    link = tmp_path / "ttyTeensy"
    device = DeviceProcess("tentacle", link)
    assert device.wait_for("plugged", 20.0), device.stop()
    graph = start_graph(tmp_path, driver_spec(link, "tentacle", duty_max=[0.5] * 12))
    probe = Probe("probe")
    yield device, graph, Subscribed(probe)
    probe.close()
    graph.stop()
    device.stop()


def test_tentacle_streams_at_100_hz_and_duties_reach_the_firmware_clamped(tentacle_link):
    device, graph, sub = tentacle_link
    assert sub.probe.spin_until(lambda: len(sub.joints) > 20,
                                20.0), "no joint_states from serial_driver"
    start = len(sub.joints)
    assert sub.probe.spin_until(lambda: len(sub.joints) - start > 100, 30.0)
    # The rate from the samples' own stamps (the device's clock), which a busy host cannot bend;
    # the wall-clock rate the host achieves is benchmarks/serial_link.py's figure.
    stamps = np.array([ns.stamp_seconds(m.header.stamp) for _, m in sub.joints[start:]])
    period_s = float(np.median(np.diff(stamps)))
    assert period_s == pytest.approx(0.010, abs=0.0005), \
        f"joint_states every {period_s * 1e3:.2f} ms of device time"
    assert list(sub.joints[-1][1].name) == ["x1", "y1", "x2", "y2", "x3", "y3"]
    first = np.array(sub.joints[-1][1].position)
    assert np.all(np.abs(first) < 0.05), first  # cold springs, joints near 0

    command = DutyCycle(sender=SENDER, channels=[0, 3],
                        duty=[0.9, 0.3])  # channel 0 over its 0.5 ceiling

    def heating():
        sub.duty.publish(command)
        return sub.applied and sub.applied[-1].duty[0] == pytest.approx(0.5, abs=1e-4)
    assert sub.probe.spin_until(heating, 15.0), "the clamped duty never came back as applied"
    assert sub.applied[-1].duty[3] == pytest.approx(0.3, abs=1e-4)
    sub.probe.spin_until(lambda: (sub.duty.publish(command), False)[1], 4.0)
    moved = np.array(sub.joints[-1][1].position)
    # x1 up (A heated), y1 down (B)
    assert moved[0] > first[0] + 0.05 and moved[1] < first[1] - 0.02, moved
    assert sub.probe.spin_until(lambda: sub.diag().get("link_state") == "connected"
                                and int(sub.diag().get("clamped", 0)) > 0, 15.0), sub.diag()
    assert int(sub.diag()["rx_crc"]) == 0 and int(sub.diag()["firmware_rx_crc"]) == 0
    graph.check()


def test_replug_on_the_same_path_resumes_by_itself(tentacle_link):
    device, graph, sub = tentacle_link
    assert sub.probe.spin_until(lambda: len(sub.joints) > 20, 20.0)
    device.replug()
    assert device.wait_for("unplugged", 5.0, count=1)
    plugged = device.wait_for("plugged", 5.0, count=2)
    assert plugged, device.events
    assert sub.probe.spin_until(lambda: sub.joints[-1][0] > plugged["received_monotonic_s"],
                                5.0), \
        "no joint_states after the replug"
    gap = sub.joints[-1][0] - plugged["received_monotonic_s"]
    assert gap < 1.0, f"data resumed {gap:.2f} s after the replug"
    assert sub.probe.spin_until(lambda: int(sub.diag().get("link_connects", 0)) >= 2,
                                15.0), sub.diag()
    graph.check()


def test_killed_host_lets_the_firmware_watchdog_zero_every_pwm(tentacle_link):
    device, graph, sub = tentacle_link
    assert sub.probe.spin_until(lambda: len(sub.joints) > 20, 20.0)
    sub.probe.spin_until(lambda: (sub.duty.publish(DutyCycle(sender=SENDER,
                                                             channels=list(range(12)),
                                                             duty=[0.2] * 12)), False)[1],
                         1.0)
    assert sub.applied and max(sub.applied[-1].duty) > 0.1
    process = graph.processes[0][1]
    os.killpg(process.pid, signal.SIGKILL)  # no goodbye: the heartbeats just stop
    watchdog = device.wait_for("watchdog", 2.0)
    assert watchdog is not None, device.events[-5:]
    # The device's own count; 150 ms + a tick on an idle host (PROTOCOL.md), later only if the host
    # starves the virtual device's process: the firmware's host test holds the exact figure.
    assert watchdog["after_ms"] <= 1000


def test_bench_profile_publishes_the_bench_topics_and_heats(tmp_path):
    link = tmp_path / "ttyBench"
    device = DeviceProcess("bench", link)
    assert device.wait_for("plugged", 20.0), device.stop()
    graph = start_graph(tmp_path, driver_spec(link, "bench"))
    sub = Subscribed(Probe("probe"))
    probe = sub.probe
    strain: list[Strain] = []
    temperature: list[Temperature] = []
    probe.node.create_subscription(Strain, topics.BENCH_STRAIN, strain.append, ns.SENSOR_QOS)
    probe.node.create_subscription(Temperature, topics.BENCH_TEMPERATURE, temperature.append,
                                   ns.SENSOR_QOS)
    duty = sub.duty
    setpoint = probe.node.create_publisher(Float64, topics.BENCH_TEMPERATURE_SETPOINT,
                                           ns.COMMAND_QOS)
    try:
        assert probe.spin_until(lambda: len(strain) > 40 and len(temperature) > 40, 20.0)
        cold = strain[-1].strain
        assert 0.85 < cold < 0.95
        assert temperature[-1].temperature == pytest.approx(22.0, abs=1.5)
        assert probe.spin_until(lambda: (duty.publish(DutyCycle(sender=SENDER, channels=[0],
                                                                duty=[0.2])),
                                         strain[-1].strain > cold + 0.1)[1],
                                30.0), strain[-1].strain
        # The firmware's temperature loop takes over from duty mode.
        # Published until the loop runs: a busy host may match the setpoint's publisher late.
        assert probe.spin_until(lambda: (setpoint.publish(Float64(data=35.0)),
                                         "loop" in sub.diag().get("firmware_flags", ""))[1],
                                15.0), sub.diag()
        graph.check()
    finally:
        probe.close()
        graph.stop()
        device.stop()


def test_line_noise_at_ber_1e3_is_counted_and_never_published(tmp_path):
    link = tmp_path / "ttyNoisy"
    device = DeviceProcess("tentacle", link, "--ber", "1e-3", "--seed", "5")
    assert device.wait_for("plugged", 20.0), device.stop()
    graph = start_graph(tmp_path, driver_spec(link, "tentacle"))
    sub = Subscribed(Probe("probe"))
    try:
        assert sub.probe.spin_until(lambda: len(sub.joints) > 300, 20.0), len(sub.joints)
        positions = np.array([m.position for _, m in sub.joints])
        assert np.all(np.isfinite(positions)) and np.all(np.abs(positions) < 0.1), \
            "a corrupted sample was published"
        stamps = np.array([m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _,
                           m in sub.joints])
        assert np.all(np.diff(stamps) > 0), "stamps went backwards"
        assert sub.probe.spin_until(lambda: int(sub.diag().get("rx_crc",
                                                               0))
                                    + int(sub.diag().get("rx_cobs", 0))
                                    > 0, 5.0), sub.diag()
        graph.check()
    finally:
        sub.probe.close()
        graph.stop()
        device.stop()


class ScriptedPeer:
    """A pty of the test's own that answers HELLO and sends exactly the bytes it is told."""

    def __init__(self, link: Path, protocol_version: int = p.PROTOCOL_VERSION):
        self.master, slave = os.openpty()
        tty.setraw(slave)
        self.slave = slave
        os.symlink(os.ttyname(slave), link)
        self.version = protocol_version
        self.seq = 0
        self.received: list[tuple[str, dict]] = []
        self.hello = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._serve, daemon=True)
        self._thread.start()

    def frame(self, name: str, fields: dict | None = None, seq: int | None = None) -> bytes:
        if seq is None:
            seq, self.seq = self.seq, self.seq + 1
        return p.encode_frame(name, seq, fields, version=self.version)

    def send(self, data: bytes) -> None:
        os.write(self.master, data)

    def _serve(self) -> None:
        decoder = p.FrameDecoder()
        while not self._stop.is_set():
            try:
                data = os.read(self.master, 4096)
            except OSError:
                time.sleep(0.01)
                continue
            for item in decoder.feed(data):
                if isinstance(item, p.Frame):
                    name, fields = item.decode()
                    self.received.append((name, fields))
                    if name == "hello":
                        self.send(self.frame("hello_reply", dict(
                            protocol=self.version, fw_major=0, fw_minor=1, fw_patch=0, profile=2,
                            channels=12,
                            sample_hz=100, watchdog_ms=150, pwm_hz=1000), seq=1000))
                        self.seq = 1001
                        self.hello.set()

    def close(self) -> None:
        self._stop.set()
        for fd in (self.master, self.slave):
            os.close(fd)


def sample(t_us: int, hall: int) -> dict:
    return {"t_us": t_us, "hall": [hall] * 6, "duty": [0] * 12, "state": 8}


def test_faults_from_a_scripted_peer_drop_exactly_the_bad_frames(tmp_path):
    link = tmp_path / "ttyScripted"
    peer = ScriptedPeer(link)
    graph = start_graph(tmp_path, driver_spec(link, "tentacle"))
    sub = Subscribed(Probe("probe"))
    try:
        assert sub.probe.spin_until(lambda: peer.hello.is_set(),
                                    20.0), "the driver never said HELLO"
        # Best effort: every frame counts, so the probe must hear the driver before the first is
        # sent.
        assert sub.probe.spin_until(lambda: sub.joint_subscription.get_publisher_count() > 0, 20.0)
        sub.probe.spin_for(0.5)  # the driver's side of the match settles
        # This peer is silent until it is told to send, so the driver reopens the port after every
        # link_timeout_s (0.5 s); frames sent while it reopens are lost. Send right after a
        # handshake.
        peer.hello.clear()
        assert sub.probe.spin_until(lambda: peer.hello.is_set(),
                                    5.0), "the driver did not reconnect"
        hall_cold = 2568 * 16  # ~2.07 V: near 0 rad on the shipped calibration
        rng = np.random.default_rng(3)
        chunks: list[bytes] = []
        for k in range(60):
            stream = bytearray()
            t_us = 1_000_000 + 10_000 * k
            good = peer.frame("tentacle_sample", sample(t_us, hall_cold + k))
            stream += good
            if k % 10 == 1:
                stream += good  # a duplicate (same seq)
            if k % 10 == 3:
                stream += peer.frame("tentacle_sample", sample(t_us - 5000, 60000),
                                     seq=peer.seq - 3)  # stale
            if k % 10 == 5:
                stream += bytes(rng.integers(1, 256, 30, dtype=np.uint8)) + b"\x00"  # garbage
            if k % 10 == 7:
                bad = bytearray(peer.frame("tentacle_sample", sample(t_us + 5000, 60000)))
                bad[5] ^= 0x10  # a flipped bit
                stream += bad
                peer.seq -= 1  # that seq was never validly used
            if k % 10 == 9:
                stream += peer.frame("tentacle_sample",
                                     sample(t_us + 5000, 60000))[:12] + b"\x00"  # truncated
                peer.seq -= 1
            chunks.append(bytes(stream))
        before = len(sub.joints)
        for chunk in chunks:  # at the device's 100 Hz
            peer.send(chunk)
            sub.probe.spin_for(0.01)
        assert sub.probe.spin_until(lambda: len(sub.joints) - before >= 60,
                                    30.0), len(sub.joints) - before
        sub.probe.spin_for(0.3)
        published = [m for _, m in sub.joints[before:]]
        assert len(published) == 60, "a valid frame was lost or a bad one published"
        volts = [(hall_cold + k) / 16 * 3.3 / 4095 for k in range(60)]
        assert all(abs(m.position[0]) < 0.1 for m in published)
        increasing = [m.position[0] for m in published]
        assert increasing == sorted(increasing) and volts[0] < volts[-1]
        assert sub.probe.spin_until(lambda: int(sub.diag().get("rx_duplicate", 0)) == 6
                                    and int(sub.diag().get("rx_stale", 0)) == 6, 15.0), sub.diag()
        d = sub.diag()
        assert int(d["rx_crc"]) + int(d["rx_cobs"]) + int(d["rx_short"]) >= 12
        graph.check()
    finally:
        sub.probe.close()
        graph.stop()
        peer.close()


def test_a_peer_of_another_protocol_version_is_refused_and_said_so(tmp_path):
    link = tmp_path / "ttyOther"
    peer = ScriptedPeer(link, protocol_version=2)
    graph = start_graph(tmp_path, driver_spec(link, "tentacle"))
    sub = Subscribed(Probe("probe"))
    try:
        # The driver's HELLO is v1; this peer answers in v2 frames, which v1 refuses to parse.
        assert sub.probe.spin_until(lambda: int(sub.diag().get("rx_version", 0)) > 0,
                                    20.0), sub.diag()
        peer.send(peer.frame("tentacle_sample", sample(1, 40000)))
        sub.probe.spin_for(0.5)
        assert sub.joints == []
        assert sub.diag()["link_state"] != "connected"
        assert sub.diagnostics[-1].status[0].level in (DiagnosticStatus.WARN,
                                                       DiagnosticStatus.ERROR)
        assert "version" in sub.diagnostics[-1].status[0].message
        graph.check()
    finally:
        sub.probe.close()
        graph.stop()
        peer.close()


def test_bench_pid_closes_its_loop_through_the_serial_path(tmp_path):
    """The graph that runs on the mock driver, with serial_driver + firmware core instead."""
    link = tmp_path / "ttyBenchLoop"
    device = DeviceProcess("bench", link)
    assert device.wait_for("plugged", 20.0), device.stop()
    config = Path(__file__).resolve().parents[1] / "src" / "tentacle_bringup" / "config" \
        / "bench_pid.yaml"
    graph = start_graph(tmp_path, driver_spec(link, "bench"),
                        NodeSpec("tentacle_control", "bench_pid", "bench_pid", [config], {}))
    probe = Probe("probe")
    strain: list[Strain] = []
    probe.node.create_subscription(Strain, topics.BENCH_STRAIN, strain.append, ns.SENSOR_QOS)
    reference = probe.node.create_publisher(Float64, topics.BENCH_STRAIN_REFERENCE,
                                            ns.REFERENCE_QOS)
    try:
        assert probe.spin_until(lambda: len(strain) > 40, 20.0)
        reference.publish(Float64(data=1.3))
        probe.spin_for(12.0)  # thesis-like step-up settles in ~3 s on this plant
        tail = np.array([m.strain for m in strain[-80:]])  # the last 2 s
        assert abs(tail.mean() - 1.3) < 0.03, tail.mean()
        graph.check()
    finally:
        probe.close()
        graph.stop()
        device.stop()


def test_full_duty_over_the_pty_is_cut_by_the_sent_thermal_model_and_held_until_a_reset(tmp_path):
    """
    The overheat cut's hardware path, over the pty.

    The hardware path of the overheat cut: serial_driver sends the spring's THERMAL_MODEL over
    the pty, the firmware core cuts a full-duty wire below 85 degC, the cut holds while the owner
    keeps asking, and ~/reset_overheat while still hot ends in the firmware's refusal of
    CLEAR_FAULT.
    """
    from std_srvs.srv import Trigger

    from tentacle_model.thermal import DEFAULT_THERMAL_MODEL

    link = tmp_path / "ttyBench"
    device = DeviceProcess("bench", link)
    assert device.wait_for("plugged", 20.0), device.stop()
    graph = start_graph(tmp_path, driver_spec(link, "bench", duty_max=[1.0],
                                              thermal_model_file=str(DEFAULT_THERMAL_MODEL)))
    sub = Subscribed(Probe(SENDER))
    probe = sub.probe
    reset = probe.node.create_client(Trigger, "/serial_driver/reset_overheat")
    try:
        assert reset.wait_for_service(timeout_sec=30.0)
        device.command(watch_wire_c=85.0)
        assert probe.spin_until(lambda: (sub.duty.publish(DutyCycle(sender=SENDER, channels=[0],
                                                                    duty=[1.0])),
                                         "overheat" in sub.diag().get("firmware_flags", ""))[1],
                                60.0), sub.diag()
        assert device.named("overheat"), "no firmware overheat event"
        # THERMAL_MODEL and LIMITS taken
        assert not device.named("rejected"), device.named("rejected")
        future = reset.call_async(Trigger.Request())
        assert probe.spin_until(future.done, 10.0)
        assert probe.spin_until(lambda: graph.log_has("serial_driver", "CLEAR_FAULT refused"),
                                10.0)
        before = len(sub.applied)
        probe.spin_until(lambda: (sub.duty.publish(DutyCycle(sender=SENDER, channels=[0],
                                                             duty=[1.0])), False)[1], 2.0)
        assert len(sub.applied) > before and max(m.duty[0]
                                                 for m in sub.applied[before:]) == 0.0  # latched
        assert not device.named("wire_above"), "the wire passed 85 degC"
        graph.check()
    finally:
        probe.close()
        graph.stop()
        device.stop()


def test_the_six_axis_controllers_in_one_process_drive_every_spring_of_the_device(tmp_path):
    """
    The composed six axis controllers drive every spring of the device.

    Hardware parity of the default tentacle layout: the composed axis_controllers process on
    serial_driver over the firmware core behind a pty, with the driver's default owners (each
    pair's <axis>_controller) heats all twelve springs, and the driver sees no stranger.
    """
    link = tmp_path / "ttyTeensy"
    device = DeviceProcess("tentacle", link)
    assert device.wait_for("plugged", 20.0), device.stop()
    config = share_config(TENTACLE_CONFIG)
    nodes = by_role(tentacle_graph(yaml.safe_load(config.read_text()), "pid",
                                   driver="serial_driver"))
    driver = NodeSpec.of(nodes["driver"], config, {"port": str(link), "diagnostics_period_s": 0.2,
                                                   "hall_calibration_file": "virtual"})
    graph = start_graph(tmp_path, driver, NodeSpec.of(nodes["axes"], config))
    probe = Probe("probe")
    # No Subscribed here: its /duty_cycle publisher would be a stranger that blocks every raise.
    applied: list[DutyCycle] = []
    diagnostics: list[DiagnosticArray] = []
    probe.node.create_subscription(DutyCycle, topics.DUTY_CYCLE_APPLIED, applied.append,
                                   ns.SENSOR_QOS)
    probe.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, diagnostics.append, 10)
    references = [probe.node.create_publisher(Float64, topics.axis_reference_topic(axis),
                                              ns.REFERENCE_QOS) for axis in topics.TENTACLE_AXES]
    try:
        for publisher in references:
            publisher.publish(Float64(data=0.0))

        def every_spring_heated() -> bool:
            return bool(applied) and all(d > 0.0 for d in applied[-1].duty)
        assert probe.spin_until(every_spring_heated, 40.0), \
            (applied[-1].duty if applied else None, diagnostics_values(diagnostics),
             graph.log_text("axis_controllers")[-2000:])

        # Every publisher of /duty_cycle is an owner (raises refused while discovery was still
        # matching them are counted in "unowned" and harmless: a denial, never heat).
        def no_stranger() -> bool:
            return diagnostics_values(diagnostics).get("command_strangers") == "-"
        assert probe.spin_until(no_stranger, 10.0), diagnostics_values(diagnostics)
        graph.check()
    finally:
        probe.close()
        graph.stop()
        device.stop()
