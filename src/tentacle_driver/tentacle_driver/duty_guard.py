"""
Per-channel duty safety shared by every driver: clamp, command timeout, overheat cut.

An overheat cut latches, as the firmware's does: re-commanding never reheats; only
``reset_overheat`` (the drivers' ``~/reset_overheat`` service) releases it, and only once the
reading is below the release temperature.

No ROS here: the driver nodes feed it commands and times and apply what ``applied(now)``
returns. ``now`` must come from a clock that never jumps: the serial driver's monotonic
clock, the mock driver's plant time. A ROS clock can step (a -1 h correction kept a duty on
for the hour) or stop (use_sim_time without /clock), and a safety timeout must do neither.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

# A latched overheat cut is released only this far below it: the firmware's OVERHEAT_RELEASE_CC.
OVERHEAT_RELEASE_K = 5.0


@dataclass
class GuardCounters:
    commands: int = 0
    clamped: int = 0
    rejected: int = 0
    conflicts: int = 0
    stale: int = 0
    unowned: int = 0
    timeouts: int = 0
    overheat_cuts: int = 0
    overheat_resets: int = 0


@dataclass
class DutyGuard:
    """Newest duty per channel, clamped to ``duty_max[ch]``, zeroed when stale or hot."""

    duty_max: dict[int, float]
    timeout_s: float
    overheat_c: float
    overheat_release_c: float
    require_owner: bool = True  # only a named owner, trusted by the middleware, may raise a duty
    # channel -> the node names that may raise it ("*": any named sender); a channel without an
    # entry: any named sender
    owners: dict[int, frozenset[str]] = field(default_factory=dict)
    counters: GuardCounters = field(default_factory=GuardCounters)

    def __post_init__(self) -> None:
        for channel, limit in self.duty_max.items():
            if not 0.0 <= limit <= 1.0:
                raise ValueError(f"duty_max for channel {channel} must lie in 0..1, got {limit}")
        if not self.timeout_s > 0.0:
            raise ValueError(f"command timeout must be > 0 s, got {self.timeout_s}")
        if not self.overheat_release_c < self.overheat_c:
            raise ValueError("overheat release temperature must be below the cut temperature")
        self._duty = {ch: 0.0 for ch in self.duty_max}
        self._stamp = {ch: -math.inf for ch in self.duty_max}
        self._timed_out = {ch: True for ch in self.duty_max}
        self._owner = {ch: "" for ch in self.duty_max}
        self.overheated = False
        self.last_problem = ""
        self.last_temperature_c = math.nan
        self._firmware_cut = False
        # why every channel is held at 0 (a second driver on the bench), "" when not
        self.held = ""

    def command(self, channels: list[int], duties: list[float], now_s: float, owner: str = "",
                sample_age_s: float | None = None, trusted: bool = True) -> list[str]:
        """
        Take one command message; returns the problems found (empty when clean).

        A duty that lowers a channel (below what it gets now) is taken from anyone: any node may
        turn a heater down, none but an owner can turn it up or keep it on. Lowering does not
        refresh the channel's timeout unless the channel's own owner sent it, so a stranger
        repeating a duty just under the owner's cannot hold the heater on after the owner stopped.

        Raising needs, while ``require_owner``: a sender (``owner``, a DutyCycle's ``sender``,
        compared by its last name component) among the channel's configured ``owners`` (no
        entry, or ``*``: any named sender), and ``trusted``: the driver's view of the middleware
        (``command_owners``: no node outside the owners publishes the command topic, and the
        sender's node does), so a copied name alone claims nothing. While one owner's command
        on a channel is fresh, another owner's raise is refused: two controllers never fight
        over one spring.

        ``sample_age_s``: how old the sample the command answers (its header.stamp) is now,
        measured on the driver's own clock, which stamped it; None for an unstamped command.
        A command answering a sample older than the timeout is refused whole: it was computed
        from a state that no longer holds, e.g. one that reliable DDS delivers late after a
        network outage.
        """
        problems: list[str] = []
        if len(channels) != len(duties):
            self.counters.rejected += 1
            problems.append(f"{len(channels)} channels but {len(duties)} duties: command rejected")
            self.last_problem = problems[-1]
            return problems
        if sample_age_s is not None and sample_age_s > self.timeout_s:
            self.counters.stale += 1
            problems.append(f"command answers a sample {sample_age_s:.2f} s old (timeout "
                            f"{self.timeout_s:.2f} s): refused as stale")
            self.last_problem = problems[-1]
            return problems
        self.counters.commands += 1
        name = owner.rsplit("/", 1)[-1]
        for channel, duty in zip(channels, duties):
            if channel not in self.duty_max:
                self.counters.rejected += 1
                problems.append(f"channel {channel} does not exist (have {sorted(self.duty_max)})")
                continue
            if not math.isfinite(duty):
                self.counters.rejected += 1
                problems.append(f"channel {channel}: non-finite duty {duty} rejected")
                continue
            limit = self.duty_max[channel]
            clamped = min(max(duty, 0.0), limit)
            if clamped != duty:
                self.counters.clamped += 1
                problems.append(f"channel {channel}: duty {duty:.3f} clamped to {clamped:.3f}")
            holder = self._owner[channel]
            fresh = not self._timed_out[channel] and now_s - self._stamp[channel] <= self.timeout_s
            if clamped <= (self._duty[channel] if fresh else 0.0):  # lowering: anyone
                self._duty[channel] = clamped
                if owner and owner == holder:
                    self._stamp[channel] = now_s
                continue
            allowed = self.owners.get(channel, frozenset({"*"}))
            if self.require_owner and (not owner or ("*" not in allowed and name not in allowed)
                                       or not trusted):
                self.counters.unowned += 1
                if not owner:
                    why = "a raise must name its sender (DutyCycle.sender)"
                elif "*" not in allowed and name not in allowed:
                    why = f"only {', '.join(sorted(allowed))} may raise it"
                else:
                    why = "a node outside the channels' owners publishes the command topic"
                problems.append(f"channel {channel}: raise to {clamped:.3f} from '{owner}' "
                                f"refused: {why}")
                continue
            if owner and holder and holder != owner and fresh:
                self.counters.conflicts += 1
                problems.append(f"channel {channel} is driven by '{holder}': command from "
                                f"'{owner}' refused")
                continue
            if owner:
                self._owner[channel] = owner
            self._duty[channel] = clamped
            self._stamp[channel] = now_s
            self._timed_out[channel] = False
        if problems:
            self.last_problem = problems[-1]
        return problems

    def observe_temperature(self, temperature_c: float) -> None:
        """Latch the overheat cut at ``overheat_c``; it holds until ``reset_overheat``."""
        self.last_temperature_c = temperature_c
        if not self.overheated and temperature_c >= self.overheat_c:
            self._latch(f"overheat: {temperature_c:.1f} degC >= {self.overheat_c:.1f} degC, "
                        "heaters off until "
                        "reset_overheat")

    def observe_firmware_cut(self, cut: bool) -> None:
        """
        Latch this cut on the firmware's overheat state bit's rising edge.

        The firmware's overheat state bit: its rising edge latches this cut too, so the driver
        holds every heater at 0 and says so whoever the firmware's cut came from.
        """
        if cut and not self._firmware_cut and not self.overheated:
            self._latch("firmware overheat cut: heaters off until reset_overheat")
        self._firmware_cut = cut

    def _latch(self, problem: str) -> None:
        self.overheated = True
        self.counters.overheat_cuts += 1
        self.last_problem = problem

    def reset_overheat(self) -> tuple[bool, str]:
        """
        Release a latched overheat cut if the last reading is below ``overheat_release_c``.

        Release a latched overheat cut if the last reading is below ``overheat_release_c``;
        (released or nothing latched, what happened).
        """
        if not self.overheated:
            return True, "no overheat cut latched"
        reading = self.last_temperature_c
        if not reading < self.overheat_release_c:
            return False, (f"still {reading:.1f} degC: the cut holds until the reading is below "
                           f"{self.overheat_release_c:.1f} degC")
        self.overheated = False
        self.counters.overheat_resets += 1
        self.last_problem = ""
        return True, f"overheat cut released at {reading:.1f} degC"

    def hold(self, reason: str) -> None:
        """Hold every channel at 0 until ``release_hold``, whatever is commanded."""
        self.held = reason
        self.last_problem = reason

    def release_hold(self) -> None:
        self.held = ""
        self.last_problem = ""

    def applied(self, now_s: float) -> dict[int, float]:
        """Duty each channel gets now (0 when stale, overheated or held)."""
        out: dict[int, float] = {}
        for channel, duty in self._duty.items():
            if now_s - self._stamp[channel] > self.timeout_s:
                if not self._timed_out[channel]:
                    self._timed_out[channel] = True
                    self.counters.timeouts += 1
                    self.last_problem = (f"channel {channel}: no command for {self.timeout_s:.2f} "
                                         "s, duty 0")
                duty = 0.0
            out[channel] = 0.0 if self.overheated or self.held else duty
        return out
