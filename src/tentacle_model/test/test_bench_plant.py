"""Physics of the virtual bench: energy, saturation, loops, load shift, sensors, parameters."""

import dataclasses

import numpy as np
import pytest

from tentacle_model.bench import BenchPlant, load_bench_params
from tentacle_model.parameters import ParameterError, with_overrides
from tentacle_model.sma import GrainEnsemble, grain_thresholds


def plant(**kwargs):
    return BenchPlant(load_bench_params(**kwargs))


def settle(p, duty, seconds):
    p.set_duty(duty)
    p.advance(seconds)
    return p


def test_energy_balance_closes():
    p = plant()
    xi0, t0 = p.martensite_fraction, p.temperature_c
    for duty in (0.3, 0.08, 0.0, 0.12):
        settle(p, duty, 40.0)
    heat_capacity = p.wire.heat_capacity_j_k
    stored = heat_capacity * (p.temperature_c - t0)
    latent = p.wire.latent_j * (xi0 - p.martensite_fraction)  # M -> A absorbs
    balance = p.energy_in_j - p.energy_convected_j - stored - latent
    assert abs(balance) < 0.03 * p.energy_in_j


def test_saturation_at_zero_and_fifteen_percent_duty_at_2_5_n():
    cold = settle(plant(), 0.0, 60.0)
    assert cold.martensite_fraction == pytest.approx(1.0)
    hot = settle(plant(), 0.15, 300.0)
    assert hot.martensite_fraction == pytest.approx(0.0, abs=1e-6)
    assert 60.0 < hot.temperature_c < 70.0
    assert 0.85 < cold.strain < 0.95 and 1.55 < hot.strain < 1.65


def test_thermal_settling_is_tens_of_seconds():
    p = settle(plant(), 0.10, 300.0)
    final = p.temperature_c
    p = plant()
    p.set_duty(0.10)
    times = []
    for k in range(1200):
        p.advance(0.25)
        times.append((p.time_s, p.temperature_c))
    t95 = next(t for t, temp in times if abs(temp - final) < 0.05 * (final - 22.0))
    assert 20.0 < t95 < 60.0


def heating_then_cooling(p, duties, seconds=25.0):
    out = []
    for duty in duties:
        p.set_duty(duty)
        for _ in range(int(seconds / 0.5)):
            p.advance(0.5)
            out.append((p.temperature_c, p.strain))
    return np.array(out)


STRESS_2_5_N = load_bench_params().spring.shear_stress_pa(2.5)


def ramp(grains: GrainEnsemble, start_c: float, end_c: float, dwell_s: float = 5.0) -> float:
    """Take the grains from ``start_c`` to ``end_c`` at 0.5 K/s and hold; returns xi."""
    dt = 0.01
    steps = max(1, int(abs(end_c - start_c) / 0.5 / dt))
    for temperature in np.linspace(start_c, end_c, steps + 1)[1:]:
        grains.update(temperature, STRESS_2_5_N, dt)
    for _ in range(int(dwell_s / dt)):
        grains.update(end_c, STRESS_2_5_N, dt)
    return float(grains.xi[0])


def fresh_grains() -> GrainEnsemble:
    return GrainEnsemble(load_bench_params().transformation, 22.0, STRESS_2_5_N)


def test_major_branches_are_the_datasheet_branches_and_minor_loops_stay_inside():
    params = load_bench_params().transformation
    austenite, martensite = grain_thresholds(params)
    assert austenite.min() >= params.austenite_start_c and austenite.max() \
        <= params.austenite_finish_c
    assert martensite.min() >= params.martensite_finish_c and martensite.max() \
        <= params.martensite_start_c
    # Every grain transforms back below where it transformed; only the cold tail, where the
    # datasheet's branches overlap (Mf > As), holds grains without hysteresis.
    assert np.all(martensite <= austenite)
    assert np.all(austenite[martensite == austenite] < params.martensite_finish_c + 1.0)
    grains = fresh_grains()
    temps = np.arange(22.0, 80.0, 2.0)
    heating = np.array([ramp(grains, t - 2.0, t, dwell_s=1.0) for t in temps])
    cooling = np.array([ramp(grains, t + 2.0, t, dwell_s=1.0) for t in temps[::-1]])[::-1]
    assert np.all(np.diff(heating) <= 1e-9) and np.all(np.diff(cooling) <= 1e-9)  # monotone
    assert np.all(heating >= cooling
                  - 1e-9)                # the heating branch keeps more martensite
    assert heating[0] == pytest.approx(1.0) and cooling[-1] == pytest.approx(0.0, abs=1e-6)
    # A partial cycle 22 -> 40 -> 30 -> 45 stays between the major branches.
    grains = fresh_grains()
    for start, end in ((22.0, 40.0), (40.0, 30.0), (30.0, 45.0)):
        xi = ramp(grains, start, end, dwell_s=1.0)
        upper, lower = np.interp(end, temps, heating), np.interp(end, temps, cooling)
        assert lower - 1e-3 <= xi <= upper + 1e-3


def assert_follows_the_outer_branch(grains: GrainEnsemble, at_c: float) -> None:
    """
    Check that heated grains follow the outer branch.

    Heated on from ``at_c`` to 50 degC, the grains do what grains heated straight from cold
    do.
    """
    direct = fresh_grains()
    ramp(direct, 22.0, at_c)
    assert ramp(grains, at_c, 50.0) == pytest.approx(ramp(direct, at_c, 50.0), abs=1e-3)


def test_return_point_memory():
    """22 -> 40 -> 32 -> 40 degC returns to where it left, then follows the outer branch."""
    grains = fresh_grains()
    at_40 = ramp(grains, 22.0, 40.0)
    at_32 = ramp(grains, 40.0, 32.0)
    assert at_32 > at_40 + 0.01                             # the reversal did transform back
    assert ramp(grains, 32.0, 40.0) == pytest.approx(at_40, abs=1e-3)
    assert_follows_the_outer_branch(grains, 40.0)


def test_a_nested_loop_is_wiped_out_by_its_outer_one():
    grains = fresh_grains()
    at_44 = ramp(grains, 22.0, 44.0)
    for start, end in ((44.0, 30.0), (30.0, 40.0), (40.0, 34.0), (34.0, 40.0)):
        ramp(grains, start, end)
    assert ramp(grains, 40.0, 44.0) == pytest.approx(at_44, abs=1e-3)
    assert_follows_the_outer_branch(grains, 44.0)


def test_ten_cycles_between_two_temperatures_do_not_ratchet():
    grains = fresh_grains()
    ramp(grains, 22.0, 36.0)
    first_hot = ramp(grains, 36.0, 44.0)
    first_cold = ramp(grains, 44.0, 36.0)
    for _ in range(10):
        hot = ramp(grains, 36.0, 44.0)
        cold = ramp(grains, 44.0, 36.0)
    assert first_cold > first_hot + 2e-3                     # an open minor loop
    assert hot == pytest.approx(first_hot,
                                abs=1e-3) and cold == pytest.approx(first_cold, abs=1e-3)


def test_grains_transform_at_a_finite_rate():
    """
    Grains transform at a finite rate.

    Past its threshold a grain takes ~grain_switch_time_s: a step far above Af is not
    instant.
    """
    grains = fresh_grains()
    switch = load_bench_params().transformation.grain_switch_time_s
    grains.update(120.0, STRESS_2_5_N, switch)
    assert 0.2 < float(grains.xi[0]) < 0.5                   # e^-1 of the grains left
    grains.update(120.0, STRESS_2_5_N, 20 * switch)
    assert float(grains.xi[0]) < 1e-6


def test_a_full_cycle_returns_to_the_start():
    p = plant()
    start = p.strain
    heating_then_cooling(p, [0.2, 0.0], seconds=150.0)
    assert p.martensite_fraction == pytest.approx(1.0, abs=1e-3)
    assert p.strain == pytest.approx(start, abs=2e-3)


def test_higher_load_extends_the_spring_and_shifts_the_loop_to_higher_temperature():
    cold = {load: settle(plant(load_n=load), 0.0, 30.0).strain for load in (1.5, 2.5, 3.0)}
    assert cold[1.5] > cold[2.5] > cold[3.0]
    assert cold[1.5] <= 1.0  # 1.0-1.5 stays reachable at 1.5 N
    hot = {load: settle(plant(load_n=load), 0.2, 200.0).strain for load in (1.5, 3.0)}
    assert hot[1.5] >= 1.5 and hot[3.0] >= 1.5
    # At the same temperature, the loaded spring has transformed less.
    params = load_bench_params()
    light = GrainEnsemble(params.transformation, 22.0, params.spring.shear_stress_pa(1.5))
    heavy = GrainEnsemble(params.transformation, 22.0, params.spring.shear_stress_pa(3.0))
    for t in np.linspace(22, 45, 50):
        light.update(t, params.spring.shear_stress_pa(1.5), 0.5)
        heavy.update(t, params.spring.shear_stress_pa(3.0), 0.5)
    assert heavy.xi[0] > light.xi[0] + 0.1


def test_fast_heating_reads_lower_on_the_thermocouple_than_slow_heating():
    """Fig. 3.15: at 3.0 A the thermocouple lags the wire more than at 0.5 A."""
    def strain_at_reading(current_a, reading_c):
        p = plant()
        duty = current_a / p.current_on_a if p.current_on_a else 0.0
        p.set_duty(0.01)
        p.advance(0.05)
        duty = min(1.0, current_a / p.current_on_a)
        p.set_duty(duty)
        while p.thermocouple_raw_c < reading_c:
            p.advance(0.025)
        return p.strain
    assert strain_at_reading(3.0, 38.0) > strain_at_reading(0.5, 38.0) + 0.05


def test_sensor_imperfections():
    p = settle(plant(), 0.0, 5.0)
    readings = []
    for _ in range(400):
        p.advance(0.025)
        readings.append(p.thermocouple_raw_c)
    # The KMeter's 0.25 K steps and its noise (what the firmware averages is its own:
    # test_virtual_firmware)
    assert load_bench_params().sensors.thermocouple_resolution_c == 0.25
    assert np.allclose(np.round(np.array(readings) / 0.25) * 0.25, readings)
    assert 0.15 < np.std(readings) < 0.4
    # encoder: 8192 counts on a 25 mm wheel -> 0.0192 mm per count
    g = p.geometry
    assert g.displacement_m(1) == pytest.approx(0.025 * 2 * np.pi / 8192)
    # battery sags under load
    idle = p.battery_terminal_v
    settle(p, 0.5, 0.5)
    assert p.battery_terminal_v < idle - 0.01


def test_parameter_file_errors_name_file_and_key(tmp_path):
    with pytest.raises(ParameterError, match="not found"):
        load_bench_params(tmp_path / "missing.yaml")
    text = (load_bench_params.__globals__["DEFAULT_BENCH_PARAMETERS"]).read_text()
    bad = tmp_path / "bad.yaml"
    bad.write_text(text.replace("wire_diameter_m: 0.5e-3", "wire_diameter_m: -1"))
    with pytest.raises(ParameterError, match=r"bad.yaml: spring.wire_diameter_m: -1.0 is below"):
        load_bench_params(bad)
    bad.write_text(text.replace("ambient_c: 22.0", "ambient_c: 22.0\n  humidity: 3"))
    with pytest.raises(ParameterError, match="unknown key"):
        load_bench_params(bad)
    bad.write_text("version: [")
    with pytest.raises(ParameterError, match="not valid YAML"):
        load_bench_params(bad)
    with pytest.raises(ParameterError, match="load.force_n"):
        load_bench_params(load_n=-3.0)


def test_overrides_replace_nested_values():
    params = with_overrides(load_bench_params(),
                            **{"load.force_n": 3.0, "environment.ambient_c": 30})
    assert params.load.force_n == 3.0 and params.environment.ambient_c == 30.0
    assert dataclasses.is_dataclass(params)


@pytest.mark.parametrize("rate_hz", [40.0, 100.0, 33.0])
def test_plant_time_keeps_driver_time_at_any_sample_rate(rate_hz):
    """
    Plant time keeps driver time at any sample rate.

    40 Hz (2.5 substeps a period), 100 Hz (whole) and 33 Hz (an odd period): over 60 s of
    periods the plant lives 60 s, within one substep, and its heat input follows.
    """
    p = plant()
    p.set_duty(0.05)
    periods = int(60.0 * rate_hz)
    for _ in range(periods):
        p.advance(1.0 / rate_hz)
    substep = p.params.simulation.substep_s
    assert abs(p.time_s - periods / rate_hz) < substep
    reference = plant()
    reference.set_duty(0.05)
    reference.advance(60.0)
    assert p.energy_in_j == pytest.approx(reference.energy_in_j, rel=substep / 60.0 + 1e-6)


def test_substep_clock_refuses_a_bad_duration():
    from tentacle_model.clock import SubstepClock
    clock = SubstepClock(0.01)
    assert [clock.substeps(0.025) for _ in range(4)] == [2, 3, 2, 3]
    assert clock.substeps(0.004) == 0 and clock.owed_s == pytest.approx(0.004)
    for bad in (-0.01, float("nan"), float("inf")):
        with pytest.raises(ValueError, match="non-negative duration"):
            clock.substeps(bad)
    with pytest.raises(ValueError, match="positive number"):
        SubstepClock(0.0)


def test_the_wires_resistance_is_its_phase_mix_at_its_temperature():
    spring = load_bench_params().spring
    geometry = spring.wire_length_m / spring.wire_area_m2
    at_reference = spring.resistivity_reference_c
    assert spring.resistance_ohm(1.0, at_reference) == pytest.approx(
        spring.resistivity_martensite_ohm_m * geometry)
    assert spring.resistance_ohm(0.0, at_reference) == pytest.approx(
        spring.resistivity_austenite_ohm_m * geometry)
    # Each phase's own coefficient, elementwise over a tentacle's wires.
    hot = spring.resistance_ohm(np.array([0.0, 1.0]), at_reference + 50.0)
    cold = spring.resistance_ohm(np.array([0.0, 1.0]), at_reference)
    assert hot / cold - 1.0 == pytest.approx(
        [50.0 * spring.resistivity_coefficient_austenite_per_k,
         50.0 * spring.resistivity_coefficient_martensite_per_k])


def test_resistance_against_strain_is_a_loop_that_moves_with_the_load():
    """Fig. 2.5 for a spring: a hysteresis loop, not a line, and another one under another load."""
    def loop(load):
        p = plant(load_n=load)
        points = []
        for duty in list(np.linspace(0.0, 0.15, 16)) + list(np.linspace(0.15, 0.0, 16)):
            settle(p, duty, 25.0)
            points.append((p.strain, p.wire_resistance_ohm, p.temperature_c))
        return np.array(points)
    light, heavy = loop(2.0), loop(3.0)
    for points in (light, heavy):
        rising, falling = points[:16], points[16:][::-1]
        mid = 0.5 * (points[:, 0].min() + points[:, 0].max())
        # At mid-stroke the heating branch is hotter than the cooling one, so its resistance
        # differs at the same strain: the temperature coefficients open the loop.
        r_up = np.interp(mid, rising[:, 0], rising[:, 1])
        r_down = np.interp(mid, falling[:, 0], falling[:, 1])
        assert abs(r_up - r_down) > 1e-4
    # The same resistance means another strain under another load.
    r_mid = 0.5 * (light[:, 1].min() + light[:, 1].max())
    order = np.argsort(light[:16, 1])
    strain_light = np.interp(r_mid, light[:16, 1][order], light[:16, 0][order])
    order = np.argsort(heavy[:16, 1])
    strain_heavy = np.interp(r_mid, heavy[:16, 1][order], heavy[:16, 0][order])
    assert abs(strain_light - strain_heavy) > 0.02


def test_the_measured_loop_resistance_is_the_wire_and_its_circuit():
    p = settle(plant(), 0.1, 30.0)
    # The pack's terminals in the on-phase over the on-current: what the firmware's SENSE sees.
    assert p.battery_on_v / p.current_on_a == pytest.approx(
        p.circuit_resistance_ohm + p.wire_resistance_ohm, rel=1e-5)  # one substep apart
    warm_room = plant(ambient_c=27.0)
    e = warm_room.params.electrical
    assert warm_room.circuit_resistance_ohm == pytest.approx(
        e.circuit_resistance_ohm * (1.0 + e.circuit_temperature_coefficient_per_k
                                    * (27.0 - e.circuit_reference_c)))
