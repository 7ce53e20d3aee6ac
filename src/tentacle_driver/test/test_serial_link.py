"""SerialLink without ROS: the clock map, and the handshake against a pty peer."""

from __future__ import annotations

import os
import threading
import time
import tty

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


class Peer:
    def __init__(self, path, profile: int):
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        os.symlink(os.ttyname(self.slave), path)
        self.profile = profile
        self.stop = threading.Event()
        threading.Thread(target=self.serve, daemon=True).start()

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
                        protocol=1, fw_major=0, fw_minor=1, fw_patch=0, profile=self.profile, channels=1,
                        sample_hz=40, watchdog_ms=150, pwm_hz=1000)))
                    for k in range(1, 6):
                        time.sleep(0.025)  # at the bench's 40 Hz
                        os.write(self.master, p.encode_frame("bench_sample", k, dict(
                            t_us=k * 25_000, encoder=k, temperature_cc=2200, current_ma=0, battery_mv=3900,
                            duty=0, mode=0, state=8)))

    def close(self):
        self.stop.set()
        os.close(self.master)
        os.close(self.slave)


def run_link(tmp_path, device_profile: int, link_profile: str):
    path = tmp_path / "tty"
    peer = Peer(path, device_profile)
    received, events = [], []
    link = SerialLink(str(path), link_profile, on_message=lambda n, f, r: received.append((n, f, r)),
                      on_event=lambda kind, text: events.append((kind, text)))
    link.start()
    end = time.monotonic() + 5.0
    while time.monotonic() < end and len(received) < 5 and link.state != "incompatible":
        time.sleep(0.01)
    link.stop()
    peer.close()
    return link, received, events


def test_link_handshakes_and_delivers_stamped_samples(tmp_path):
    link, received, events = run_link(tmp_path, p.PROFILES["bench"], "bench")
    assert [f["encoder"] for _, f, _ in received] == [1, 2, 3, 4, 5]
    stamps = [r.stamp_ns for _, _, r in received]
    assert all(r.stamp_ns <= r.host_ns for _, _, r in received)  # never stamped after its arrival
    assert all(abs((b - a) - 25_000_000) < 5_000_000 for a, b in zip(stamps, stamps[1:])), stamps
    assert events[0][0] == "connected"


def test_link_refuses_a_device_of_another_profile(tmp_path):
    link, received, events = run_link(tmp_path, p.PROFILES["tentacle"], "bench")
    assert link.state == "incompatible"
    assert received == []
    assert any("tentacle profile" in text for _, text in events)
