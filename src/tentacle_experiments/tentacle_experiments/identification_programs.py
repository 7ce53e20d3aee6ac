"""
The thesis's identification experiments on the virtual bench, recorded to bags.

Each experiment is a duty program (a list of ``(duty, seconds)`` holds, or a closed loop
for Appendix D) played through the bench firmware on ``tentacle_model.bench.BenchPlant``
(``tentacle_driver.virtual_firmware``: the firmware core's filters, limits and cuts, at its
sample rate); the bag has the topics and types the driver publishes, stamped in device
time, plus ``/experiment/info`` (std_msgs/String, JSON: experiment, load, ambient) so that
identification knows the load. Firmware and plant run in this process (as the mock
driver steps them), which is what makes a 2-hour FORC campaign take seconds.

- ``forc``: §3.2.2. Cooling FORCs: from martensite, heat by a duty to alpha', then duty 0
  down to beta0 (2 Hz is enough; the bag keeps the driver's 40 Hz). Heating FORCs: from
  austenite (15 %), cool by a duty to beta', then heat at 15 %.
- ``pwm-grid``: Appendix E. Steady states on the duty grid 0..15 % in 0.75 % steps,
  45 s each: from martensite to alpha', then down through every beta' < alpha'.
- ``excitation``: random duty holds (for least squares) with a major loop first.
- ``thermal-pulses``: first three probes of 0.1 % duty (150 s, each after a 120 s rest): the
  PWM runs, the wire barely warms, so the thermocouple shows its PWM pickup (App. D) nearly
  alone; then 1-3 s pulses of 30-50 % duty from holds at 0, 6 and 12 %: the fast heating
  that the thermal model's heat capacities and the sensor lag are fitted on.
- ``forc-temperature``: Appendix D. A PI temperature loop on the thermocouple drives
  the grid 25..64 degC (3 K): with the PWM-induced drift it tracks a moving reading,
  so the wire's true temperature leaves the intended monotone path (reported).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tentacle_bag import BagError, SampleWriter, finish_bag, set_aside
from tentacle_control.pid import Pid
from tentacle_driver.virtual_firmware import (VirtualFirmware, bench_firmware,
                                              play_program, step_bench)
from tentacle_model.bench import (SATURATION_DUTY, BenchParams, BenchPlant,
                                  DutyProgram)

from .progress import progress

PROGRAMS = ("forc", "pwm-grid", "excitation", "forc-temperature", "thermal-pulses")
# reversal curves per branch: 14 steps of the saturation duty, about 2.8 h of bench time
FORC_CURVES = 14


def ramp(start: float, end: float, seconds: float, step_s: float = 5.0) -> DutyProgram:
    """Return a duty ramp as short holds (the firmware takes one duty per command)."""
    count = max(1, int(round(seconds / step_s)))
    return [(start + (end - start) * (k + 1) / count, step_s) for k in range(count)]


def forc_program(curves: int = FORC_CURVES,
                 heating_ramp_s: float = 240.0) -> tuple[DutyProgram, DutyProgram]:
    """
    (cooling FORCs, heating FORCs) as duty holds.

    Cooling curves step the duty to 0 as the thesis did (no PWM, so no thermocouple
    drift). Heating curves ramp the duty to saturation over ``heating_ramp_s`` instead of
    stepping it, so that the wire heats slowly enough for the lagging thermocouple to
    follow (measured: dual-model major-loop error 10 % with a step, 3 % with the ramp).
    """
    duties = [SATURATION_DUTY * (k + 1) / curves for k in range(curves)]
    cooling: DutyProgram = [(0.0, 30.0)]
    for d in duties:
        cooling += [(d, 70.0), (0.0, 200.0)]
    heating: DutyProgram = [(SATURATION_DUTY, 90.0)]
    for d in reversed([0.0] + duties[:-1]):
        up = ramp(d, SATURATION_DUTY,
                  heating_ramp_s) if heating_ramp_s > 0 else [(SATURATION_DUTY, 1.0)]
        heating += [(d, 150.0)] + up[:-1] + [(SATURATION_DUTY, 60.0)]
    return cooling, heating


def pwm_grid_program(step: float = 0.0075, dwell_s: float = 45.0) -> DutyProgram:
    levels = [round(k * step, 6) for k in range(int(round(SATURATION_DUTY / step)) + 1)]
    program: DutyProgram = []
    for i, alpha in enumerate(levels):
        program += [(0.0, 120.0), (alpha, dwell_s)]
        program += [(beta, dwell_s) for beta in reversed(levels[:i])]
    return program


# The probes' duty: the PWM switches at the full on-current, while the wire takes 0.1 % of the
# power (a few tenths of a kelvin at the bench's conductance); 150 s holds fit
# identification.PICKUP_PROBE_HOLD_S and TAIL_S.
PICKUP_PROBE_DUTY = 0.001


def thermal_pulses_program() -> DutyProgram:
    """
    Return the thermal-pulses program.

    Pickup probes, then short high-duty pulses from cold, warm and hot holds: the fast heating
    the grid never shows.
    """
    program: DutyProgram = [(0.0, 30.0)]
    for _ in range(3):
        program += [(0.0, 120.0), (PICKUP_PROBE_DUTY, 150.0)]
    for hold in (0.0, 0.06, 0.12):
        program.append((hold, 90.0))
        for duty, seconds in ((0.5, 1.0), (0.5, 2.0), (0.3, 3.0)):
            program += [(duty, seconds), (hold, 45.0)]
    return program + [(0.0, 120.0)]


def excitation_program(seconds: float = 3000.0, seed: int = 7) -> DutyProgram:
    rng = np.random.default_rng(seed)
    program: DutyProgram = [(0.0, 30.0), (SATURATION_DUTY, 90.0), (0.0, 200.0)]
    total = sum(d for _, d in program)
    while total < seconds:
        hold = float(rng.uniform(8.0, 45.0))
        program.append((float(rng.uniform(0.0, SATURATION_DUTY)), hold))
        total += hold
    return program


@dataclass
class ExperimentResult:
    bag: Path
    duration_s: float
    notes: dict


def run_program(firmware: VirtualFirmware, program: DutyProgram, recorder: SampleWriter,
                label: str,
                on_sample: Callable[[BenchPlant], None] | None = None) -> None:
    """
    Play ``program`` through ``firmware`` into ``recorder``.

    ``program`` through ``firmware`` (``play_program``) into ``recorder``: every sample, and
    each hold's command with the first sample it drives.
    """
    total = sum(d for _, d in program)
    holds = iter(program)
    elapsed = [0.0]
    command: list[float | None] = [None]

    def hold(duty: float) -> None:
        progress(label, elapsed[0] / total)
        elapsed[0] += next(holds)[1]
        command[0] = duty
    for sample in play_program(firmware, program, hold):
        recorder.sample(firmware.plant, command[0], sample)
        command[0] = None
        if on_sample is not None:
            on_sample(firmware.plant)
    progress(label, 1.0)


def run_temperature_grid(firmware: VirtualFirmware, recorder: SampleWriter, label: str,
                         step_c: float = 3.0,
                         dwell_s: float = 45.0) -> dict:
    """Appendix D: PI on the (drifting) thermocouple to each grid temperature."""
    plant = firmware.plant
    grid = np.arange(25.0, 64.0 + 1e-9, step_c)
    pid = Pid(0.02, 0.002, 0.0, u_clamp_max=0.5, u_clamp_min=0.0,
              antiwindup_strategy="conditional_integration")
    period = 1.0 / plant.params.sensors.sample_rate_hz
    true_t: list[float] = []
    setpoints: list[float] = []
    total = sum((i + 1) * dwell_s + 120.0 for i in range(len(grid)))
    elapsed = 0.0
    sample = step_bench(firmware, 0.0)
    for i, alpha in enumerate(grid):
        for target, seconds in [(None, 120.0)] + [(float(t),
                                                   dwell_s) for t in [alpha]
                                                  + list(grid[:i][::-1])]:
            for _ in range(int(round(seconds / period))):
                if target is None:
                    duty = 0.0
                    pid.reset()
                else:
                    duty = pid.compute(target - sample.thermocouple_c, period)
                sample = step_bench(firmware, duty)
                recorder.sample(plant, duty, sample)
                if target is not None:
                    true_t.append(plant.temperature_c)
                    setpoints.append(target)
            elapsed += seconds
            progress(label, elapsed / total)
    true_arr, set_arr = np.array(true_t), np.array(setpoints)
    # Unintended reversals: the true temperature turning while the setpoint is held.
    d = np.diff(true_arr)
    held = np.diff(set_arr) == 0
    turns = np.count_nonzero((np.sign(d[1:]) * np.sign(d[:-1])
                              < 0) & held[1:] & (np.abs(d[1:]) > 1e-4))
    settled = np.abs(true_arr - set_arr)
    return {"max_setpoint_error_true_c": float(np.max(settled[-int(10 / period):]))
            if settled.size else 0.0,
            "true_temperature_reversals_while_holding": int(turns)}


def scaled(program: DutyProgram, duty_factor: float, hold_factor: float = 1.0) -> DutyProgram:
    """
    Scale ``program``'s duties by ``duty_factor`` and its holds by ``hold_factor``.

    ``program`` with every duty times ``duty_factor`` (at most 1) and every hold times
    ``hold_factor``: the same experiment for a spring that saturates at another duty and
    settles at another pace.
    """
    return [(min(duty * duty_factor, 1.0), seconds * hold_factor) for duty, seconds in program]


def duty_program(name: str, saturation_duty: float = SATURATION_DUTY, hold_scale: float = 1.0,
                 *, curves: int = FORC_CURVES) -> DutyProgram | None:
    """
    Return experiment ``name``'s duty schedule, scaled to the spring; None for forc-temperature.

    forc-temperature holds each temperature until it settles, so it has no schedule ahead.
    """
    factor = saturation_duty / SATURATION_DUTY
    if name == "forc":
        cooling, heating = forc_program(curves)
        return scaled(cooling + heating, factor, hold_scale)
    builders = {"pwm-grid": pwm_grid_program, "excitation": excitation_program,
                "thermal-pulses": thermal_pulses_program}
    return scaled(builders[name](), factor, hold_scale) if name in builders else None


def run_experiment(name: str, params: BenchParams, out: Path,
                   saturation_duty: float = SATURATION_DUTY,
                   hold_scale: float = 1.0, *, curves: int = FORC_CURVES) -> ExperimentResult:
    """
    Run experiment ``name`` into the bag directory ``out`` (created; must not exist).

    Run experiment ``name`` into the bag directory ``out`` (created; must not exist).
    ``saturation_duty``: the duty that saturates this bench's spring, ``hold_scale``: how many
    times slower than the thesis's spring it settles (the programs are written for that spring,
    SATURATION_DUTY and its ~7 s time constant, and scaled to these); ``curves``: forc's reversal
    curves per branch.
    """
    if name not in PROGRAMS:
        raise ValueError(f"unknown experiment '{name}' (known: {', '.join(PROGRAMS)})")
    if not 0.0 < saturation_duty <= 1.0:
        raise ValueError(f"saturation duty {saturation_duty:g} is not in (0, 1]")
    if not hold_scale > 0.0:
        raise ValueError(f"hold scale {hold_scale:g} is not > 0")
    if not 2 <= curves <= 50:
        raise ValueError(f"{curves} FORC curves: 2 .. 50 per branch")
    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        set_aside(partial)
    info = {"experiment": name, "load_n": params.load.force_n,
            "ambient_c": params.environment.ambient_c,
            "saturation_duty": saturation_duty, "hold_scale": hold_scale,
            **({"curves": curves} if name == "forc" else {}),
            "source": "virtual bench (tentacle_model.bench through "
                      "tentacle_driver.virtual_firmware)",
            "finished": False}
    plant = BenchPlant(params)
    firmware = bench_firmware(plant)
    recorder = SampleWriter(partial, info)
    notes: dict = {}
    try:
        program = duty_program(name, saturation_duty, hold_scale, curves=curves)
        if name == "thermal-pulses":
            peak = [plant.temperature_c]

            def track_peak(p: BenchPlant) -> None:
                peak[0] = max(peak[0], p.temperature_c)
            run_program(firmware, program, recorder, name, on_sample=track_peak)
            notes = {"peak_true_temperature_c": round(peak[0], 2)}
        elif program is not None:
            run_program(firmware, program, recorder, name)
        else:
            notes = run_temperature_grid(firmware, recorder, "forc-temperature")
        recorder.write_info(plant.time_s, finished=True)
    finally:
        recorder.close()
    try:
        finish_bag(partial, out)
    except BagError as error:
        raise ValueError(str(error)) from None
    return ExperimentResult(out, plant.time_s, notes)
