"""The tentacle's closed loop in one process, no DDS: the virtual tentacle read through the
firmware's Hall readout at its report rate, and the six axis loops built as the axis_controller
nodes build them (``tentacle_control.axis_law``) from a config/tentacle.yaml section. For tuning
and for the checks that need a closed loop (the weight-carrying spring's temperature); its
series have the layout of ``tentacle_experiment.tentacle_series``, so the same metrics apply.
Commands reach the plant at the next sample (the graph's are a few ms late: within noise here).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tentacle_control.axis_law import AxisSettings, build_loop
from tentacle_control.metrics import tentacle_metrics
from tentacle_control.schedule import axis_phase
from tentacle_control.tentacle_references import AXES, TentacleReference
from tentacle_model.hall import HallCalibration
from tentacle_model.tentacle import HallReadout, TentaclePlant, load_tentacle_params

from .progress import progress


def run_tentacle_in_process(reference: TentacleReference, section: dict, *, plant_params: Path | None = None,
                            overheat_c: float = 80.0, label: str = "tentacle (in-process)") -> dict:
    """Run ``reference`` under six axis loops of ``section``'s parameters; returns the series
    (``t``, ``angles`` (N, 6), ``status`` per axis, ``wire_c`` (N, 12), ``diagnostics``, ``senders``).
    An overheat event is a wire crossing ``overheat_c`` (the mock driver's count, at its default)."""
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
    for k in range(count):
        plant.advance(period)
        _, measured = readout.read(plant.hall_voltages())
        stamp_ns = int(round(t[k] * 1e9))
        for j, (axis, loop, target) in enumerate(zip(AXES, loops, reference.values(t[k]))):
            loop.set_reference(float(target))
            stepped = loop.step(float(measured[j]), stamp_ns)
            if stepped is not None:
                command = stepped[0]
                duties[2 * j], duties[2 * j + 1] = command.duty_a, command.duty_b
                for key, value in (("t", t[k]), ("reference", loop.reference), ("duty_a", command.duty_a),
                                   ("duty_b", command.duty_b)):
                    status[axis][key].append(value)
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
