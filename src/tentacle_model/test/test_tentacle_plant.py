"""The virtual tentacle: stability with and without the K_ff offset, actuation, limits, MOSFETs."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from tentacle_model.parameters import ParameterError
from tentacle_model.tentacle import (DEFAULT_TENTACLE_PARAMETERS, TentaclePlant,
                                     load_tentacle_params)


def run(plant: TentaclePlant, duties, seconds: float) -> TentaclePlant:
    plant.set_duties(duties)
    plant.advance(seconds)
    return plant


def warmed_at(duty: float, seconds: float = 60.0) -> TentaclePlant:
    """Heat every spring at ``duty`` with the joints held straight, as K_ff does under control."""
    plant = TentaclePlant()
    plant.set_duties(np.full(12, duty))
    for _ in range(int(seconds / 0.1)):
        plant.advance(0.1)
        plant.theta[:] = 0.0
        plant.omega[:] = 0.0
    return plant


def test_zero_is_unstable_cold_and_at_the_controllers_k_ff():
    cold = TentaclePlant()
    cold.theta[0] = 0.01
    run(cold, np.zeros(12), 3.0)
    assert cold.angles_rad()[0] == pytest.approx(math.radians(30.0))  # falls onto its stop
    # Released 0.6° off straight, a pair warm at the controllers' K_ff still lets gravity and the
    # springs' pull onto the joint win (the controller closes the loop, §4.2).
    warm = warmed_at(0.2)
    warm.theta[0] = 0.01
    run(warm, np.full(12, 0.2), 30.0)
    assert abs(math.degrees(warm.angles_rad()[0])) > 5.0
    assert 1.3 < 0.25 * warm.currents_on_a()[0] < 2.5  # ≈ 2 A at a quarter duty (§4.1)


def test_differential_heating_bends_toward_the_heated_spring_and_stops_at_30_degrees():
    plant = run(TentaclePlant(), np.full(12, 0.25), 40.0)
    duties = np.full(12, 0.25)
    duties[0], duties[1] = 0.35, 0.15  # x1: A hotter
    duties[2], duties[3] = 0.15, 0.35  # y1: B hotter
    run(plant, duties, 20.0)
    x1, y1 = np.degrees(plant.angles_rad()[:2])
    assert 8.0 < x1 <= 30.0 and -30.0 <= y1 < -8.0
    duties[0], duties[1] = 0.6, 0.0
    run(plant, duties, 20.0)
    assert np.degrees(plant.angles_rad()[0]) == pytest.approx(30.0)


def test_bending_one_axis_shortens_the_orthogonal_pair_whose_pull_then_destabilises_it():
    plant = TentaclePlant()
    before = plant.extensions_m()
    plant.theta[1] = math.radians(20.0)  # y1
    after = plant.extensions_m()
    assert after[0] < before[0] and after[1] < before[1]  # x1's springs, at r = 0 about y1
    assert after[0] - before[0] == pytest.approx(after[1] - before[1])
    # So at a small tilt of y1 the pull of x1's springs pushes it further: their lengths fall
    # as y1 grows, and each tension F does work -F dL/dθ > 0 along the tilt.
    plant.theta[1] = 1e-3
    _, d_length = plant.spring_geometry()
    assert d_length[0, 1] < 0.0 and d_length[1, 1] < 0.0


def test_the_springs_torque_is_the_virtual_work_of_their_lengths():
    plant = TentaclePlant()
    plant.theta[:] = np.radians([7.0, -4.0, 3.0, 5.0, -6.0, 2.0])
    length, d_length = plant.spring_geometry()
    step = 1e-6
    for axis in (0, 1, 4):
        plant.theta[axis] += step
        ahead, _ = plant.spring_geometry()
        plant.theta[axis] -= step
        channels = slice(4 * (axis // 2), 4 * (axis // 2) + 4)
        numeric = (ahead - length)[channels] / step
        assert d_length[channels, axis % 2] == pytest.approx(numeric, rel=1e-4, abs=1e-9)
    # Straight, each spring's own lever is the attachment radius: r (F_A - F_B).
    plant.theta[:] = 0.0
    _, d_length = plant.spring_geometry()
    assert d_length[0, 0] == pytest.approx(-plant.params.sections.spring_arm_m)
    assert d_length[2, 1] == pytest.approx(-plant.params.sections.spring_arm_m)


def test_mosfets_heat_and_their_limit_is_counted():
    plant = TentaclePlant()
    run(plant, np.full(12, 0.9), 60.0)
    assert plant.mosfet_c.max() > plant.params.mosfet.limit_c
    assert plant.mosfet_limit_events == 12
    run(plant, np.zeros(12), 5.0)
    assert plant.mosfet_limit_events == 12  # an event per crossing, not per step


def test_a_bad_parameter_file_names_the_key(tmp_path):
    data = yaml.safe_load(DEFAULT_TENTACLE_PARAMETERS.read_text())
    data["sections"]["spring_arm_m"] = -1.0
    path = tmp_path / "t.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ParameterError, match="spring_arm_m"):
        load_tentacle_params(path)


def test_tip_kinematics_straight_bent_and_opposite_sections():
    from tentacle_model.tentacle import tip_positions_m
    straight = tip_positions_m(np.zeros(6), 0.06)
    assert straight[0] == pytest.approx([0.0, 0.0, 0.18])
    bent = tip_positions_m(np.radians([0, 90, 0, 0, 0, 0]),
                           0.06)  # y1 = 90 deg: the chain lies along +x
    assert bent[0] == pytest.approx([0.18, 0.0, 0.0], abs=1e-12)
    opposite = tip_positions_m(np.radians([10, 0, -10, 0, 0, 0]), 0.06)[0]
    assert opposite[0] == pytest.approx(0.0, abs=1e-12) and opposite[2] < 0.18


def test_tentacle_time_keeps_driver_time_at_an_odd_sample_rate():
    plant = TentaclePlant()
    for _ in range(330):
        plant.advance(1.0 / 33.0)
    assert abs(plant.time_s - 10.0) < plant.params.simulation.thermal_step_s


def test_a_real_tentacle_gets_the_virtual_hall_calibration_only_by_name(tmp_path):
    from tentacle_model.documents import VIRTUAL_FILE as VIRTUAL_CALIBRATION
    from tentacle_model.hall import HallCalibration

    shipped = HallCalibration.load(None)
    assert HallCalibration.for_driver("", virtual_plant=True) == shipped  # the mock's default
    assert HallCalibration.for_driver(VIRTUAL_CALIBRATION, virtual_plant=False) == shipped
    with pytest.raises(ParameterError, match="calibrate-hall.*hall_calibration_file:=virtual"):
        HallCalibration.for_driver("", virtual_plant=False)
    with pytest.raises(ParameterError, match="missing.json"):
        HallCalibration.for_driver(str(tmp_path / "missing.json"), virtual_plant=False)
