"""
How closely the virtual plant behaves like the thesis's hardware: one row per observation.

Each row is something the thesis measured on its bench or tentacle (with the figure or section),
what the plant does in the same experiment, and whether that is within the tolerance the project
holds the plant to. ``benchmarks/plant_fidelity.py`` prints the whole table; the test suite runs
``quick=True`` (shorter holds, the rows that need no closed loop) so that a change to the physics
that breaks a row fails CI. All at 2.5 N and 22 degC unless a row says otherwise.

The experiments are open-loop duty programs (the thesis's PWM grid, constant-current heating),
temperature paths on the grain ensemble, the PID controller in process for the step rows, and the
tentacle released from straight; nothing here reads a controller's model.
"""

from __future__ import annotations

import math
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tentacle_control.references import parse_reference
from tentacle_driver.virtual_firmware import (bench_firmware, play_program,
                                              step_bench)
from tentacle_model.bench import BenchPlant, load_bench_params
from tentacle_model.sma import GrainEnsemble
from tentacle_model.tentacle import TentaclePlant

from .fidelity_row import Row
from .resistance_fidelity import resistance_rows

# "saturated": this share of the stroke (the fidelity table's definition)
SATURATED_SHARE = 0.98
# duty step of the heating grid (0.25 %), finer than the thesis's 0.75 %
GRID_STEP = 0.0025
MID_STROKE = 0.5


@dataclass(frozen=True)
class HeatingGrid:
    """Steady states of a slow duty staircase from cold: duty, thermocouple, wire, strain."""

    duty: np.ndarray
    thermocouple_c: np.ndarray
    wire_c: np.ndarray
    strain: np.ndarray

    @property
    def cold(self) -> float:
        return float(self.strain[0])

    @property
    def stroke(self) -> float:
        return float(self.strain.max() - self.strain[0])


def heating_grid(load_n: float = 2.5, top_duty: float = 0.2, dwell_s: float = 45.0,
                 params: Path | None = None) -> HeatingGrid:
    """E.2's procedure: each duty held ``dwell_s`` (the thesis waited 45 s), then one reading."""
    plant = BenchPlant(load_bench_params(params, load_n=load_n))
    firmware = bench_firmware(plant)
    duties = np.arange(0.0, top_duty + 1e-9, GRID_STEP)
    rows = []
    for duty in duties:
        samples = list(play_program(firmware, [(float(duty), dwell_s)]))
        last = samples[-1]
        rows.append((last.thermocouple_c, plant.temperature_c,
                     plant.geometry.strain(last.encoder_counts)))
    a = np.array(rows)
    return HeatingGrid(duties, a[:, 0], a[:, 1], a[:, 2])


def _first(mask: np.ndarray) -> int | None:
    hits = np.flatnonzero(mask)
    return int(hits[0]) if hits.size else None


def saturation_rows(grid: HeatingGrid) -> list[Row]:
    share = (grid.strain - grid.cold) / grid.stroke
    k = _first(share >= SATURATED_SHARE)
    duty, temp = (grid.duty[k] * 100.0,
                  grid.thermocouple_c[k]) if k is not None else (math.nan, math.nan)
    left = _first(share > 1.0 - SATURATED_SHARE)
    leaves_c = grid.thermocouple_c[left] if left is not None else math.nan
    return [
        Row("strain saturated (98 % of the stroke) from", "13-15 % duty (E.2)",
            f"{duty:.2f} % duty",
            13.0 <= duty <= 15.0),
        Row("... at a thermocouple reading of", "58-66 degC (§3.2.1: 64)", f"{temp:.1f} degC",
            58.0 <= temp <= 66.0),
        Row("martensite (within 2 % of the cold strain) up to", ">= 26 degC (§3.2.1: 25)",
            f"{leaves_c:.1f} degC", leaves_c >= 26.0),
    ]


def sensitivity_rows(grid: HeatingGrid) -> list[Row]:
    """dε/dT along the heating grid (thermocouple, as the thesis plotted it)."""
    # Readings are quantised to 0.25 K: holds that read alike are merged, the curve is
    # differenced on a 1 K grid and smoothed over 5 K (the thesis's curve is a smooth model's),
    # so that the reading noise on a broad plateau does not pick the peak.
    readings = np.unique(grid.thermocouple_c)
    strain = np.array([grid.strain[grid.thermocouple_c == t].mean() for t in readings])
    temp = np.arange(readings[0], readings[-1], 1.0)
    on_grid = np.interp(temp, readings, strain)
    slope = np.convolve(np.gradient(on_grid, temp), np.full(5, 0.2), mode="same")
    peak = int(np.argmax(slope))
    peak_c, peak_strain = float(temp[peak]), float(on_grid[peak])
    return [Row("d(strain)/dT peak on heating at", "37-47 degC (§3.6, fig. 3.19a: 37-45)",
                f"{peak_c:.1f} degC",
                37.0 <= peak_c <= 47.0),
            Row("... where the strain is", "1.2-1.6 (fig. 3.12)", f"{peak_strain:.2f}",
                1.2 <= peak_strain <= 1.6)]


def steady_temperature_c(params: Path | None = None, duty: float = 0.061,
                         seconds: float = 300.0) -> float:
    """Return the thermocouple's mean over the last 45 s of a long hold at ``duty``."""
    firmware = bench_firmware(BenchPlant(load_bench_params(params)))
    readings = [s.thermocouple_c for s in play_program(firmware, [(duty, seconds)])]
    return float(np.mean(readings[-45 * 40:]))  # fig. 2.17a: 45 s of readings


def steady_temperature_row(params: Path | None = None) -> Row:
    reading = steady_temperature_c(params)
    return Row("6.1 % duty -> thermocouple", "40.7 +- 2 degC (fig. 2.17a)", f"{reading:.1f} degC",
               abs(reading - 40.7) <= 2.0)


def grid_step_settling_s(params: Path | None = None, duty_from: float = 0.06,
                         duty_to: float = 0.0675) -> float:
    """Return the time to come and stay within 0.25 K (a reading's step) after a grid step."""
    final = BenchPlant(load_bench_params(params))
    final.set_duty(duty_to)
    final.advance(400.0)
    plant = BenchPlant(load_bench_params(params))
    plant.set_duty(duty_from)
    plant.advance(400.0)
    plant.set_duty(duty_to)
    times, temps = [], []
    for k in range(int(200.0 / 0.1)):
        plant.advance(0.1)
        times.append((k + 1) * 0.1)
        temps.append(plant.temperature_c)
    outside = np.abs(np.array(temps) - final.temperature_c) > 0.25
    return float(times[int(np.flatnonzero(outside)[-1]) + 1]) if outside.any() else 0.0


def settling_row(params: Path | None = None) -> Row:
    settled = grid_step_settling_s(params)
    return Row("settling within 0.25 K after a 0.75 % duty step", "20-45 s (E.2: ~30 s)",
               f"{settled:.1f} s",
               20.0 <= settled <= 45.0)


def current_heating(current_a: float, load_n: float = 2.5, seconds: float = 120.0,
                    params: Path | None = None) -> dict[str, np.ndarray]:
    """Constant average current from cold (fig. 3.15): thermocouple, wire and strain per sample."""
    plant = BenchPlant(load_bench_params(params, load_n=load_n))
    firmware = bench_firmware(plant)
    period = 1.0 / plant.params.sensors.sample_rate_hz
    rows = []
    for _ in range(int(seconds / period)):
        on = plant.current_on_a if plant.current_on_a > 0.0 else 1.0
        s = step_bench(firmware, min(1.0, current_a / on))
        rows.append((s.thermocouple_c, plant.temperature_c,
                     plant.geometry.strain(s.encoder_counts)))
    a = np.array(rows)
    return {"thermocouple": a[:, 0], "wire": a[:, 1], "strain": a[:, 2]}


def _at_strain(trace: dict[str, np.ndarray], key: str, strain: float) -> float:
    k = _first(trace["strain"] >= strain)
    return float(trace[key][k]) if k is not None else math.nan


def rate_rows(stroke: float, cold: float, params: Path | None = None) -> list[Row]:
    mid = cold + MID_STROKE * stroke
    slow = current_heating(0.5, params=params)
    fast = current_heating(3.0, seconds=20.0, params=params)
    sensor_shift = _at_strain(slow, "thermocouple", mid) - _at_strain(fast, "thermocouple", mid)
    wire_shift = abs(_at_strain(slow, "wire", mid) - _at_strain(fast, "wire", mid))
    return [Row("heating at 3.0 A vs 0.5 A: thermocouple at mid-stroke lower by",
                ">= 5 K (fig. 3.15)",
                f"{sensor_shift:.1f} K", sensor_shift >= 5.0),
            Row("... the wire's own temperature at mid-stroke apart by",
                "<= 1 K (the lag is the sensor's)",
                f"{wire_shift:.2f} K", wire_shift <= 1.0)]


def load_shift_row(grids: dict[float, HeatingGrid], params_file: Path | None = None) -> Row:
    """Mid-stroke wire temperature against load, next to the Clausius–Clapeyron prediction."""
    params = load_bench_params(params_file)
    mids = {}
    for load, grid in grids.items():
        share = (grid.strain - grid.cold) / grid.stroke
        mids[load] = float(np.interp(MID_STROKE, share, grid.wire_c))
    loads = sorted(mids)
    slope = (mids[loads[-1]] - mids[loads[0]]) / (loads[-1] - loads[0])
    spring = params.spring
    predicted = (spring.shear_stress_pa(1.0)
                 - spring.shear_stress_pa(0.0)) / params.transformation.stress_rate_pa_per_k
    return Row(f"mid-stroke shift with load ({', '.join(f'{x:g}' for x in loads)} N)",
               f"Clausius–Clapeyron: {predicted:.1f} K/N from the configured stress rate",
               f"{slope:.1f} K/N ({', '.join(f'{mids[x]:.1f}' for x in loads)} degC)",
               abs(slope - predicted) <= 0.2 * predicted)


def _ramp(grains: GrainEnsemble, tau: float, start_c: float, end_c: float,
          dwell_s: float = 5.0) -> float:
    dt = 0.01
    for temperature in np.linspace(start_c, end_c,
                                   max(1, int(abs(end_c - start_c) / 0.5 / dt)) + 1)[1:]:
        grains.update(temperature, tau, dt)
    for _ in range(int(dwell_s / dt)):
        grains.update(end_c, tau, dt)
    return float(grains.xi[0])


def memory_rows(params_file: Path | None = None) -> list[Row]:
    """Return-point memory and cycling drift of the transformation, in strain (eq. 2.18) units."""
    params = load_bench_params(params_file)
    tau = params.spring.shear_stress_pa(2.5)
    # strain per unit of xi (detwinned)
    stroke = params.spring.transformation_extension_m / params.strain.l0_m
    grains = GrainEnsemble(params.transformation, 22.0, tau)
    at_40 = _ramp(grains, tau, 22.0, 40.0)
    _ramp(grains, tau, 40.0, 32.0)
    back = _ramp(grains, tau, 32.0, 40.0)
    cycling = GrainEnsemble(params.transformation, 22.0, tau)
    _ramp(cycling, tau, 22.0, 36.0)
    first = _ramp(cycling, tau, 36.0, 44.0)
    for _ in range(10):
        _ramp(cycling, tau, 44.0, 36.0)
        last = _ramp(cycling, tau, 36.0, 44.0)
    rpm, drift = abs(back - at_40) * stroke, abs(last - first) * stroke
    return [Row("22 -> 40 -> 32 -> 40 degC returns to its strain within",
                "1e-3 (return-point memory)",
                f"{rpm:.1e}", rpm <= 1e-3),
            Row("ten cycles 36 <-> 44 degC drift by at most", "1e-3", f"{drift:.1e}",
                drift <= 1e-3)]


def _warmed(duties: np.ndarray, warm_s: float = 60.0) -> TentaclePlant:
    """Warm the tentacle's springs at ``duties``, the joints held straight (as K_ff does)."""
    plant = TentaclePlant()
    plant.set_duties(duties)
    for _ in range(int(warm_s / 0.1)):
        plant.advance(0.1)
        plant.theta[:] = 0.0
        plant.omega[:] = 0.0
    return plant


def _release(duties: np.ndarray, axis: int = 0, seconds: float = 20.0) -> float:
    """
    Return |angle| in degrees ``seconds`` after releasing ``axis`` 0.6 deg off straight.

    |angle| in degrees ``seconds`` after releasing ``axis`` 0.6 deg off straight, warmed
    first.
    """
    plant = _warmed(duties)
    plant.theta[axis] = 0.01
    plant.advance(seconds)
    return abs(math.degrees(plant.angles_rad()[axis]))


def _tilt_torque_slope(duties: np.ndarray, axis: int = 0, tilt_rad: float = 2e-3,
                       hold_s: float = 0.5) -> float:
    """
    Return d(torque)/d(angle) of ``axis`` at straight, N m/rad, at the warmed phase.

    d(torque)/d(angle) of ``axis`` at straight, N m/rad, at the warmed phase: each tilt held
    ``hold_s`` (ten of the stress's time constants, so the detwinning plateau's low stiffness
    shows): positive pushes a tilt further (an unstable equilibrium).
    """
    torques = []
    for tilt in (tilt_rad, -tilt_rad):
        plant = _warmed(duties)
        for _ in range(int(round(hold_s / 0.01)) + 1):
            plant.theta[:] = 0.0
            plant.omega[:] = 0.0
            plant.theta[axis] = tilt
            plant.advance(0.01)
        plant.theta[:] = 0.0
        plant.theta[axis] = tilt
        torques.append(plant.torque_nm()[0][axis])
    return (torques[0] - torques[1]) / (2.0 * tilt_rad)


def tentacle_rows(k_ff: float = 0.2) -> list[Row]:
    cold = _release(np.zeros(12))
    warm = _release(np.full(12, k_ff))
    orthogonal_warm = np.zeros(12)
    # y1's pair warm, x1's cold (§4.3.1's example)
    orthogonal_warm[2:4] = k_ff
    with_orthogonal = _tilt_torque_slope(orthogonal_warm)
    alone = _tilt_torque_slope(np.zeros(12))
    plant = TentaclePlant()
    xi0 = plant.wires.xi.copy()
    plant.set_duties(np.full(12, 0.3))
    plant.advance(60.0)
    plant.set_duties(np.zeros(12))
    plant.advance(180.0)
    returned = float(np.max(np.abs(plant.wires.xi - xi0)))
    return [Row("0 deg released cold falls (after 20 s)", "unstable (§4.3.1)", f"{cold:.1f} deg",
                cold > 5.0),
            Row(f"0 deg released warm at K_ff {k_ff:g} falls", "unstable (§4.3.1)",
                f"{warm:.1f} deg", warm > 5.0),
            Row("x1 cold at 0 deg, torque per rad of tilt (+: away), y1's pair warm vs cold",
                "warm orthogonal pair pushes it further (§4.3.1)",
                f"{with_orthogonal:.3f} vs {alone:.3f} N m/rad",
                bool(with_orthogonal > alone > 0.0)),
            Row("martensite after heating at 30 % for 60 s, then 180 s off",
                "the cold state returns (§4.3.1)",
                f"max |Δxi| {returned:.3f}", returned <= 0.02),
            weight_row()]


def weight_row(hold_s: float = 60.0) -> Row:
    """
    Hold x1 at -20 then +20 deg by the thesis's PID and compare the springs.

    x1 held at -20 then +20 deg by the thesis's PID (config/tentacle.yaml's ``pid``,
    in-process): the spring holding the leaning tentacle up (B leaning +, A leaning -) against the
    other, over each hold's last 10 s.
    """
    import yaml

    from tentacle_bringup import TENTACLE_CONFIG, axis_parameters, share_config
    from tentacle_control.tentacle_references import parse_tentacle_reference

    from .tentacle_inprocess import run_tentacle_in_process

    reference = parse_tentacle_reference("sway:x:-20:20", lead_s=hold_s, hold_s=hold_s, switches=2)
    section = axis_parameters(yaml.safe_load(share_config(TENTACLE_CONFIG).read_text()), "pid",
                              "x1")
    series = run_tentacle_in_process(reference, section, label="fidelity: x1 at +-20 deg")
    t, rises = series["t"], []
    for k in (1, 2):
        end = reference.lead_s + k * hold_s
        window = (t > end - 10.0) & (t <= end)
        leaning = float(np.mean(series["angles"][window, 0]))
        wires = series["wire_c"][window][:, :2].mean(axis=0)  # x1's A and B
        rises.append((math.degrees(leaning),
                      wires[1] - wires[0] if leaning > 0 else wires[0] - wires[1]))
    text = ", ".join(f"at {angle:+.0f} deg by {rise:.1f} K" for angle, rise in rises)
    return Row("weight-carrying spring hotter at ±20 deg (PID, in-process)", "yes (fig. 4.6a)",
               text,
               all(rise > 0.0 and abs(angle) > 15.0 for angle, rise in rises))


def pid_run(spec: str, out_dir: Path, lead_s: float, hold_s: float,
            params: Path | None = None) -> dict:
    """
    Run the bench PID (config/bench_pid.yaml) on ``spec`` in process; return its metrics.

    ``params``: the plant's parameter file (None: the shipped bench.yaml).
    """
    from .bench_inprocess import run_bench_inprocess
    from .bench_results import BenchRun
    run = BenchRun(name=spec.replace(":", "_"),
                   reference=parse_reference(spec, lead_s=lead_s, hold_s=hold_s),
                   controller="pid", plant_params=params)
    return run_bench_inprocess(run, out_dir / run.name)


def _pid_settling_s(spec: str, out_dir: Path, hold_s: float,
                    params: Path | None = None) -> list[float]:
    """Return each step's settling time under the bench PID; inf for one that never settles."""
    metrics = pid_run(spec, out_dir, 60.0, hold_s, params)
    return [math.inf if t is None else float(t) for t in metrics["settling_time_s"]]


def pid_step_rows(out_dir: Path, params: Path | None = None) -> list[Row]:
    """Run the bench PID on the thesis's steps."""
    up, down = (_pid_settling_s(spec, out_dir, 120.0, params)[-1]
                for spec in ("step:1.0:1.5", "step:1.5:1.0"))
    return [Row("PID step-up 1.0 -> 1.5 settles (2 %) in", "<= 4 s (§3.4.2: ~2 s)", f"{up:.1f} s",
                up <= 4.0),
            Row("PID step-down 1.5 -> 1.0 settles in", "35-70 s, cooling-limited (§3.4.2: ~50 s)",
                f"{down:.1f} s",
                35.0 <= down <= 70.0)]


# The demo's sine-120: 1.0 .. 1.5 over 120 s, its lead, two periods.
SINE_SPEC, SINE_LEAD_S, SINE_HOLD_S = "sine:1.25:0.25:120", 20.0, 240.0


def pid_sine_split(out_dir: Path, params: Path | None = None) -> dict[str, float]:
    """Return the PID's RMS error on the 1/120 Hz sine while it falls and while it rises."""
    metrics = pid_run(SINE_SPEC, out_dir, SINE_LEAD_S, SINE_HOLD_S, params)
    return metrics["rmse_by_direction_after_lead"]


def sine_direction_row(out_dir: Path, params: Path | None = None) -> Row:
    split = pid_sine_split(out_dir, params)
    return Row("PID on the 1/120 Hz sine: RMS error falling / rising",
               ">= 2 (fig. 3.11a: the falling error is the slow cooling's)",
               f"{split['ratio']:.2f} ({split['falling']:.4f} / {split['rising']:.4f})",
               split["ratio"] >= 2.0)


def incremental_row(out_dir: Path, params: Path | None = None) -> Row:
    times = _pid_settling_s("steps:0.9:1.5:0.1", out_dir, 60.0, params)
    slowest = int(np.argmax(times))
    return Row("PID incremental 0.9 -> 1.5 by 0.1: slowest step", "the first (fig. 3.12)",
               f"step {slowest + 1} of {len(times)} ({', '.join(f'{t:.1f}' for t in times)} s)",
               slowest == 0)


def fidelity_rows(quick: bool = False, on_row: Callable[[Row], None] | None = None,
                  params: Path | None = None) -> list[Row]:
    """
    Return every row; ``quick``: shorter holds and no closed-loop rows (the test suite's).

    ``params``: a bench parameter file to hold to the thesis (None: the shipped bench.yaml);
    the tentacle's rows are the shipped tentacle's either way.
    """
    rows: list[Row] = []

    def add(new: list[Row]) -> None:
        for row in new:
            rows.append(row)
            if on_row is not None:
                on_row(row)

    dwell = 25.0 if quick else 45.0
    grid = heating_grid(dwell_s=dwell, params=params)
    add(saturation_rows(grid))
    add(sensitivity_rows(grid))
    add([steady_temperature_row(params), settling_row(params)])
    add(rate_rows(grid.stroke, grid.cold, params))
    add(memory_rows(params))
    if not quick:
        grids = {2.5: grid, 2.0: heating_grid(2.0, dwell_s=dwell, params=params),
                 3.0: heating_grid(3.0, dwell_s=dwell, params=params)}
        add([load_shift_row(grids, params)])
        add(resistance_rows(params))  # resistance_fidelity: fig. 2.5 for the spring
        add(tentacle_rows())
        with tempfile.TemporaryDirectory(prefix="fidelity-") as tmp:
            add(pid_step_rows(Path(tmp), params))
            add([sine_direction_row(Path(tmp), params)])
            add([incremental_row(Path(tmp), params)])
    return rows


def format_table(rows: list[Row]) -> str:
    header = ("thesis observation", "thesis figure (section)", "plant", "within tolerance?")
    body = [(r.observation, r.thesis, r.plant,
             "n/a" if r.ok is None else ("yes" if r.ok else "NO")) for r in rows]
    widths = [max(len(line[i]) for line in [header, *body]) for i in range(4)]
    lines = [" | ".join(cell.ljust(w) for cell,
                        w in zip(line, widths)) for line in [header, *body]]
    lines.insert(1, "-+-".join("-" * w for w in widths))
    met = sum(1 for r in rows if r.ok)
    measured = sum(1 for r in rows if r.ok is not None)
    lines.append(f"\n{met} of {measured} measured rows within tolerance ({len(rows) - measured} "
                 "not measured here)")
    return "\n".join(lines)
