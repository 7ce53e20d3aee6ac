"""
A bench run: what it is, and what its bag says.

A bench run: what it is (``BenchRun``), and what its bag says — the series, the metrics
(tracking, the wire's peaks, the physical bounds of each step, load-step recoveries) and the
fig. 3.10 plot. Both runners, through the graph and in process, end here.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tentacle_bag import first_duty, read_bag, run_finished
from tentacle_control.metrics import (SETTLING_BAND, cooling_limited_split, direction_split,
                                      held_reference, recovery_metrics,
                                      reference_steps, tracking_metrics)
from tentacle_control.references import Reference, parse_reference
from tentacle_model import topics
from tentacle_model.bench import BenchPlant, load_bench_params

from .link_report import driver_values, loop_latency

REQUIRED_TOPICS = ["/bench/strain", "/bench/temperature", "/bench/strain_reference", "/duty_cycle"]
STATUS_TOPIC = topics.BENCH_CONTROLLER_STATUS
OPTIONAL_TOPICS = ["/duty_cycle/applied", STATUS_TOPIC, topics.BENCH_STRAIN_SELF_SENSED]


@dataclass(frozen=True)
class BenchRun:
    name: str
    reference: Reference
    controller: str = "pid"
    load_n: float = 2.5
    ambient_c: float | None = None
    rate_factor: float = 20.0
    plant_params: Path | None = None
    overheat_c: float = 80.0
    model_file: Path | None = None
    lockstep_wait_s: float = 0.05  # 0: free-running (see mock_driver's lockstep_wait_s)
    # Disturbance: the load in N over the run (``levels:2.5:3.0:2.5``, same lead as the
    # reference, the rest split evenly), applied through the ODrive torque path.
    load_profile: str | None = None
    # mock: mock_driver (the plant inside the driver); serial: serial_driver, in real time only,
    # on ``port`` (the Teensy) or, without one, over a virtual_device (the firmware core on a pty
    # with the same plant behind it).
    driver: str = "mock"
    port: str | None = None
    # The controller's thermal observer (and serial_driver's firmware cut): identify-thermal's
    # file, 'virtual' for the shipped one ('' = the shipped one on the virtual plant only).
    thermal_model_file: str = ""
    # Close the loop on self_sensing_estimator's strain from the heater's resistance with this
    # model (identify-self-sensing); the encoder then only scores. None: on the encoder.
    self_sensing_model: Path | None = None

    def load_reference(self) -> Reference | None:
        if self.load_profile is None:
            return None
        levels = parse_reference(self.load_profile).levels
        lead = self.reference.lead_s
        hold = (self.reference.duration_s - lead) / max(len(levels) - 1, 1)
        return parse_reference(self.load_profile, lead_s=lead, hold_s=hold)


NEEDS_MODEL = {"gs", "ffb"}
NEEDS_SERVER = {"ffb"}


def torque_spec(load: Reference, run: BenchRun) -> str:
    """Return the load profile in N as the ODrive torque profile in N m (F r on the spool)."""
    radius = load_bench_params(run.plant_params).load.motor_spool_radius_m
    return "levels:" + ":".join(f"{force * radius:.6g}" for force in load.levels)


def disturbance_metrics(s: dict[str, np.ndarray], load: Reference,
                        start_s: float | None = None) -> list[dict]:
    """
    Measure the peak error and recovery time after each load step.

    Peak error and recovery time after each load step, timed from the load generator's start
    ``start_s`` (else the first strain reference in the bag).
    """
    t0 = s["reference_t"][0] if start_s is None else start_s
    held = held_reference(s["strain_t"], s["reference_t"], s["reference"])
    valid = np.isfinite(held)
    events = [t0 + t for t in load.step_times_s]
    results = recovery_metrics(s["strain_t"][valid], s["strain"][valid], held[valid], events)
    for result, (before, after) in zip(results, zip(load.levels[:-1], load.levels[1:])):
        result.update(time_s=round(result["time_s"] - t0, 3), load_from_n=before, load_to_n=after)
    return results


def bench_series(bag_dir: Path) -> dict[str, np.ndarray]:
    """
    Read the time series an experiment report needs from its bag (times in s).

    The reference comes from /bench/controller_status when the bag has it: the reference
    each control step used, on the samples' device time. A bag without it (another
    controller, ``ros2 bag record``) falls back to /bench/strain_reference at its log
    times, which lag by whatever the recorder lagged.
    """
    series = read_bag(bag_dir, REQUIRED_TOPICS + OPTIONAL_TOPICS, required=REQUIRED_TOPICS)
    strain = series["/bench/strain"]
    temperature = series["/bench/temperature"]
    status = series.get(STATUS_TOPIC)
    applied = series.get("/duty_cycle/applied")
    out = {
        "strain_t": strain.time_s, "strain": strain.values("strain"),
        "temperature_t": temperature.time_s,
        "temperature": temperature.values("temperature"),
    }
    if status is not None and status.messages:
        out["reference_t"] = status.time_s
        out["reference"] = status.values("reference")
        out["estimate_t"] = status.time_s
        out["estimate"] = status.values("temperature_estimate_c")
        out["setpoint"] = status.values("setpoint_c")
        out["capped"] = status.values("capped")
        out["compute_time_s"] = status.values("compute_time_s")
    else:
        reference = series["/bench/strain_reference"]
        out["reference_t"] = reference.log_time_s
        out["reference"] = reference.values("data")
    if applied is not None:
        out["duty_t"] = applied.time_s
        out["duty"] = first_duty(applied, math.nan)
    sensed = series.get(topics.BENCH_STRAIN_SELF_SENSED)
    if sensed is not None and sensed.messages:  # a run closed on the resistance
        out["sensed_t"] = sensed.time_s
        out["sensed"] = sensed.values("strain")
    return out


def wire_peaks(series: dict[str, np.ndarray], diagnostics: dict,
               true_peak_c: float | None) -> dict:
    """
    Return the run's hottest wire, each figure labelled by what measured it.

    The run's hottest wire, each figure labelled by what measured it: ``peak_temperature_c`` is
    the thermocouple's filtered reading, which trails a fast rise by seconds; these add the
    controller's observer estimate (``peak_wire_estimated_c``, from /bench/controller_status: the
    hardware's best figure) and the virtual plant's true wire
    (``peak_wire_true_c``: ``true_peak_c`` from an in-process run, else the mock driver's running
    peak in its diagnostics; None on hardware).
    """
    estimate = series.get("estimate")
    if true_peak_c is None:
        value = driver_values(diagnostics).get("plant_peak_temperature_c")
        true_peak_c = float(value) if value is not None else None
    return {"peak_wire_estimated_c": round(float(np.nanmax(estimate)),
                                           2) if estimate is not None and estimate.size
            else None,
            "peak_wire_true_c": None if true_peak_c is None else round(true_peak_c, 2),
            "peak_sources": {"peak_temperature_c": "thermocouple reading (filtered, lagged)",
                             "peak_wire_estimated_c": "the controller's thermal observer",
                             "peak_wire_true_c": "virtual plant's wire (simulation only)"}}


def bench_metrics(bag_dir: Path, duration_s: float, overheat_c: float = 80.0, *,
                  series: dict[str, np.ndarray] | None = None, lead_s: float = 0.0,
                  start_s: float | None = None, true_peak_c: float | None = None) -> dict:
    """
    Compute the foundation metrics of a bench run from its bag.

    Foundation metrics of a bench run, computed from its bag over the reference's span,
    plus rmse / max_abs_error from ``lead_s`` after the reference's start on; the peaks
    ``wire_peaks`` labels (``true_peak_c``: an in-process run's plant).

    ``series``: the bag's ``bench_series`` when the caller has already read it; ``start_s``: the
    reference's time 0 where the runner knows it (the generator's log), else the first
    reference in the bag, which discovery can make later than the start.
    """
    s = bench_series(bag_dir) if series is None else series
    reference_t, reference = s["reference_t"], s["reference"]
    t0 = reference_t[0] if start_s is None else start_s
    # heard late but inside the lead, whose value held from the start
    if t0 < reference_t[0] < t0 + lead_s:
        reference_t = np.concatenate(([t0], reference_t))
        reference = np.concatenate((reference[:1], reference))
    window = (s["strain_t"] >= t0) & (s["strain_t"] <= t0 + duration_s)
    t_window = (s["temperature_t"] >= t0) & (s["temperature_t"] <= t0 + duration_s)
    metrics = tracking_metrics(s["strain_t"][window], s["strain"][window], reference_t, reference,
                               temperature_t=s["temperature_t"][t_window],
                               temperature_c=s["temperature"][t_window], overheat_c=overheat_c,
                               lead_end=t0 + lead_s)
    result = metrics.to_json()
    result["strain_samples"] = int(window.sum())
    result["finished"] = run_finished(bag_dir)  # None: a bag from before the reference said
    if "duty_t" in s:
        result["rmse_split_after_lead"] = cooling_limited_split(
            s["strain_t"][window], s["strain"][window], reference_t, reference, s["duty_t"],
            s["duty"],
            t_from=t0 + lead_s)
    result["rmse_by_direction_after_lead"] = direction_split(
        s["strain_t"][window], s["strain"][window], reference_t, reference, t_from=t0 + lead_s)
    diagnostics = read_bag(bag_dir, ["/diagnostics"])
    result["loop_latency"] = loop_latency(diagnostics)
    result.update(wire_peaks(s, diagnostics, true_peak_c))
    if "compute_time_s" in s:
        result["compute_time_us_median"] = float(np.median(s["compute_time_s"]) * 1e6)
        result["cap_events"] = int(np.count_nonzero(s["capped"][1:] & ~s["capped"][:-1])
                                   + int(s["capped"][0]))
    return result


def step_bounds(s: dict[str, np.ndarray], run: BenchRun) -> tuple[list[float | None],
                                                                  list[float | None]]:
    """
    Physical limits of each step: (cooling, heating) bound lists, None where not applicable.

    One plant (same parameters) replays the applied duty of the bag; at each step a copy
    runs with the heater off (a downward step) or at full duty (an upward step) until the
    strain enters the target's 2 % band: no controller can settle faster than that.
    """
    params = load_bench_params(run.plant_params, load_n=run.load_n, ambient_c=run.ambient_c)
    period = 1.0 / params.sensors.sample_rate_hz
    duty_t, duty = s["duty_t"], s["duty"]
    plant = BenchPlant(params)
    replayed = 0
    cooling: list[float | None] = []
    heating: list[float | None] = []
    for t_step, before, after in reference_steps(s["reference_t"], s["reference"]):
        for value in duty[replayed:np.searchsorted(duty_t, t_step)]:
            plant.set_duty(float(value))
            plant.advance(period)
        replayed = max(replayed, int(np.searchsorted(duty_t, t_step)))
        branch = copy.deepcopy(plant)
        down = after < before
        branch.set_duty(0.0 if down else 1.0)
        limit = after * (1.0 + SETTLING_BAND) if down else after * (1.0 - SETTLING_BAND)

        def outside() -> bool:
            return branch.strain > limit if down else branch.strain < limit
        elapsed = 0.0
        while outside() and elapsed < 600.0:
            branch.advance(period)
            elapsed += period
        bound = None if outside() else elapsed
        cooling.append(bound if down else None)
        heating.append(None if down else bound)
    return cooling, heating


def plot_bench(s: dict[str, np.ndarray], png: Path, title: str,
               duration_s: float | None = None) -> None:
    """
    Plot time–strain, temperature and duty of ``bench_series``, like fig. 3.10.

    Time–strain (measured vs reference), temperature and duty of ``bench_series``, like fig.
    3.10;
    ``duration_s``: the reference's span, the time axis's end (the bag runs on while the graph
    stops).
    """
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t0 = s["reference_t"][0]
    fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True, height_ratios=[3, 1.4, 1])
    if "sensed" in s:  # under the encoder's line, which scores the run
        axes[0].plot(s["sensed_t"] - t0, s["sensed"], color="tab:green", linewidth=0.8,
                     label="self-sensed (from R), the feedback")
    axes[0].plot(s["strain_t"] - t0, s["strain"], color="tab:blue",
                 label="measured strain" + (" (encoder)" if "sensed" in s else ""))
    axes[0].step(s["reference_t"] - t0, s["reference"], where="post", color="tab:orange",
                 linestyle="--",
                 label="reference")
    axes[0].set_ylabel("strain (eq. 2.18)")
    axes[0].legend(loc="best")
    axes[0].set_title(title)
    axes[0].grid(alpha=0.3)
    axes[1].plot(s["temperature_t"] - t0, s["temperature"], color="tab:red", label="thermocouple")
    if "estimate" in s and np.isfinite(s["estimate"]).any():
        axes[1].plot(s["estimate_t"] - t0, s["estimate"], color="tab:purple", linewidth=0.9,
                     label="observer (wire)")
    if "setpoint" in s and np.isfinite(s["setpoint"]).any():
        axes[1].plot(s["estimate_t"] - t0, s["setpoint"], color="tab:green", linewidth=0.8,
                     linestyle="--",
                     label="T_ff + T_fb")
    axes[1].set_ylabel("temperature (°C)")
    axes[1].legend(loc="best", fontsize=7)
    axes[1].grid(alpha=0.3)
    if "duty" in s:
        axes[2].plot(s["duty_t"] - t0, 100.0 * s["duty"], color="tab:gray")
    axes[2].set_ylabel("duty (%)")
    axes[2].set_xlabel("time (s)")
    axes[2].grid(alpha=0.3)
    axes[2].set_xlim(0.0, duration_s)
    fig.tight_layout()
    fig.savefig(png, dpi=110)
    plt.close(fig)
