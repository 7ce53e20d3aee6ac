"""
The thesis's identification programs played on the virtual bench, in this process, to bags.

Each program (``tentacle_control.identification_schedules``: its holds, defined once) plays
through the bench firmware on ``tentacle_model.bench.BenchPlant``
(``tentacle_driver.virtual_firmware``: the firmware core's filters, limits and cuts, at its
sample rate); the bag has the topics and types the driver publishes, stamped in device
time, plus ``/experiment/info`` (std_msgs/String, JSON: experiment, load, ambient) so that
identification knows the load. Firmware and plant run in this process (as the mock
driver steps them), which is what makes a 2-hour FORC campaign take seconds. The same programs
play through the node graph, on the mock driver or a real bench, by ``program_graph_run``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tentacle_bag import BagError, SampleWriter, finish_bag, set_aside
from tentacle_control.identification_schedules import (FORC_CURVES, Hold, Playback,
                                                       counts_from_s, program_holds,
                                                       program_slice, temperature_holds)
from tentacle_driver.protocol import SenseSettings, wire_resistance
from tentacle_driver.virtual_firmware import (VirtualFirmware, bench_firmware,
                                              play_program, step_bench)
from tentacle_model.bench import (SATURATION_DUTY, BenchParams, BenchPlant,
                                  DutyProgram)

from .progress import progress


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
    for sample in play_program(firmware, program, hold, lambda name, fields: record_frame(
            recorder, name, fields)):
        recorder.sample(firmware.plant, command[0], sample)
        command[0] = None
        if on_sample is not None:
            on_sample(firmware.plant)
    progress(label, 1.0)


def record_frame(recorder: SampleWriter, name: str, fields: dict) -> None:
    """Write a firmware frame that a driver publishes besides the samples (RESISTANCE)."""
    if name == "resistance":
        recorder.resistance(fields["t_us"] * 1e-6, *wire_resistance(fields))


def run_temperature_grid(firmware: VirtualFirmware, recorder: SampleWriter, label: str,
                         holds: list[Hold] | None = None) -> dict:
    """Appendix D: PI on the (drifting) thermocouple to each grid temperature (``holds``)."""
    plant = firmware.plant
    playback = Playback(temperature_holds() if holds is None else holds)
    period = 1.0 / plant.params.sensors.sample_rate_hz
    true_t: list[float] = []
    setpoints: list[float] = []
    sample = step_bench(firmware, 0.0)
    for n in range(int(round(playback.duration_s / period))):
        duty = playback.step(n * period, sample.thermocouple_c)
        if duty is None:
            break
        sample = step_bench(firmware, duty, lambda name, fields: record_frame(
            recorder, name, fields))
        recorder.sample(plant, duty, sample)
        target = playback.holds[playback.hold_index].target_c
        if target is not None:
            true_t.append(plant.temperature_c)
            setpoints.append(target)
        if n % 400 == 0:
            progress(label, n * period / playback.duration_s)
    progress(label, 1.0)
    return temperature_grid_notes(np.array(true_t), np.array(setpoints), period)


def temperature_grid_notes(true_c: np.ndarray, setpoints_c: np.ndarray, period_s: float) -> dict:
    """How far the wire's true temperature strayed from the grid the thermocouple was held on."""
    # Unintended reversals: the true temperature turning while the setpoint is held.
    d = np.diff(true_c)
    held = np.diff(setpoints_c) == 0
    turns = np.count_nonzero((np.sign(d[1:]) * np.sign(d[:-1])
                              < 0) & held[1:] & (np.abs(d[1:]) > 1e-4))
    settled = np.abs(true_c - setpoints_c)
    return {"max_setpoint_error_true_c": float(np.max(settled[-int(10 / period_s):]))
            if settled.size else 0.0,
            "true_temperature_reversals_while_holding": int(turns)}


def run_experiment(name: str, params: BenchParams, out: Path,
                   saturation_duty: float = SATURATION_DUTY,
                   hold_scale: float = 1.0, *, curves: int = FORC_CURVES,
                   start_at_s: float = 0.0, stop_at_s: float | None = None,
                   campaign: str = "", plant: BenchPlant | None = None,
                   sense: SenseSettings = SenseSettings()) -> ExperimentResult:
    """
    Run experiment ``name`` into the bag directory ``out`` (created; must not exist).

    ``saturation_duty``: the duty that saturates this bench's spring, ``hold_scale``: how many
    times slower than the thesis's spring it settles (the programs are written for that spring,
    SATURATION_DUTY and its ~7 s time constant, and scaled to these); ``curves``: forc's reversal
    curves per branch. ``start_at_s`` (a hold's start) and ``stop_at_s``: one piece of the
    program, as a campaign cut and resumed records it; ``campaign`` names the campaign it belongs
    to (default: a new one); ``plant``: the plant to play it on (default: a fresh one of
    ``params``), so that a resumed piece continues on the spring and battery the cut one left.
    A piece that stops early is marked unfinished. ``sense``: the firmware's self-sensing, as the
    drivers' self_sensing sets it (the bag then has /bench/resistance).
    """
    holds = program_holds(name, saturation_duty, hold_scale, curves=curves)
    piece = program_slice(holds, start_at_s, stop_at_s)
    partial = out.with_name(out.name + ".partial")
    if partial.exists():
        set_aside(partial)
    info = {"experiment": name, "load_n": params.load.force_n,
            "ambient_c": params.environment.ambient_c,
            "saturation_duty": saturation_duty, "hold_scale": hold_scale,
            **({"curves": curves} if name == "forc" else {}),
            "duration_s": sum(hold.seconds for hold in holds), "start_at_s": start_at_s,
            "counts_from_s": counts_from_s(holds, start_at_s),
            "campaign": campaign or f"{name}-in-process-{time.time_ns()}",
            "source": "virtual bench (tentacle_model.bench through "
                      "tentacle_driver.virtual_firmware)",
            "finished": False}
    plant = BenchPlant(params) if plant is None else plant
    firmware = bench_firmware(plant, sense=sense)
    recorder = SampleWriter(partial, info, self_sensing=sense.enabled)
    notes: dict = {}
    try:
        program = None if name == "forc-temperature" else [(h.duty, h.seconds) for h in piece]
        if name == "thermal-pulses":
            peak = [plant.temperature_c]

            def track_peak(p: BenchPlant) -> None:
                peak[0] = max(peak[0], p.temperature_c)
            run_program(firmware, program, recorder, name, on_sample=track_peak)
            notes = {"peak_true_temperature_c": round(peak[0], 2)}
        elif program is not None:
            run_program(firmware, program, recorder, name)
        else:
            notes = run_temperature_grid(firmware, recorder, "forc-temperature", piece)
        played = start_at_s + sum(hold.seconds for hold in piece)
        recorder.write_info(plant.time_s,
                            finished=played >= info["duration_s"] - 1e-6)
    finally:
        recorder.close()
    try:
        finish_bag(partial, out)
    except BagError as error:
        raise ValueError(str(error)) from None
    return ExperimentResult(out, plant.time_s, notes)
