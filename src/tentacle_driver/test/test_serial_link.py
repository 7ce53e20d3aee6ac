"""
SerialLink without ROS.

SerialLink without ROS: the clock map, the handshake against a pty peer, and a reader thread
that survives bad device times, failing callbacks and its own death.
"""

from __future__ import annotations

import os
import threading
import time
import tty

import pytest

from tentacle_driver import protocol as p
from tentacle_driver.serial_link import ClockMap, SerialLink


def test_clock_map_takes_the_fastest_transit_of_its_window():
    clock = ClockMap(window_s=1.0)
    # Device at 0, 10, 20 ms; transits 3, 1, 2 ms: the 1 ms one sets the offset.
    stamps = [clock.observe(t_us, t_us * 1000 + transit_ns)
              for t_us, transit_ns in ((0, 3_000_000), (10_000, 1_000_000), (20_000, 2_000_000))]
    assert stamps[1] == 10_000_000 + 1_000_000
    assert stamps[2] == 20_000_000 + 1_000_000
    assert clock.offset_ns == 1_000_000
    # After the window the 1 ms candidate ages out.
    clock.observe(2_000_000, 2_000_000_000 + 2_500_000)
    assert clock.offset_ns == 2_500_000


def test_clock_map_stamps_keep_rising_through_a_burst():
    clock = ClockMap(window_s=10.0)
    # A backlog: frames 10 ms apart on the device, all read at host 1 s; then live, 1 ms transit.
    burst = [clock.observe(k * 10_000, 1_000_000_000) for k in range(6)]
    live = [clock.observe(t_us,
                          t_us * 1000 + 1_000_000) for t_us in range(60_000, 3_000_000, 10_000)]
    stamps = burst + live
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    assert live[-1] == 2_990_000_000 + 1_000_000  # the fast transit's offset, slewed in within 2 s
    assert clock.offset_ns == 1_000_000


class Peer:
    def __init__(self, path, profile: int, times_us: list[int] | None = None):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.symlink(os.ttyname(self.slave), path)
        self.profile = profile
        self.times_us = times_us or [k * 25_000 for k in range(1, 6)]
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self.serve, daemon=True)
        self.thread.start()

    def serve(self):
        try:
            self._serve()
        except OSError:  # closed under it at the end of the test
            return

    def _serve(self):
        decoder = p.FrameDecoder()
        while not self.stop.is_set():
            data = os.read(self.master, 1024)
            for item in decoder.feed(data):
                if isinstance(item, p.Frame) and item.decode()[0] == "hello":
                    os.write(self.master, p.encode_frame("hello_reply", 0, dict(
                        protocol=1, fw_major=0, fw_minor=1, fw_patch=0, profile=self.profile,
                        channels=1,
                        sample_hz=40, watchdog_ms=150, pwm_hz=1000)))
                    for k, t_us in enumerate(self.times_us, start=1):
                        time.sleep(0.025)  # at the bench's 40 Hz
                        os.write(self.master, p.encode_frame("bench_sample", k, dict(
                            t_us=t_us, encoder=k, temperature_cc=2200, current_ma=0,
                            battery_mv=3900,
                            duty=0, mode=0, state=8)))

    def close(self):
        # The serving thread ends before the descriptors are closed: a closed number is reused by
        # the next test's pty, where a thread still reading it would answer that test's HELLO.
        self.stop.set()
        os.close(self.slave)  # its read on the master now fails, which ends it
        self.thread.join(2.0)
        os.close(self.master)


def run_link(tmp_path, device_profile: int, link_profile: str, times_us: list[int] | None = None,
             fail_on_encoder: int | None = None, expect: int = 5):
    path = tmp_path / "tty"
    peer = Peer(path, device_profile, times_us)
    received, events = [], []

    def on_message(name, fields, receipt):
        if fields.get("encoder") == fail_on_encoder:
            raise ValueError("a publisher failed")
        received.append((name, fields, receipt))
    link = SerialLink(str(path), link_profile, on_message=on_message,
                      on_event=lambda kind, text: events.append((kind, text)))
    link.start()
    end = time.monotonic() + 5.0
    while time.monotonic() < end and len(received) < expect and link.state != "incompatible":
        time.sleep(0.01)
    alive = link.alive
    link.stop()
    peer.close()
    return link, received, events, alive


def test_link_handshakes_and_delivers_stamped_samples(tmp_path):
    link, received, events, _ = run_link(tmp_path, p.PROFILES["bench"], "bench")
    assert [f["encoder"] for _, f, _ in received] == [1, 2, 3, 4, 5]
    stamps = [r.stamp_ns for _, _, r in received]
    assert all(r.stamp_ns <= r.host_ns for _, _, r in received)  # never stamped after its arrival
    assert all(abs((b - a) - 25_000_000) < 5_000_000 for a, b in zip(stamps, stamps[1:])), stamps
    assert events[0][0] == "connected"


def test_link_refuses_a_device_of_another_profile(tmp_path):
    link, received, events, _ = run_link(tmp_path, p.PROFILES["tentacle"], "bench")
    assert link.state == "incompatible"
    assert received == []
    assert any("tentacle profile" in text for _, text in events)


def test_one_frame_with_an_absurd_device_time_is_dropped_and_the_stamps_stay_sane(tmp_path):
    times = [25_000, 50_000, 2**62, 75_000, 100_000, 125_000]  # one frame from a corrupted clock
    link, received, _, alive = run_link(tmp_path, p.PROFILES["bench"], "bench", times)
    assert alive
    assert [f["encoder"] for _, f, _ in received] == [1, 2, 4, 5, 6]
    assert link.counters["implausible_time"] == 1
    stamps = [r.stamp_ns for _, _, r in received]
    assert all(0 < s <= r.host_ns for s,
               (_, _, r) in zip(stamps, received)) and stamps == sorted(stamps)


def test_a_first_frame_with_an_absurd_time_gives_way_once_the_others_agree(tmp_path):
    times = [2**62] + [k * 25_000 for k in range(1, 9)]
    link, received, _, alive = run_link(tmp_path, p.PROFILES["bench"], "bench", times, expect=5)
    assert alive
    # The odd first frame set the map; five agreeing frames reset it, and all after are sane.
    assert link.counters["clock_resets"] == 1
    later = [r.stamp_ns for _, f, r in received if f["encoder"] >= 6]
    assert later and all(0 < s <= time.time_ns() for s in later)


def test_a_failing_callback_costs_one_frame_not_the_reader(tmp_path):
    link, received, events, alive = run_link(tmp_path, p.PROFILES["bench"], "bench",
                                             fail_on_encoder=2, expect=4)
    assert alive and link.counters["callback_errors"] == 1
    assert [f["encoder"] for _, f, _ in received] == [1, 3, 4, 5]
    assert any("a publisher failed" in text for _, text in events)


# the death is the point
@pytest.mark.filterwarnings("ignore::pytest.PytestUnhandledThreadExceptionWarning")
def test_a_dead_reader_thread_is_restarted(tmp_path):
    path = tmp_path / "tty"
    peer = Peer(path, p.PROFILES["bench"], [k * 25_000 for k in range(1, 200)])
    received = []
    link = SerialLink(str(path), "bench", on_message=lambda n, f, r: received.append(f))
    real_open = link._open
    calls = []

    def open_once_broken():
        calls.append(1)
        if len(calls) == 1:
            raise RuntimeError("a bug outside the per-frame guard")
        return real_open()
    link._open = open_once_broken
    link.start()
    link._thread.join(2.0)
    assert not link.alive  # the bug ended the thread
    link.restart()
    end = time.monotonic() + 5.0
    while time.monotonic() < end and len(received) < 3:
        time.sleep(0.01)
    assert link.alive and len(received) >= 3 and link.counters["reader_restarts"] == 1
    link.stop()
    peer.close()
