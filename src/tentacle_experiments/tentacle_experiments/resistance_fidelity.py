"""
The plant-fidelity table's resistance rows: fig. 2.5 and §2.1.2 for the bench's spring.

What the thesis says of the strain–resistance relation (a hysteresis loop, one per load) held to
the virtual bench's wire on a slow duty staircase up and down; ``plant_fidelity`` puts the rows in
its full table.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from tentacle_model.bench import BenchPlant, load_bench_params

from .fidelity_row import Row


def resistance_loop(load_n: float, params_file: Path | None = None,
                    dwell_s: float = 25.0) -> np.ndarray:
    """Return (strain, wire resistance) at the end of each hold of a duty staircase up and down."""
    plant = BenchPlant(load_bench_params(params_file, load_n=load_n))
    points = []
    for duty in list(np.linspace(0.0, 0.15, 16)) + list(np.linspace(0.15, 0.0, 16)):
        plant.set_duty(float(duty))
        plant.advance(dwell_s)
        points.append((plant.strain, plant.wire_resistance_ohm))
    return np.array(points)


def resistance_rows(params_file: Path | None = None) -> list[Row]:
    """
    Fig. 2.5 and §2.1.2 for the spring: strain against resistance is a loop, one per load.

    The loop's width is the resistance apart on the two branches at mid-stroke; the load's mark
    is the heating branch's resistance at mid-stroke moving between 2.0 and 3.0 N.
    """
    def at_mid(points: np.ndarray) -> tuple[float, float]:
        mid = 0.5 * (points[:, 0].min() + points[:, 0].max())
        up, down = points[:16], points[16:][::-1]
        return (float(np.interp(mid, up[:, 0], up[:, 1])),
                float(np.interp(mid, down[:, 0], down[:, 1])))
    loops = {load: at_mid(resistance_loop(load, params_file)) for load in (2.0, 2.5, 3.0)}
    width_mohm = 1e3 * abs(loops[2.5][0] - loops[2.5][1])
    shift_mohm = 1e3 * abs(loops[3.0][0] - loops[2.0][0])
    return [Row("strain against resistance, heating vs cooling at mid-stroke",
                "a hysteresis loop (fig. 2.5, a wire)", f"{width_mohm:.2f} mOhm apart",
                width_mohm > 0.05),
            Row("... its heating branch at mid-stroke, 2.0 vs 3.0 N",
                "a distinct loop per load (§2.1.2)", f"{shift_mohm:.2f} mOhm apart",
                shift_mohm > 0.05)]
