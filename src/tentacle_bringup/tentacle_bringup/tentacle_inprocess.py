"""The tentacle's closed loop in one process, no DDS: the virtual tentacle read through the
firmware's Hall readout at its report rate, and the six axis loops built as the axis_controller
nodes build them (``tentacle_control.axis_law``) from a config/tentacle.yaml section. For tuning
and for the checks that need a closed loop (the weight-carrying spring's temperature); its
series have the layout of ``tentacle_experiment.tentacle_series``, so the same metrics apply.
Commands reach the plant at the next sample (the graph's are a few ms late: within noise here),
or, with ``LateCommands``, some of them later, as a loaded machine's graph delivers them: what a
controller must survive in real time (benchmarks/tentacle_robustness.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tentacle_control.axis_law import AxisSettings, build_loop
from tentacle_control.metrics import tentacle_metrics
from tentacle_control.schedule import axis_phase
from tentacle_control.tentacle_references import AXES, TentacleReference
from tentacle_model.hall import HallCalibration
from tentacle_model.tentacle import HallReadout, TentaclePlant, load_tentacle_params

from .progress import progress


@dataclass(frozen=True)
class LateCommands:
    """A share of the axis commands reaches the plant up to ``max_late_s`` late (uniform), drawn
    from ``seed``: the graph's latency tail on a loaded machine, reproducible."""

    share: float = 0.2
    max_late_s: float = 0.06
    seed: int = 1

    def __post_init__(self) -> None:
        if not (0.0 <= self.share <= 1.0 and self.max_late_s >= 0.0):
            raise ValueError("LateCommands: share in [0, 1], max_late_s >= 0")


def run_tentacle_in_process(reference: TentacleReference, section: dict, *, plant_params: Path | None = None,
                            overheat_c: float = 80.0, label: str = "tentacle (in-process)",
                            late: LateCommands | None = None) -> dict:
    """Run ``reference`` under six axis loops of ``section``'s parameters; returns the series
    (``t``, ``angles`` (N, 6), ``status`` per axis, ``wire_c`` (N, 12), ``diagnostics``, ``senders``).
    An overheat event is a wire crossing ``overheat_c`` (the mock driver's count, at its default).
    ``late``: some commands arrive late (``LateCommands``)."""
    plant = TentaclePlant(load_tentacle_params(plant_params))
    period = 1.0 / plant.params.sample_rate_hz
    readout = HallReadout(plant.params, HallCalibration.load(None), period)
    settings, gains = AxisSettings.from_section(section)
    loops = [build_loop(settings, gains, axis_phase(axis)) for axis in AXES]
    count = int(round(reference.duration_s / period))
    t = np.arange(1, count + 1) * period
    angles = np.empty((count, len(AXES)))
    wire_c = np.empty((count, 2 * len(AXES)))
    status = {axis: {"t": [], "reference": [], "duty_a": [], "duty_b": []} for axis in AXES}
    duties = np.zeros(2 * len(AXES))
    rng = np.random.default_rng(late.seed if late else 0)
    max_late = int(round(late.max_late_s / period)) if late else 0
    pending: list[tuple[int, int, float, float]] = []  # (sample it lands on, axis, duty_a, duty_b)
    last_landing = [0] * len(AXES)  # one axis's commands arrive in order (one DDS writer)
    for k in range(count):
        plant.advance(period)
        _, measured = readout.read(plant.hall_voltages())
        stamp_ns = int(round(t[k] * 1e9))
        for j, (axis, loop, target) in enumerate(zip(AXES, loops, reference.values(t[k]))):
            loop.set_reference(float(target))
            stepped = loop.step(float(measured[j]), stamp_ns)
            if stepped is not None:
                command = stepped[0]
                delay = int(rng.integers(0, max_late + 1)) if late and rng.random() < late.share else 0
                last_landing[j] = max(k + delay, last_landing[j])
                pending.append((last_landing[j], j, command.duty_a, command.duty_b))
                for key, value in (("t", t[k]), ("reference", loop.reference), ("duty_a", command.duty_a),
                                   ("duty_b", command.duty_b)):
                    status[axis][key].append(value)
        landed = [c for c in pending if c[0] <= k]  # each axis's in the order it sent them
        pending = [c for c in pending if c[0] > k]
        for _, j, duty_a, duty_b in landed:
            duties[2 * j], duties[2 * j + 1] = duty_a, duty_b
        plant.set_duties(duties)
        angles[k] = measured
        wire_c[k] = plant.wire_temperatures_c()
        if k % 1000 == 0:
            progress(label, k / count)
    progress(label, 1.0)
    hot = wire_c >= overheat_c
    overheats = int(np.sum(hot[0]) + np.sum(hot[1:] & ~hot[:-1]))
    return {"t": t, "angles": angles, "wire_c": wire_c, "senders": [f"/{axis}_loop" for axis in AXES],
            "status": {axis: {key: np.asarray(values) for key, values in s.items()} for axis, s in status.items()},
            "diagnostics": {"mosfet_limit_events": str(plant.mosfet_limit_events), "overheat_events": str(overheats),
                            "max_wire_temperature_c": f"{float(wire_c.max()):.2f}"}}


def in_process_metrics(reference: TentacleReference, section: dict, **kwargs) -> dict:
    """``tentacle_metrics`` of an in-process run (no latency: there is no graph)."""
    return tentacle_metrics(run_tentacle_in_process(reference, section, **kwargs), reference)
