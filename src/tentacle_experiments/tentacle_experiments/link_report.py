"""
What the network between the driver's host and the workstation did to a run, from the bags.

A two-host run records twice: on the bench host (``bag_bench``: the samples as the driver
sent them, the commands as they reached it, the duty it applied) and on the workstation
(``bag``: everything, as the controllers saw it). Comparing the two by stamp gives the
messages lost on the link; the bench host's log times (its own clock) give the times that
matter for safety, where the heater is. The driver's loop latency (its sample's publish to
the first command answering it, on its own steady clock) comes from its /diagnostics.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tentacle_bag import Series, read_bag

DRIVER_STATUS_PREFIXES = ("mock_driver", "serial_driver")
GAP_STATUS_NAME = "recorder: gaps"  # the recorder's gap marks (recorder.py)


def _keys(stamps_s: np.ndarray) -> np.ndarray:
    """Stamps as exact integer keys (0.1 ms: samples are 10 ms apart or more)."""
    return np.round(np.asarray(stamps_s) * 1e4).astype(np.int64)


def _missing(sent: np.ndarray, received: np.ndarray,
             excluded: tuple[float, float] | None = None) -> int:
    """
    Return the stamps of ``sent`` that ``received`` lacks.

    Stamps of ``sent`` that ``received`` lacks, within the span both recorded and outside
    ``excluded`` (s).
    """
    sent_keys, received_keys = _keys(sent), _keys(received)
    if sent_keys.size == 0 or received_keys.size == 0:
        return int(sent_keys.size)
    low, high = max(sent_keys.min(), received_keys.min()), min(sent_keys.max(),
                                                               received_keys.max())
    inside = (sent_keys >= low) & (sent_keys <= high)
    if excluded is not None:
        skip_low, skip_high = _keys(np.array(excluded))
        inside &= (sent_keys < skip_low) | (sent_keys > skip_high)
    return int(np.count_nonzero(~np.isin(sent_keys[inside], received_keys)))


def driver_values(series: dict[str, Series]) -> dict[str, str]:
    """Return the key/values of the driver's last /diagnostics status in a bag ({} without)."""
    diagnostics = series.get("/diagnostics")
    for message in reversed(diagnostics.messages if diagnostics else []):
        for status in message.status:
            if status.name.startswith(DRIVER_STATUS_PREFIXES):
                return {kv.key: kv.value for kv in status.values}
    return {}


def loop_latency(series: dict[str, Series]) -> dict[str, float | int | None]:
    """Return the driver's whole-run loop latency (p50 / p99 ms, samples) from its diagnostics."""
    values = driver_values(series)
    if "loop_latency_ms_p99" not in values:
        return {"p50_ms": None, "p99_ms": None, "samples": 0}
    return {"p50_ms": float(values["loop_latency_ms_p50"]),
            "p99_ms": float(values["loop_latency_ms_p99"]),
            "samples": int(values["loop_latency_samples"])}


def gap_marks(series: dict[str, Series]) -> list[dict[str, float | str]]:
    """Return the recorder's gap marks in a bag: topic, last stamp before, first after, length."""
    marks = []
    diagnostics = series.get("/diagnostics")
    for message in diagnostics.messages if diagnostics else []:
        for status in message.status:
            if status.name == GAP_STATUS_NAME:
                values = {kv.key: kv.value for kv in status.values}
                marks.append({"topic": values["topic"],
                              "last_stamp_s": float(values["last_stamp_s"]),
                              "resumed_stamp_s": float(values["resumed_stamp_s"]),
                              "gap_s": float(values["gap_s"])})
    return marks


def link_metrics(bench_bag: Path, workstation_bag: Path,
                 outage_s: tuple[float, float] | None = None) -> dict:
    """
    Count the messages lost between the hosts, with the driver's loop latency.

    Messages lost between the hosts (by stamp, where both recorded; stamps in ``outage_s``, a
    deliberate outage with a second's margin either side, are left out) and the driver's loop
    latency.
    """
    bench = read_bag(bench_bag, ["/bench/strain", "/duty_cycle", "/diagnostics"],
                     required=["/bench/strain"])
    workstation = read_bag(workstation_bag, ["/bench/strain", "/duty_cycle"],
                           required=["/bench/strain"])
    excluded = None if outage_s is None else (outage_s[0] - 1.0, outage_s[1] + 1.0)
    sent_commands = workstation["/duty_cycle"].stamp_s if "/duty_cycle" in workstation \
        else np.array([])
    received_commands = bench["/duty_cycle"].stamp_s if "/duty_cycle" in bench else np.array([])
    return {"samples_sent": int(bench["/bench/strain"].stamp_s.size),
            "samples_lost": _missing(bench["/bench/strain"].stamp_s,
                                     workstation["/bench/strain"].stamp_s, excluded),
            "commands_sent": int(sent_commands.size),
            "commands_lost": _missing(sent_commands, received_commands, excluded),
            "loop_latency": loop_latency(bench)}


# The bench host's recorder takes a command a little after the driver does: a command that the
# recorder saw just past the timeout may have been fresh at the driver, and applied rightly.
# Two sample periods apart, the two observers agree.
RECEIPT_MARGIN_S = 0.05


def outage_metrics(bench_bag: Path, workstation_bag: Path, down_ns: int, up_ns: int,
                   timeout_s: float) -> dict:
    """
    Report what the driver did while the link was down and after.

    What the driver did while the link was down (``down_ns`` .. ``up_ns``, system clock) and
    after.

    ``time_to_safe_ms``: from the link going down to the heater going off for good, i.e. the
    start of the first all-zero applied duty after which every sample until the link returned
    was zero too (None if the heater stayed on). The mock driver's applied duty in a sample is
    the duty of the sample period that ends with it, so the heater went off one period before
    that report was published;
    ``safe_after_last_command_ms``: the same moment from the last command that reached the bench
    host before the outage, which is where the driver's command timeout counts from;
    ``late_commands``: commands that reached the bench host more than ``timeout_s`` (plus
    RECEIPT_MARGIN_S) after the sample they answer (reliable DDS redelivers what was in flight),
    and ``stale_refused``, the driver's count of the commands it refused as stale;
    ``heater_on_from_late``: applied duty above zero, after the link returned, in a sample no fresh
    (not late) command could have reached yet (must be False);
    ``resumed_after_s``: from the link's return to the first fresh command at the driver.
    """
    bench = read_bag(bench_bag, ["/duty_cycle", "/duty_cycle/applied", "/diagnostics"],
                     required=["/duty_cycle/applied"])
    workstation = read_bag(workstation_bag, ["/diagnostics"])
    t_down, t_up = down_ns * 1e-9, up_ns * 1e-9
    applied = bench["/duty_cycle/applied"]
    period_s = float(np.median(np.diff(applied.stamp_s))) if len(applied.messages) > 1 else 0.0
    log = applied.log_time_s
    peak = np.array([max(m.duty, default=0.0) for m in applied.messages])
    during = (log >= t_down) & (log < t_up)
    on_before = bool(np.any(peak[(log < t_down) & (log >= t_down - 1.0)] > 0.0))
    commands = bench.get("/duty_cycle")
    command_log = commands.log_time_s if commands else np.array([])
    before_down = command_log[command_log < t_down]
    last_command_s = float(before_down[-1]) if before_down.size else None
    time_to_safe_ms = safe_after_last_command_ms = None
    if during.any():
        indices = np.flatnonzero(during)
        still_on = indices[peak[indices] > 0.0]
        first_safe = indices[0] if still_on.size == 0 else still_on[-1] + 1
        if first_safe <= indices[-1]:
            off_s = log[first_safe] - period_s
            time_to_safe_ms = round(float(off_s - t_down) * 1e3, 1)
            if last_command_s is not None:
                safe_after_last_command_ms = round(float(off_s - last_command_s) * 1e3, 1)
    age = command_log - (commands.stamp_s if commands else np.array([]))
    after = command_log >= t_down
    late = after & (age > timeout_s + RECEIPT_MARGIN_S)
    fresh_after_up = np.flatnonzero((command_log >= t_up) & ~late)
    first_fresh_s = command_log[fresh_after_up[0]] if fresh_after_up.size else None
    # A command answering the sample stamped S acts from the period after S on, so a heater on in
    # a sample stamped S or earlier was not this command's doing. Stamps, not the recorder's log
    # times: a busy recorder may take a queued command after the applied report it caused.
    first_fresh_stamp_s = commands.stamp_s[fresh_after_up[0]] if fresh_after_up.size else np.inf
    before_fresh = (log >= t_up) & (applied.stamp_s <= first_fresh_stamp_s)
    values = driver_values(bench)
    return {"length_s": round(t_up - t_down, 3), "heater_on_at_outage": on_before,
            "time_to_safe_ms": time_to_safe_ms,
            "safe_after_last_command_ms": safe_after_last_command_ms,
            "peak_duty_during": float(peak[during].max()) if during.any() else None,
            "late_commands": int(np.count_nonzero(late)),
            "late_command_age_max_s": round(float(age[late].max()), 3) if late.any() else None,
            "stale_refused": int(values.get("stale", 0)),
            "heater_on_from_late": bool(np.any(peak[before_fresh] > 0.0)),
            "resumed_after_s": None if first_fresh_s is None else round(first_fresh_s - t_up, 3),
            "gap_marks": gap_marks(workstation)}
