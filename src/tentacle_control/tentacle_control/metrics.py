"""
Tracking metrics of one experiment, computed from recorded time series.

Conventions (thesis §3.4.2): the error at a sample is measured minus the reference
held at that sample (the newest reference at or before it); a step settles when the
output enters the ±2 % band of the new setpoint and stays there until the next step
(or the end); overshoot is the excursion past the new setpoint in the step's
direction, in % of the step size.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from .tentacle_references import AXES, JOINT_LIMIT_DEG, TentacleReference

SETTLING_BAND = 0.02
SETTLING_BAND_DEG = 2.0  # the tentacle's: an axis has settled once it stays this close to its step


@dataclass(frozen=True)
class TrackingMetrics:
    rmse: float
    max_abs_error: float
    settling_time_s: list[float | None]
    overshoot_pct: list[float]
    duration_s: float
    peak_temperature_c: float | None
    overheat_events: int
    steady_state_error: list[float
                             # per step: mean |e| over its last 20 %
                             | None] = field(default_factory=list)
    # The same two errors after the run's lead (which brings the plant from cold to the first
    # level): what compares controllers on tracking rather than on warming up.
    rmse_after_lead: float | None = None
    max_abs_error_after_lead: float | None = None

    def to_json(self) -> dict:
        return asdict(self)


def held_reference(sample_t: np.ndarray, reference_t: np.ndarray,
                   reference: np.ndarray) -> np.ndarray:
    """Zero-order hold of the reference at each sample time (NaN before the first one)."""
    index = np.searchsorted(reference_t, sample_t, side="right") - 1
    held = np.where(index >= 0, reference[np.clip(index, 0, None)], np.nan)
    return held


def reference_steps(reference_t: np.ndarray, reference: np.ndarray,
                    tolerance: float = 1e-9) -> list[tuple[float, float, float]]:
    """(time, from, to) of every jump of a piecewise-constant reference."""
    if reference.size < 2:
        return []
    jumps = np.flatnonzero(np.abs(np.diff(reference)) > tolerance) + 1
    # A sampled sine changes every sample: it has no steps.
    if reference.size >= 20 and jumps.size > 0.2 * reference.size:
        return []
    return [(float(reference_t[k]), float(reference[k - 1]), float(reference[k])) for k in jumps]


def time_to_stay_inside(t: np.ndarray, outside: np.ndarray, t_start: float) -> float | None:
    """
    Return the time from ``t_start`` until the samples stay inside the band for good.

    Time from ``t_start`` until the samples stay inside the band for good (the first sample
    after the last one ``outside``); 0 if none is outside, None if the last one still is.
    """
    if outside[-1]:
        return None
    if not outside.any():
        return 0.0
    return float(t[int(np.flatnonzero(outside)[-1]) + 1] - t_start)


def recovery_metrics(sample_t: np.ndarray, measured: np.ndarray, reference: np.ndarray,
                     event_times: list[float], band: float = SETTLING_BAND) -> list[dict]:
    """
    Measure the recovery from each disturbance at ``event_times``.

    For each disturbance at ``event_times`` (a load step while holding a reference): the
    largest |error| until the next event, and the time until the strain is back within
    ``band`` x reference for good (None if it never is).
    """
    t = np.asarray(sample_t, dtype=float)
    error = np.asarray(measured, dtype=float) - np.asarray(reference, dtype=float)
    out = []
    for k, t_event in enumerate(event_times):
        t_end = event_times[k + 1] if k + 1 < len(event_times) else math.inf
        window = (t >= t_event) & (t < t_end)
        if not window.any():
            out.append({"time_s": t_event, "peak_error": None, "recovery_s": None})
            continue
        tw, ew = t[window], error[window]
        outside = np.abs(ew) > band * np.abs(np.asarray(reference, dtype=float)[window])
        recovery = time_to_stay_inside(tw, outside, t_event)
        out.append({"time_s": float(t_event), "peak_error": float(np.max(np.abs(ew))),
                    "recovery_s": recovery})
    return out


def count_excursions(values: np.ndarray, threshold: float) -> int:
    """Count the separate intervals in which ``values`` reach ``threshold``."""
    above = np.asarray(values) >= threshold
    if above.size == 0:
        return 0
    return int(above[0]) + int(np.count_nonzero(above[1:] & ~above[:-1]))


def cooling_limited_split(sample_t: np.ndarray, measured: np.ndarray, reference_t: np.ndarray,
                          reference: np.ndarray, duty_t: np.ndarray, duty: np.ndarray,
                          t_from: float = -math.inf) -> dict[str, float] | None:
    """
    Split the RMSE into its cooling-limited part and the rest.

    Split the RMSE from ``t_from`` on into the part accrued while the plant was already
    cooling as fast as it can (applied duty 0 and the strain still above the reference: no
    controller could have done better at that moment) and the rest, each as sqrt(sum e² / N)
    over all N samples, so that rmse² = cooling_limited² + rest². ``share`` is the fraction of
    samples in the cooling-limited set. None without samples.
    """
    t = np.asarray(sample_t, dtype=float)
    held = held_reference(t, np.asarray(reference_t, float), np.asarray(reference, float))
    applied = held_reference(t, np.asarray(duty_t, float), np.asarray(duty, float))
    keep = (t >= t_from) & np.isfinite(held) & np.isfinite(applied) & np.isfinite(measured)
    if not keep.any():
        return None
    error = np.asarray(measured, float)[keep] - held[keep]
    limited = (applied[keep] <= 0.0) & (error > 0.0)
    n = error.size
    return {"rmse": float(np.sqrt(np.mean(error**2))),
            "cooling_limited": float(np.sqrt(np.sum(error[limited]**2) / n)),
            "rest": float(np.sqrt(np.sum(error[~limited]**2) / n)),
            "share": float(np.mean(limited))}


def direction_split(sample_t: np.ndarray, measured: np.ndarray, reference_t: np.ndarray,
                    reference: np.ndarray, t_from: float = -math.inf) -> dict[str, float] | None:
    """
    Return the RMS error while the reference falls and while it rises, from ``t_from`` on.

    Each is sqrt(mean e²) over its own samples (the reference's slope on the samples' times;
    samples where it holds still count in neither), and ``ratio`` is falling / rising: on a
    sine it says how much worse the loop tracks by cooling than by heating (thesis fig. 3.11a).
    None unless both directions have samples.
    """
    t = np.asarray(sample_t, dtype=float)
    held = held_reference(t, np.asarray(reference_t, float), np.asarray(reference, float))
    keep = (t >= t_from) & np.isfinite(held) & np.isfinite(measured)
    if np.count_nonzero(keep) < 3:
        return None
    slope = np.gradient(held[keep], t[keep])
    error = np.asarray(measured, float)[keep] - held[keep]
    falling, rising = slope < 0.0, slope > 0.0
    if not falling.any() or not rising.any():
        return None
    fall = float(np.sqrt(np.mean(error[falling] ** 2)))
    rise = float(np.sqrt(np.mean(error[rising] ** 2)))
    return {"falling": fall, "rising": rise, "ratio": fall / rise if rise > 0.0 else math.inf}


def tracking_metrics(sample_t: np.ndarray, measured: np.ndarray, reference_t: np.ndarray,
                     reference: np.ndarray, *, temperature_t: np.ndarray | None = None,
                     temperature_c: np.ndarray | None = None,
                     overheat_c: float = 80.0, band: float = SETTLING_BAND,
                     lead_end: float | None = None) -> TrackingMetrics:
    """
    All metrics of one run; times in s (any common origin), arrays sorted by time.

    rmse and max_abs_error count every sample after the first reference; the ``_after_lead``
    pair only those from ``lead_end`` on (None without one).
    """
    sample_t = np.asarray(sample_t, dtype=float)
    measured = np.asarray(measured, dtype=float)
    reference_t = np.asarray(reference_t, dtype=float)
    reference = np.asarray(reference, dtype=float)
    if sample_t.size == 0 or reference_t.size == 0:
        raise ValueError("tracking_metrics: no samples or no reference")
    held = held_reference(sample_t, reference_t, reference)
    valid = np.isfinite(held) & np.isfinite(measured)
    if not valid.any():
        raise ValueError("tracking_metrics: no sample lies after the first reference")
    error = measured[valid] - held[valid]
    t = sample_t[valid]
    y = measured[valid]
    settling: list[float | None] = []
    overshoot: list[float] = []
    steady: list[float | None] = []
    steps = reference_steps(reference_t, reference)
    for k, (t_step, before, after) in enumerate(steps):
        t_end = steps[k + 1][0] if k + 1 < len(steps) else math.inf
        window = (t >= t_step) & (t < t_end)
        if not window.any():
            settling.append(None)
            overshoot.append(0.0)
            steady.append(None)
            continue
        tw, yw = t[window], y[window]
        tail = tw >= tw[0] + 0.8 * (tw[-1] - tw[0])
        steady.append(float(np.mean(np.abs(yw[tail] - after))))
        settling.append(time_to_stay_inside(tw, np.abs(yw - after) > band * abs(after), t_step))
        size = after - before
        excursion = (np.max(yw) - after) if size > 0 else (after - np.min(yw))
        overshoot.append(float(max(0.0, excursion) / abs(size) * 100.0) if size != 0 else 0.0)
    peak = None
    events = 0
    if temperature_c is not None and np.asarray(temperature_c).size:
        temperature_c = np.asarray(temperature_c, dtype=float)
        peak = float(np.nanmax(temperature_c))
        events = count_excursions(temperature_c, overheat_c)
    after = error[t >= lead_end] if lead_end is not None else np.array([])
    return TrackingMetrics(
        rmse=float(np.sqrt(np.mean(error**2))),
        max_abs_error=float(np.max(np.abs(error))),
        settling_time_s=settling,
        overshoot_pct=overshoot,
        duration_s=float(sample_t[-1] - sample_t[0]),
        peak_temperature_c=peak,
        overheat_events=events,
        steady_state_error=steady,
        rmse_after_lead=float(np.sqrt(np.mean(after**2))) if after.size else None,
        max_abs_error_after_lead=float(np.max(np.abs(after))) if after.size else None,
    )


def stop_to_stop_swings(angles_deg: np.ndarray, near_deg: float = 2.0) -> int:
    """Count an axis's swings from one stop to the other (within ``near_deg`` of the limit)."""
    side = np.where(angles_deg > JOINT_LIMIT_DEG - near_deg, 1,
                    np.where(angles_deg < near_deg - JOINT_LIMIT_DEG, -1, 0))
    visits = side[side != 0]
    return int(np.count_nonzero(np.diff(visits) != 0))


def tentacle_metrics(series: dict, reference: TentacleReference) -> dict:
    """
    Compute a tentacle run's metrics.json.

    A tentacle run's metrics.json: per axis rmse/max error, settling (within
    ``SETTLING_BAND_DEG``) and overshoot per step (deg, s), from the end of the lead; the driver's
    loop latency and limit events from its diagnostics. ``series``: the run's aligned series
    (t, angles per axis, each axis's status, the driver's last diagnostics, the command
    senders).
    """
    t0 = min(float(series["status"][a]["t"][0]) for a in AXES if len(series["status"][a]["t"]))
    start = t0 + reference.lead_s
    t = series["t"]
    axes = {}
    for k, axis in enumerate(AXES):
        st = series["status"][axis]
        held = held_reference(t, st["t"], st["reference"])
        window = (t >= start) & np.isfinite(held)
        error_deg = np.degrees(held[window] - series["angles"][window, k])
        entry = {"rmse_deg": float(np.sqrt(np.mean(error_deg**2))) if error_deg.size else math.nan,
                 "max_abs_error_deg": float(np.max(np.abs(error_deg))) if error_deg.size
                 else math.nan,
                 "start_swings": stop_to_stop_swings(np.degrees(series["angles"][t < start, k])),
                 "settling_time_s": [], "overshoot_deg": []}
        levels = reference.levels_rad
        for j, t_step in enumerate(reference.step_times_s):
            before, after = levels[j], levels[j + 1]
            first_k = k % 2 == (0 if reference.group == "x" else 1)
            if not first_k:
                break  # this axis holds 0 through the steps
            t_abs = t0 + t_step
            t_end = t_abs + reference.hold_s
            seg = (t >= t_abs) & (t < t_end)
            angle = np.degrees(series["angles"][seg, k])
            target = math.degrees(after)
            outside = np.abs(angle - target) > SETTLING_BAND_DEG
            if not angle.size:
                continue
            last_out = np.nonzero(outside)[0]
            settled = None if outside[-1] else float((t[seg][last_out[-1] + 1] - t_abs)
                                                     if last_out.size else 0.0)
            direction = 1.0 if after > before else -1.0
            overshoot = max(0.0, float(np.max(direction * (angle - target))))
            entry["settling_time_s"].append(settled)
            entry["overshoot_deg"].append(round(overshoot, 3))
        axes[axis] = entry
    d = series["diagnostics"]

    def number(key: str) -> float:
        try:
            return float(d[key])
        except (KeyError, ValueError):
            return math.nan
    # The nodes that really commanded, not the axes asked for.
    return {"axes": axes, "controller_nodes": len(series["senders"]),
            "latency_ms": {"p50": number("loop_latency_ms_p50"),
                           "p99": number("loop_latency_ms_p99")},
            "overheat_events": int(number("overheat_events")) if d else None,
            "mosfet_limit_events": int(number("mosfet_limit_events")) if d else None,
            "max_wire_temperature_c": number("max_wire_temperature_c"),
            "max_mosfet_temperature_c": number("max_mosfet_temperature_c"),
            "mean_rmse_deg_x1y1x2y2": float(np.mean([axes[a]["rmse_deg"] for a in AXES[:4]])),
            "scored_from_s": reference.lead_s}
