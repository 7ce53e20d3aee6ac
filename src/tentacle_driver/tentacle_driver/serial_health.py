"""
serial_driver's /diagnostics.

One level and message from every state it can be in, and every counter of the link, the
firmware and the duty guard.

The first state that applies names the status: a second driver holding the bench, the lifecycle
(unconfigured, inactive), the link, silent samples, an overheat, a lost thermocouple, then
warnings (watchdog, clamped, refused commands).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from diagnostic_msgs.msg import DiagnosticStatus

from .protocol import STATE_BITS

if TYPE_CHECKING:
    from .serial_driver import SerialDriver


def latency_ms(driver: SerialDriver) -> dict[str, float]:
    """Read -> published, the whole run (percentiles and the worst)."""
    if not driver.latency.samples:
        return {}
    p50, p99 = driver.latency.percentiles_ms(50, 99)
    return {"driver_latency_ms_p50": round(p50, 4), "driver_latency_ms_p99": round(p99, 4),
            "driver_latency_ms_max": round(driver.latency.max_s * 1e3, 4)}


def _level_and_message(driver: SerialDriver, firmware_state: list[str]) -> tuple[int, str]:
    link, guard = driver.link, driver.guard
    c = guard.counters
    silent_s = driver.samples_silent_s()
    if guard.held:
        return DiagnosticStatus.ERROR, guard.held
    if driver.configure_problem and not driver.active:
        return DiagnosticStatus.ERROR, f"unconfigured: {driver.configure_problem}"
    if not driver.active:
        step = "activate" if driver.lifecycle_state == "inactive" else "configure"
        return (DiagnosticStatus.WARN, f"{driver.lifecycle_state}: every output 0 (ros2 "
                f"lifecycle set {driver.get_fully_qualified_name()} {step})")
    if link.state != "connected":
        level = DiagnosticStatus.WARN if link.state == "handshake" else DiagnosticStatus.ERROR
        return level, f"{link.state}: {link.last_problem}" if link.last_problem else link.state
    if silent_s > driver.samples_timeout_s:
        return DiagnosticStatus.ERROR, f"no sample for {silent_s:.1f} s: every duty held at 0"
    if guard.overheated or "overheat" in firmware_state:
        return DiagnosticStatus.ERROR, guard.last_problem or "firmware overheat cut"
    if "thermocouple" in firmware_state:
        return (DiagnosticStatus.ERROR,
                "thermocouple lost (or not read yet): the firmware holds every output at 0")
    if driver.odrive not in ("-", "armed"):
        return DiagnosticStatus.WARN, f"ODrive {driver.odrive}: the load torque is off"
    if "watchdog" in firmware_state or c.clamped or c.rejected or c.stale or c.unowned \
            or c.timeouts:
        return DiagnosticStatus.WARN, guard.last_problem or "firmware watchdog tripped"
    return DiagnosticStatus.OK, "connected"


def driver_status(driver: SerialDriver) -> tuple[int, str, dict[str, Any]]:
    """Return the level, message and key/values of one /diagnostics status."""
    link = driver.link
    state_bits = driver.firmware_status.get("state", 0)
    firmware_state = [name for name, bit in STATE_BITS.items() if state_bits & bit]
    level, message = _level_and_message(driver, firmware_state)
    c = driver.guard.counters
    values: dict[str, Any] = {"lifecycle_state": driver.lifecycle_state,
                              "link_state": link.state, "port": link.port_name,
                              "samples": driver.samples,
                              "samples_silent_s": round(driver.samples_silent_s(), 3),
                              "reader_alive": link.alive,
                              "reader_restarts": driver.reader_restarts,
                              "firmware_flags": ",".join(firmware_state) or "-",
                              "command_strangers":
                                  ",".join(driver.command_publishers.strangers) or "-"}
    values.update({f"device_{k}": v for k, v in link.device_info.items()})
    values.update({f"rx_{k}": v for k, v in link.rx_counts.items()})
    values.update({f"link_{k}": v for k, v in link.counters.items()})
    values.update({f"firmware_{k}": v for k, v in driver.firmware_status.items() if k != "t_us"})
    values.update({f"firmware_event_{k}": v for k, v in driver.firmware_events.items()})
    values.update(commands=c.commands, clamped=c.clamped, rejected=c.rejected, stale=c.stale,
                  unowned=c.unowned, conflicts=c.conflicts, timeouts=c.timeouts,
                  overheat_cuts=c.overheat_cuts, clock_offset_ns=link.clock.offset_ns)
    if driver.profile == "bench":
        values.update(load_refused=driver.load.refused, odrive=driver.odrive)
    values.update(latency_ms(driver))
    return level, message, values
