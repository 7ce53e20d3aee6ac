"""
The tentacle's control pieces without ROS.

The tentacle's control pieces without ROS: references (eq. 4.5), the antagonistic mapping
(eq. 4.2), and the thermal guard of the recommended controller.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from tentacle_control.antagonistic import AntagonisticPid, GuardedAntagonisticPid, PairThermals
from tentacle_control.pid import Pid
from tentacle_control.references import ReferenceError
from tentacle_control.schedule import axis_phase, control_slot
from tentacle_control.tentacle_references import AXES, parse_tentacle_reference
from tentacle_control.thermal_guards import LumpedHeater


def test_sway_and_incremental_references_drive_one_group_and_hold_the_other_at_zero():
    sway = parse_tentacle_reference("sway:x:-25:25", lead_s=10.0, hold_s=20.0, switches=4)
    assert np.degrees(sway.values(5.0)).round(6).tolist() == [-25, 0, -25, 0, -25, 0]
    assert np.degrees(sway.values(15.0))[0] == pytest.approx(25.0)
    assert np.degrees(sway.values(35.0))[0] == pytest.approx(-25.0)
    assert sway.duration_s == 10.0 + 4 * 20.0
    steps = parse_tentacle_reference("incremental:y:-30:30:10", lead_s=5.0, hold_s=10.0)
    assert np.degrees(steps.levels_rad).round(6).tolist() == [-30, -20, -10, 0, 10, 20, 30]
    assert np.degrees(steps.values(60.0))[1::2].round(6).tolist() == [30, 30, 30]
    assert steps.values(60.0)[0::2].tolist() == [0.0, 0.0, 0.0]


def test_conical_reference_is_eq_4_5_with_the_middle_section_in_opposite_phase():
    cone = parse_tentacle_reference("conical:20:60", lead_s=0.0, hold_s=60.0)
    beta = math.radians(20.0)
    for t in (0.0, 7.0, 15.0, 40.0):
        wt = 2 * math.pi * t / 60.0
        v = cone.values(t)
        assert v[0] == pytest.approx(math.atan(-math.tan(beta) * math.sin(wt)))
        assert v[1] == pytest.approx(math.asin(math.sin(beta) * math.cos(wt)))
        assert v[2] == pytest.approx(-v[0]) and v[3] == pytest.approx(-v[1])
        assert v[4] == 0.0 and v[5] == 0.0


@pytest.mark.parametrize("spec,match", [("sway:z:-25:25", "x or y"), ("sway:x:-35:25", "beyond"),
                                        ("steps:x:-25:25", "sway:x:-25:25"),
                                        ("conical:40:60", "beyond"), ("conical:20:0", "PERIOD"),
                                        ("incremental:x:-30:30:-10", "STEP"),
                                        ("spiral:1", "unknown kind")])
def test_bad_tentacle_references_are_refused_with_the_spec_quoted(spec, match):
    with pytest.raises(ReferenceError, match=match):
        parse_tentacle_reference(spec)


def test_antagonistic_mapping_adds_and_subtracts_around_kff_and_clamps():
    law = AntagonisticPid(Pid(2.0, 0.0, 0.0, u_clamp_max=1.0, u_clamp_min=-1.0), k_ff=0.2,
                          duty_max=0.8)
    c = law.step(0.1, 0.025)  # u = 0.2
    assert (c.duty_a, c.duty_b, c.saturated) == (pytest.approx(0.4), pytest.approx(0.0), False)
    c = law.step(0.5, 0.025)  # u = 1.0: A clamps at 0.8, B at 0
    assert (c.duty_a, c.duty_b, c.saturated) == (pytest.approx(0.8), 0.0, True)
    c = law.step(float("nan"), 0.025)  # Pid's safe command: both at K_ff
    assert (c.duty_a, c.duty_b) == (pytest.approx(0.2), pytest.approx(0.2))
    with pytest.raises(ValueError, match="k_ff"):
        AntagonisticPid(Pid(1.0, 0.0, 0.0), k_ff=0.9, duty_max=0.8)


def test_lumped_heater_is_exact_for_constant_power_and_caps_before_its_limit():
    heater = LumpedHeater(heat_capacity_j_k=1.0, conductance_w_k=0.1, ambient_c=20.0, limit_c=60.0,
                          settle_s=2.0)
    heater.predict(2.0, 10.0)
    assert heater.temperature_c == pytest.approx(20.0 + 20.0 * (1 - math.exp(-1.0)))
    # At the limit only the steady loss is allowed: 0.1 W/K x 40 K = 4 W of 10 W.
    heater.temperature_c = 60.0
    assert heater.ceiling(10.0) == pytest.approx(0.4)
    assert heater.apply(0.9, 10.0) == pytest.approx(0.4) and heater.events == 1
    assert heater.apply(0.9,
                        10.0) == pytest.approx(0.4) and heater.events == 1  # one event per episode
    with pytest.raises(ValueError):
        LumpedHeater(1.0, 0.1, 20.0, 10.0)


def test_guarded_pair_keeps_its_estimates_under_the_limits_however_hard_the_pid_pushes():
    def heater(limit):
        return LumpedHeater(2.0, 0.1, 22.0, limit, 2.0)
    law = GuardedAntagonisticPid(Pid(50.0, 0.0, 0.0, u_clamp_max=1.0, u_clamp_min=-1.0), 0.2, 1.0,
                                 PairThermals(wire_power_w=9.0, mosfet_power_w=3.0),
                                 (heater(75.0), heater(75.0)), (heater(65.0), heater(65.0)))
    for _ in range(4000):  # 100 s of full demand on spring A
        c = law.step(1.0, 0.025)
    assert law.wires[0].temperature_c < 75.0 + 0.5 and law.mosfets[0].temperature_c < 65.0 + 0.5
    assert 0.0 < c.duty_a < 1.0 and c.saturated
    assert law.cap_events >= 1


def test_the_six_axes_step_at_40_hz_each_but_never_all_on_one_sample():
    period_ns, sample_ns = 25_000_000, 10_000_000  # 40 Hz control on 100 Hz samples
    # 10 s from an arbitrary epoch
    stamps = 1_765_000_000_123_456_789 + sample_ns * np.arange(1000)
    steps = np.zeros((len(AXES), len(stamps)), bool)
    for row, axis in enumerate(AXES):
        slots = [control_slot(int(t), period_ns,
                              round(axis_phase(axis) * period_ns)) for t in stamps]
        steps[row, 1:] = np.diff(slots) != 0
    assert all(abs(count - 400) <= 1 for count in steps.sum(axis=1))  # 40 Hz over 10 s
    assert steps.sum(axis=0).max() <= 3  # the thesis's single loop would step all six together
    # After a gap, and after the driver restarts on an earlier clock, the first sample steps.
    last = control_slot(int(stamps[-1]), period_ns, 0)
    assert control_slot(int(stamps[-1]) + sample_ns // 2, period_ns,
                        0) == last  # same period: no step
    assert control_slot(int(stamps[-1]) + 2 * period_ns, period_ns, 0) != last
    assert control_slot(int(stamps[0]), period_ns, 0) != last


def test_the_axis_loop_steps_once_per_period_at_its_phase_and_clamps_the_reference():
    from tentacle_control.axis_loop import AxisLoop
    loop = AxisLoop(AntagonisticPid(Pid(1.2, 0.0, 0.0, u_clamp_max=0.6, u_clamp_min=-0.6), 0.25,
                                    0.6),
                    rate_hz=40.0, phase=0.5, limit_rad=math.radians(30.0))
    assert loop.step(0.0, 0) is None  # no reference yet
    assert loop.set_reference(math.radians(50.0)) == pytest.approx(math.radians(30.0))
    period = 25_000_000
    stepped = [loop.step(0.0,
                         k * 5_000_000) is not None for k in range(12)]  # 200 Hz samples, 60 ms
    # Slots start at phase 12.5 ms: samples 0 (slot -1), 15 and 40 ms (slots 0 and 1) step.
    assert stepped == [True, False, False, True, False, False, False, False, True, False, False,
                       False]
    command, _ = loop.step(0.0, 3 * period)
    assert command.duty_a > command.duty_b  # positive error: spring A pulls
    assert loop.step(math.nan, 4 * period) is None


def test_the_gentle_start_warms_with_the_pid_held_then_leashes_the_reference_then_hands_over():
    from tentacle_control.axis_loop import START_PULL_DUTY, AxisLoop
    loop = AxisLoop(AntagonisticPid(Pid(3.0, 1.0, 0.5, u_clamp_max=0.8, u_clamp_min=-0.8), 0.2,
                                    0.8),
                    rate_hz=40.0, phase=0.0, limit_rad=math.radians(30.0), start_warm_s=10.0)
    loop.set_reference(0.0)
    on_stop = math.radians(30.0)
    second = 1_000_000_000
    warming, _ = loop.step(on_stop, 0)
    # K_ff only: no error while warming
    assert warming.duty_a == warming.duty_b == pytest.approx(0.2)
    warming, _ = loop.step(on_stop - 0.01, 5 * second)  # a fall while warming: no derivative kick
    assert warming.duty_a == warming.duty_b == pytest.approx(0.2)
    pulling, _ = loop.step(on_stop, 11 * second)
    assert pulling.duty_b - pulling.duty_a == pytest.approx(2.0
                                                            * START_PULL_DUTY)  # the leash's pull
    still, _ = loop.step(on_stop, 12 * second)
    assert still.duty_b - still.duty_a == pytest.approx(2.0
                                                        # nothing wound up on the stop
                                                        * START_PULL_DUTY)
    near = loop.leash_rad / 2.0
    loop.step(near, 13 * second)
    assert loop.started  # near the reference: the PID takes over, integrating
    first, _ = loop.step(near, 14 * second)
    later, _ = loop.step(near, 15 * second)
    assert later.duty_b - later.duty_a > first.duty_b - first.duty_a > 0.0
    loop.stale()  # a gap in the samples: the PID forgets, the start is not run again
    assert loop.started and loop.law.pid.i_term == 0.0


def test_the_guard_reads_a_users_file_and_an_identified_model_and_refuses_a_bad_one(tmp_path):
    import shutil

    import yaml

    from tentacle_control.thermal_guards import DEFAULT_TENTACLE_GUARD, ChannelGuardModel
    from tentacle_model.parameters import ParameterError
    from tentacle_model.thermal import ThermalModel
    model = ChannelGuardModel.load()
    thermal = ThermalModel.load(DEFAULT_TENTACLE_GUARD.parent / "thermal_tentacle_spring.json")
    assert model.wire_heat_capacity_j_k == thermal.heat_capacity_j_k and model.ambient_c \
        == thermal.ambient_c
    assert model.wire_conductance_w_k \
        == pytest.approx(float(thermal.conductance_w_k(thermal.l0_m)))
    facts = yaml.safe_load(DEFAULT_TENTACLE_GUARD.read_text())
    current = facts["supply_v"] / (facts["wire_resistance_ohm"] + facts["circuit_resistance_ohm"]
                                   + facts["mosfet"]["on_resistance_ohm"])
    resistance = facts["wire_resistance_ohm"] + facts["bench_circuit_resistance_ohm"]
    assert model.wire_full_power_w == pytest.approx(current**2 * resistance)
    shutil.copy(DEFAULT_TENTACLE_GUARD.parent / "thermal_tentacle_spring.json", tmp_path)
    facts["supply_v"] = -1.0
    (tmp_path / "guard.yaml").write_text(yaml.safe_dump(facts))
    with pytest.raises(ParameterError, match="supply_v"):
        ChannelGuardModel.load(tmp_path / "guard.yaml")
    facts["supply_v"], facts["thermal_model"] = 3.9, "missing.json"
    (tmp_path / "guard.yaml").write_text(yaml.safe_dump(facts))
    with pytest.raises(ValueError, match="missing.json"):
        ChannelGuardModel.load(tmp_path / "guard.yaml")


def test_no_controller_module_reads_the_virtual_plants_configuration():
    from pathlib import Path

    import tentacle_control
    # The plants and their parameter files live in these two modules
    # (tentacle_model/config/*.yaml).
    plant_readers = ("tentacle_model.bench", "tentacle_model.tentacle", "tentacle_model/config",
                     "load_tentacle_params", "load_bench_params", "TentaclePlant", "BenchPlant")
    sources = sorted(Path(tentacle_control.__file__).parent.glob("*.py"))
    assert len(sources) > 10
    for source in sources:
        text = source.read_text()
        found = [name for name in plant_readers if name in text]
        assert not found, f"{source.name} reads the plant's configuration: {found}"
