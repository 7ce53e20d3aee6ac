"""
The host end of the serial link: port, reader thread, handshake, reconnect, counters.

No ROS here. ``SerialLink`` owns a pyserial port on a reader thread that never touches
an executor: it opens the port (retrying with backoff while it is missing), says HELLO,
checks the device's HELLO_REPLY (protocol and profile), decodes every frame, applies the
sequence rule, maps device time to host time, keeps the firmware's watchdog fed with
HEARTBEATs, and reopens the port after an unplug or a silent device. What it receives
goes to ``on_message(name, fields, receipt)``; what it finds goes to ``on_event``.

The thread survives whatever one frame does: an exception while decoding or in
``on_message`` is counted (``reader_errors``, ``callback_errors``) and that frame dropped;
a device time that jumps by more than ``CLOCK_JUMP_S`` from the clock map's is dropped
(``implausible_time``) unless ``CLOCK_JUMP_CONFIRM`` frames in a row agree on the new time
(the device really restarted its clock). ``alive`` says whether the thread runs, and
``restart`` starts a new one, for a supervisor. ``resolve_port('auto')`` finds the Teensy.
"""

from __future__ import annotations

import glob
import threading
import time
from collections import Counter, deque
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any, Callable

import serial
from serial.tools import list_ports
from serial.tools.list_ports_common import ListPortInfo

from .protocol import (PROFILES, PROTOCOL_VERSION, REJECT_REASONS, Frame, FrameDecoder,
                       ProtocolError, Rejected, SeqTracker, encode_frame)

CLOCK_WINDOW_S = 10.0
CLOCK_JUMP_S = 1.0       # a device time this far off the map's is implausible
CLOCK_JUMP_CONFIRM = 5   # ...unless this many frames in a row agree on it


TEENSY_BY_ID = "/dev/serial/by-id/usb-Teensyduino_*"
TEENSY_USB_ID = (0x16C0, 0x0483)  # PJRC's vendor id, the Teensy's USB-serial product id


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


@dataclass(frozen=True)
class Receipt:
    """When a frame arrived: host clock (ns, the stamp's clock) and monotonic read time (s)."""

    host_ns: int
    read_monotonic_s: float
    stamp_ns: int | None  # device time mapped to the host clock (frames with t_us)


class ClockMap:
    """
    Device µs -> host ns by the minimum-delay offset over a sliding window.

    A smaller offset (a faster transit found) is slewed in, at most ``CLOCK_SLEW`` of each
    frame's device interval, so that the mapped stamps keep rising: frames read in a burst
    (a backlog after the port opens) would otherwise all map to the burst's arrival time.
    A larger one (the fast transit aged out, or drift) is taken at once: stamps only jump forwards.
    """

    CLOCK_SLEW = 0.5

    def __init__(self, window_s: float = CLOCK_WINDOW_S):
        self.window_ns = int(window_s * 1e9)
        self._candidates: deque[tuple[int,
                                      int]] = deque()  # (host_ns, offset_ns), offsets increasing
        self._applied_ns: int | None = None  # the offset the last stamp used
        self._last_device_us: int | None = None

    def reset(self) -> None:
        self._candidates.clear()
        self._applied_ns = self._last_device_us = None

    def observe(self, device_us: int, host_ns: int) -> int:
        """Feed one (device, host) pair; returns the device time mapped to host ns."""
        offset = host_ns - device_us * 1000
        while self._candidates and self._candidates[-1][1] >= offset:
            self._candidates.pop()
        self._candidates.append((host_ns, offset))
        while self._candidates[0][0] < host_ns - self.window_ns:
            self._candidates.popleft()
        target = self._candidates[0][1]
        if self._applied_ns is None or target >= self._applied_ns or self._last_device_us is None \
                or device_us <= self._last_device_us:
            self._applied_ns = target
        else:
            slew = int(self.CLOCK_SLEW * (device_us - self._last_device_us) * 1000)
            self._applied_ns = max(target, self._applied_ns - slew)
        self._last_device_us = device_us
        return device_us * 1000 + self._applied_ns

    @property
    def offset_ns(self) -> int | None:
        return self._candidates[0][1] if self._candidates else None

    def jump_ns(self, device_us: int, host_ns: int) -> int:
        """How far this pair's offset lies from the map's (0 for the first pair)."""
        return 0 if not self._candidates else (host_ns - device_us * 1000) - self._candidates[0][1]


class SerialLink:
    """See the module docstring. States: disconnected, handshake, connected, incompatible."""

    def __init__(self, port: str | Callable[[], str], profile: str, *,
                 on_message: Callable[[str, dict[str, Any], Receipt], None],
                 on_event: Callable[[str, str], None] = lambda kind, text: None,
                 host_clock_ns: Callable[[], int] = time.time_ns,
                 heartbeat_s: float = 0.05, link_timeout_s: float = 0.5,
                 reconnect_min_s: float = 0.02, reconnect_max_s: float = 0.25,
                 handshake_timeout_s: float = 0.3, baudrate: int = 115200):
        if profile not in PROFILES:
            raise ValueError(f"profile '{profile}' is not one of {sorted(PROFILES)}")
        self._port_source = port  # a callable is asked again before every open (by-id lookups)
        self.port_name = port() if callable(port) else port
        self.profile = profile
        self.on_message = on_message
        self.on_event = on_event
        self.host_clock_ns = host_clock_ns
        self.heartbeat_s = heartbeat_s
        self.link_timeout_s = link_timeout_s
        self.reconnect_min_s = reconnect_min_s
        self.reconnect_max_s = reconnect_max_s
        self.handshake_timeout_s = handshake_timeout_s
        self.baudrate = baudrate
        self.state = "disconnected"
        self.device_info: dict[str, Any] = {}
        self.counters: Counter[str] = Counter()
        self.last_problem = ""
        self.clock = ClockMap()
        self._decoder = FrameDecoder()
        self._seq_in = SeqTracker()
        self._seq_out = 0
        self._port: serial.Serial | None = None
        self._write_lock = threading.Lock()
        self._last_tx_s = 0.0
        self._last_rx_s = 0.0
        self._handshake_sent_s = 0.0
        self._stop = threading.Event()
        self._jumped_offsets: list[int] = []  # consecutive implausible offsets, ns
        self._thread = self._new_thread()

    # --- public ----------------------------------------------------------------------------
    def _new_thread(self) -> threading.Thread:
        return threading.Thread(target=self._run, name=f"serial:{self.port_name}", daemon=True)

    def start(self) -> None:
        """Open the port and start the reader (again after a ``stop``: a lifecycle's configure)."""
        if self._thread.is_alive():
            return
        self._stop.clear()
        if self._thread.ident is not None:
            self._thread = self._new_thread()
        self._thread.start()

    @property
    def alive(self) -> bool:
        return self._thread.is_alive()

    def restart(self) -> None:
        """Start a new reader thread on a reopened port (the remedy for a dead one)."""
        if self._thread.is_alive() or self._stop.is_set():
            return
        self._close()
        self.counters["reader_restarts"] += 1
        self._thread = self._new_thread()
        self._thread.start()

    def stop(self, timeout_s: float = 1.0) -> None:
        """Stop the reader; the firmware's watchdog zeroes the outputs once HEARTBEATs stop."""
        self._stop.set()
        self._thread.join(timeout_s)
        self._close()

    def send(self, name: str, fields: dict[str, Any] | None = None) -> bool:
        """Frame and write one message; False (and counted) when the link is not up."""
        with self._write_lock:
            port = self._port
            if port is None or self.state not in ("connected", "handshake") and name != "hello":
                self.counters["tx_not_connected"] += 1
                return False
            frame = encode_frame(name, self._seq_out, fields)
            try:
                port.write(frame)
            except (serial.SerialException, OSError) as error:
                self.counters["tx_errors"] += 1
                self._problem("link", f"write failed: {error}")
                return False
            self._seq_out = (self._seq_out + 1) % 65536
            self._last_tx_s = time.monotonic()
            self.counters["tx_frames"] += 1
            return True

    @property
    def rx_counts(self) -> dict[str, int]:
        counts = {reason: 0 for reason in ("ok", *REJECT_REASONS)}
        counts.update(self._decoder.counters)
        counts.update(lost=self._seq_in.lost, duplicate=self._seq_in.duplicate,
                      stale=self._seq_in.stale)
        for key in ("length", "type", "unexpected_profile"):
            counts[key] = self.counters[key]
        return counts

    # --- the reader thread ---------------------------------------------------------------
    def _problem(self, kind: str, text: str) -> None:
        self.last_problem = text
        self.on_event(kind, text)

    def _open(self) -> bool:
        if callable(self._port_source):
            self.port_name = self._port_source()
        try:
            port = serial.Serial(self.port_name, self.baudrate, timeout=0.002, write_timeout=0.1,
                                 exclusive=True)
        except (serial.SerialException, OSError, ValueError) as error:
            self.counters["open_failures"] += 1
            if self.counters["open_failures"] == 1 or self.state != "disconnected":
                self._problem("link", f"cannot open {self.port_name}: {error}")
            return False
        self._decoder.reset()
        self._seq_in.reset()
        self.clock.reset()
        with self._write_lock:
            self._port = port
            self.state = "handshake"
        self.counters["connects"] += 1
        self._last_rx_s = time.monotonic()
        self._say_hello()
        return True

    def _say_hello(self) -> None:
        self._handshake_sent_s = time.monotonic()
        self.send("hello", {"protocol": PROTOCOL_VERSION})

    def _close(self) -> None:
        with self._write_lock:
            port, self._port = self._port, None
            if self.state != "incompatible":
                self.state = "disconnected"
        if port is not None:
            try:
                port.close()
            except (serial.SerialException, OSError):
                pass

    def _run(self) -> None:
        backoff = self.reconnect_min_s
        while not self._stop.is_set():
            if self._port is None:
                if self._open():
                    backoff = self.reconnect_min_s
                else:
                    self._stop.wait(backoff)
                    backoff = min(backoff * 2.0, self.reconnect_max_s)
                continue
            try:
                data = self._port.read(1)
                if data:
                    waiting = self._port.in_waiting
                    if waiting:
                        data += self._port.read(waiting)
            except (serial.SerialException, OSError, TypeError) as error:
                # TypeError: pyserial's read on a port closed under it.
                self.counters["disconnects"] += 1
                self._problem("link", f"{self.port_name} lost: {error}")
                self._close()
                continue
            now = time.monotonic()
            try:
                if data:
                    self._last_rx_s = now
                    self._receive(data, now)
                self._keep_alive(now)
            except Exception as error:  # noqa: BLE001 - nothing a frame does may end the reader
                self.counters["reader_errors"] += 1
                self._problem("link", f"reader: {type(error).__name__}: {error} (frame dropped)")

    def _keep_alive(self, now: float) -> None:
        if self.state == "handshake" and now - self._handshake_sent_s > self.handshake_timeout_s:
            self.counters["handshake_retries"] += 1
            self._say_hello()
        elif self.state == "connected" and now - self._last_tx_s >= self.heartbeat_s:
            self.send("heartbeat")
        if self._port is not None and now - self._last_rx_s > self.link_timeout_s:
            self.counters["rx_timeouts"] += 1
            self._problem("link",
                          f"nothing from {self.port_name} for {self.link_timeout_s:.2f} s: "
                          "reopening it")
            self._close()

    def _receive(self, data: bytes, read_monotonic_s: float) -> None:
        host_ns = self.host_clock_ns()
        for item in self._decoder.feed(data):
            if isinstance(item, Rejected):
                if item.reason == "version":
                    self._problem("protocol",
                                  f"a frame of protocol version {item.version} (this host speaks "
                                  f"{PROTOCOL_VERSION}) was dropped")
                continue
            self._frame(item, host_ns, read_monotonic_s)

    def _frame(self, frame: Frame, host_ns: int, read_monotonic_s: float) -> None:
        try:
            name, fields = frame.decode()
        except ProtocolError as error:
            self.counters["type" if "unknown type" in str(error) else "length"] += 1
            self._problem("protocol", f"dropped a frame: {error}")
            return
        if name == "hello_reply":
            self._seq_in.reset()
            self._seq_in.check(frame.seq)
            self._handshake(fields)
            return
        verdict = self._seq_in.check(frame.seq)
        if verdict in ("duplicate", "stale"):
            return
        if self.state != "connected":
            self.counters["before_handshake"] += 1
            return
        stamp_ns = None
        if "t_us" in fields:
            if not self._plausible_time(fields["t_us"], host_ns):
                return
            stamp_ns = self.clock.observe(fields["t_us"], host_ns)
        try:
            self.on_message(name, fields, Receipt(host_ns, read_monotonic_s, stamp_ns))
        # noqa: BLE001 - a publishing failure drops one frame, not the link
        except Exception as error:
            self.counters["callback_errors"] += 1
            self._problem("link",
                          f"handling a {name} frame failed: {type(error).__name__}: {error}")

    def _plausible_time(self, device_us: int, host_ns: int) -> bool:
        """
        Check a device time against the clock map.

        Device time consistent with the clock map, or confirmed by CLOCK_JUMP_CONFIRM frames in
        a row.
        """
        jump = self.clock.jump_ns(device_us, host_ns)
        if abs(jump) <= CLOCK_JUMP_S * 1e9:
            self._jumped_offsets.clear()
            return True
        offset = host_ns - device_us * 1000
        if self._jumped_offsets and abs(offset - self._jumped_offsets[-1]) > CLOCK_JUMP_S * 1e9:
            self._jumped_offsets.clear()  # not even consistent with the last odd one
        self._jumped_offsets.append(offset)
        if len(self._jumped_offsets) >= CLOCK_JUMP_CONFIRM:
            self._jumped_offsets.clear()
            self.clock.reset()
            self.counters["clock_resets"] += 1
            self._problem("protocol",
                          "the device's clock jumped and stayed: the time map starts again")
            return True
        self.counters["implausible_time"] += 1
        self._problem("protocol",
                      f"dropped a frame whose device time is {jump * 1e-9:+.3g} s off the others")
        return False

    def _handshake(self, fields: dict[str, Any]) -> None:
        self.device_info = dict(fields)
        wanted = PROFILES[self.profile]
        if fields["protocol"] != PROTOCOL_VERSION:
            self.state = "incompatible"
            self._problem("protocol",
                          f"the device speaks protocol {fields['protocol']}, this host "
                          f"{PROTOCOL_VERSION}: not driving it")
            return
        if fields["profile"] != wanted:
            self.state = "incompatible"
            self.counters["unexpected_profile"] += 1
            names = {v: k for k, v in PROFILES.items()}
            self._problem("protocol",
                          f"the device runs the {names.get(fields['profile'], fields['profile'])} "
                          f"profile, this driver was started for {self.profile}")
            return
        self.clock.reset()
        was = self.state
        self.state = "connected"
        self.on_event("connected",
                      f"{self.port_name}: firmware {fields['fw_major']}.{fields['fw_minor']}."
                      f"{fields['fw_patch']}, {self.profile}, {fields['sample_hz']} "
                      "Hz"
                      + ("" if was == "handshake" else f" (was {was})"))
