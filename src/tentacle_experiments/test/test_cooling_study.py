"""
The cooling study's measures, on synthetic branches and a plant variant.

Where a branch reaches strain 1.0 is read the same way off the plant and off a measured table,
and a plant variant keeps fig. 2.17a whatever its heat loss.
"""

import math

import numpy as np
import pytest

from tentacle_experiments.cooling_study import (FIG_2_17A_C, crossing_ratio,
                                                measured_crossing_ratios, variant)
from tentacle_experiments.plant_fidelity import steady_temperature_c
from tentacle_model.bench import load_bench_params

MS_C, MF_C, AMBIENT_C = 50.0, 30.0, 20.0


def cosine_cooling(temperature_c: np.ndarray, cold: float, hot: float) -> np.ndarray:
    progress = np.clip((MS_C - temperature_c) / (MS_C - MF_C), 0.0, 1.0)
    austenite = 0.5 * (1.0 + np.cos(np.pi * progress))
    return cold + (hot - cold) * austenite


def expected_ratio(share: float) -> float:
    at_share = MS_C - (MS_C - MF_C) * math.acos(2.0 * share - 1.0) / math.pi
    mid = 0.5 * (MS_C + MF_C)
    return (at_share - AMBIENT_C) / (mid - AMBIENT_C)


def test_the_crossing_ratio_of_a_cosine_branch_is_the_analytic_one():
    temperature = np.linspace(70.0, AMBIENT_C, 5001)
    strain = cosine_cooling(temperature, 0.9, 1.6)
    excess, mid, ratio = crossing_ratio(temperature, strain, AMBIENT_C, 0.14)
    assert mid == pytest.approx(20.0, abs=0.02)
    assert ratio == pytest.approx(expected_ratio(0.14), abs=1e-3)
    assert excess == pytest.approx(ratio * mid, rel=1e-9)


def test_a_measured_table_is_read_from_its_cooling_branch_with_a_tensile_strain(tmp_path):
    # Flexinol's files: heating then cooling, a tensile strain that falls on heating
    heating = np.linspace(AMBIENT_C, 70.0, 300)
    cooling = heating[::-1]
    for mpa, cold in ((100, 0.043), (200, 0.046)):
        heated = cold * (1.0 - np.clip((heating - 35.0) / 30.0, 0.0, 1.0))
        cooled = cosine_cooling(cooling, cold, 0.0)  # 0 when hot, ``cold`` in martensite
        rows = np.column_stack((np.concatenate((heating, cooling)),
                                np.concatenate((heated, cooled)),
                                np.full(heating.size + cooling.size, float(mpa))))
        np.savetxt(tmp_path / f"filtered_data_{mpa}MPa.txt", rows,
                   header="Temperature Strain Stress", comments="")
    ratios = measured_crossing_ratios(tmp_path, 0.14)
    assert sorted(ratios) == [100, 200]
    for ratio in ratios.values():
        assert ratio == pytest.approx(expected_ratio(0.14), abs=2e-3)


def test_a_variant_keeps_fig_2_17a_through_the_firmwares_cut(tmp_path):
    # At a third of the shipped heat loss the bisection passes through circuits that heat the
    # wire past the firmware's cut; the variant still reads 40.7 degC at 6.1 % duty.
    path = variant(0.8, folder=tmp_path)
    params = load_bench_params(path)
    assert params.thermal.convection_factor == 0.8
    shipped = load_bench_params()
    assert params.electrical.circuit_resistance_ohm > shipped.electrical.circuit_resistance_ohm
    assert steady_temperature_c(path) == pytest.approx(FIG_2_17A_C, abs=0.1)
