"""
The virtual single-actuator test bench (thesis §2.4): physics and sensors.

One nitinol spring hangs from the frame; a rope from its lower end runs over the
encoder wheel to a hanging mass (``load.mode: mass``) or to the ODrive spool
(``load.mode: motor``, torque commanded at run time). A PWM MOSFET connects it to a
1S3P Li-ion pack.

Per substep (``simulation.substep_s``):
- electrical: I_on = V_oc(SOC) / (R_int + R_circuit + R_sma(xi)); P = D I_on^2 R_sma,
  the pack's terminal voltage sags by I R_int;
- thermal (eq. E.5): C dT/dt = P - hA(L) (T - Te) + m dH dxi/dt, the latent heat taken
  from or given to the wire as the grains transform (``sma.SmaWire``), hA(L) = h A (1 + k_L delta)
  with h from a still-air correlation (the coils open up as the spring extends, eq. E.7);
- phase: ``sma.GrainEnsemble``; mechanics: m_eff x'' = F_load - F_spring(x, xi) - c x',
  backward Euler (stable at any step).

Sensors, as raw physical signals: the encoder's counts (quantised), the KMeter's
thermocouple reading (junction lag, its update rate, noise, drift while PWM is on,
0.25 degC steps), the heater's on-current and the pack's terminal voltage. What the
firmware makes of them (ADC scaling, running averages, limits) is the firmware's own
code: tentacle_driver.virtual_firmware runs it over this plant.
"""

from __future__ import annotations

import bisect
import math
import random
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from .clock import SubstepClock
from .duty_programs import SATURATION_DUTY, DutyProgram  # noqa: F401 (the plant's users)
from .parameters import ParameterError, bounded, from_mapping, read_yaml, with_overrides
from .sma import SmaWire, SpringMechanics, SpringParams, ThermalParams, TransformationParams

GRAVITY_M_S2 = 9.80665
DEFAULT_BENCH_PARAMETERS = Path(__file__).with_name("config") / "bench.yaml"


@dataclass(frozen=True)
class EnvironmentParams:
    ambient_c: float = bounded(low=-40.0, high=80.0)


@dataclass(frozen=True)
class ElectricalParams:
    cells_parallel: int = bounded(low=1, high=100)
    cell_capacity_ah: float = bounded(low=0.01, high=100.0)
    cell_internal_resistance_ohm: float = bounded(low=0.0, high=10.0)
    state_of_charge: float = bounded(low=0.0, high=1.0, doc="at start")
    circuit_resistance_ohm: float = bounded(low=0.0, high=100.0,
                                            doc="wiring, contacts, MOSFET R_on")
    circuit_temperature_coefficient_per_k: float = bounded(
        low=-0.01, high=0.01, doc="of circuit_resistance_ohm, which sits at room temperature")
    circuit_reference_c: float = bounded(low=-40.0, high=80.0,
                                         doc="the room where circuit_resistance_ohm holds")
    open_circuit_voltage: tuple[tuple[float, ...],
                                ...] = bounded(doc="[[SOC, V], ...] rising in SOC")

    def __post_init__(self) -> None:
        soc = [row[0] for row in self.open_circuit_voltage]
        if len(soc) < 2 or any(len(row) != 2
                               for row in self.open_circuit_voltage) or soc != sorted(soc):
            raise ParameterError("electrical.open_circuit_voltage: need >= 2 [SOC, V] rows with "
                                 "rising SOC")


@dataclass(frozen=True)
class MechanicsParams:
    wheel_radius_m: float = bounded(low=1e-3, high=1.0, doc="encoder wheel (eq. 2.23)")
    wheel_inertia_kg_m2: float = bounded(low=0.0, high=1.0)
    damping_n_s_m: float = bounded(low=0.0, high=1e4, doc="viscous: bearings, rope, spring")


@dataclass(frozen=True)
class LoadParams:
    mode: Literal["mass", "motor"]
    force_n: float = bounded(low=0.0, high=100.0,
                             doc="hanging weight, or the motor's initial pull")
    motor_spool_radius_m: float = bounded(low=1e-3, high=1.0)
    motor_inertia_kg_m2: float = bounded(low=0.0, high=1.0)
    motor_torque_limit_nm: float = bounded(low=0.0, high=100.0)


@dataclass(frozen=True)
class StrainParams:
    """Eq. 2.18: strain = (max_extension - u) / L0, u = 0 at saturated austenite."""

    l0_m: float = bounded(low=1e-4, high=1.0, doc="spring length at saturated austenite")
    max_extension_m: float = bounded(low=0.0, high=1.0)
    calibration_load_n: float = bounded(low=0.0, high=100.0, doc="load at which u = 0 was set")


@dataclass(frozen=True)
class SensorParams:
    sample_rate_hz: float = bounded(low=1.0, high=10000.0, doc="firmware report rate")
    encoder_counts_per_rev: int = bounded(low=4, high=10_000_000)
    thermocouple_time_constant_s: float = bounded(low=0.0, high=100.0, doc="junction lag")
    thermocouple_rate_hz: float = bounded(low=0.1, high=1000.0, doc="KMeter update rate")
    thermocouple_resolution_c: float = bounded(low=0.0, high=10.0)
    thermocouple_noise_c: float = bounded(low=0.0, high=10.0)
    thermocouple_drift_bias_c_per_a: float = bounded(low=0.0, high=100.0,
                                                     doc="EMI offset per A of PWM current")
    thermocouple_drift_swing_c: float = bounded(low=0.0, high=100.0,
                                                doc="amplitude of the slow wander")
    thermocouple_drift_period_s: float = bounded(low=1.0, high=10000.0)
    thermocouple_drift_time_constant_s: float = bounded(low=0.01, high=10000.0)
    current_noise_a: float = bounded(low=0.0, high=10.0, doc="sigma of one ACS712 reading")
    current_offset_a: float = bounded(low=-1.0, high=1.0, default=0.0,
                                      doc="the ACS712's mean reading at 0 A")


@dataclass(frozen=True)
class SimulationParams:
    substep_s: float = bounded(low=1e-5, high=0.1)
    seed: int = bounded(low=0, high=2**31)


@dataclass(frozen=True)
class BenchParams:
    """Everything the bench plant needs; one YAML file (``config/bench.yaml``)."""

    version: int = bounded(low=2, high=2,
                           doc="file format; 2: the grain-ensemble keys of config/bench.yaml")
    environment: EnvironmentParams
    spring: SpringParams
    transformation: TransformationParams
    thermal: ThermalParams
    electrical: ElectricalParams
    mechanics: MechanicsParams
    load: LoadParams
    strain: StrainParams
    sensors: SensorParams
    simulation: SimulationParams


def load_bench_params(path: str | Path | None = None, *, load_n: float | None = None,
                      ambient_c: float | None = None) -> BenchParams:
    """
    Read and validate a bench parameter file (default: the shipped one).

    ``load_n`` and ``ambient_c`` override the two constants users change most.
    """
    path = Path(path) if path is not None else DEFAULT_BENCH_PARAMETERS
    try:
        params = from_mapping(BenchParams, read_yaml(path), f"{path}:")
    except ParameterError:
        raise
    except ValueError as error:  # cross-field checks in __post_init__
        raise ParameterError(f"{path}: {error}") from None
    overrides = {}
    if load_n is not None:
        overrides["load.force_n"] = load_n
    if ambient_c is not None:
        overrides["environment.ambient_c"] = ambient_c
    return with_overrides(params, **overrides)


def quantise(value: float, step: float) -> float:
    return round(value / step) * step if step > 0.0 else value


@dataclass(frozen=True)
class BenchSample:
    """One report of the bench firmware: what the driver receives."""

    time_s: float
    encoder_counts: int
    thermocouple_c: float
    current_a: float
    battery_v: float
    duty: float


@dataclass(frozen=True)
class BenchGeometry:
    """Encoder counts -> displacement -> strain (eq. 2.18, 2.23); shared by the drivers."""

    wheel_radius_m: float
    counts_per_rev: int
    l0_m: float
    max_extension_m: float

    @classmethod
    def from_params(cls, params: BenchParams) -> "BenchGeometry":
        return cls(params.mechanics.wheel_radius_m, params.sensors.encoder_counts_per_rev,
                   params.strain.l0_m, params.strain.max_extension_m)

    def displacement_m(self, counts: int | float) -> float:
        return self.wheel_radius_m * 2.0 * math.pi * counts / self.counts_per_rev

    def strain(self, counts: int | float) -> float:
        return (self.max_extension_m - self.displacement_m(counts)) / self.l0_m

    def spool_angle_rad(self, counts: int | float) -> float:
        return 2.0 * math.pi * counts / self.counts_per_rev


class BenchPlant:
    """Lumped physics of the bench; ``advance`` steps it, ``sample`` reads its sensors."""

    def __init__(self, params: BenchParams):
        self.params = params
        p = params
        self._spring = SpringMechanics(p.spring)
        self._rng = random.Random(p.simulation.seed)
        self.geometry = BenchGeometry.from_params(p)
        self._dt = p.simulation.substep_s
        self._clock = SubstepClock(self._dt)
        self._ambient = p.environment.ambient_c
        e = p.electrical
        self._ocv_soc = [row[0] for row in e.open_circuit_voltage]
        self._ocv_v = [row[1] for row in e.open_circuit_voltage]
        self._r_internal = e.cell_internal_resistance_ohm / e.cells_parallel
        self._capacity_c = e.cell_capacity_ah * e.cells_parallel * 3600.0
        self.state_of_charge = e.state_of_charge
        self.motor_torque_nm = p.load.force_n * p.load.motor_spool_radius_m
        self.time_s = 0.0
        self.duty = 0.0
        force = self.load_force_n
        self.wire = SmaWire(p.spring, p.transformation, p.thermal, self._ambient,
                            p.spring.shear_stress_pa(force))
        self.extension_m = self._spring.extension_m(force, self.martensite_fraction)
        self.velocity_m_s = 0.0
        self.spring_force_n = force
        # Encoder zero: saturated austenite at the calibration load (u = 0, eq. 2.18).
        self._zero_extension_m = p.strain.calibration_load_n * self._spring.compliance_m_n(0.0)
        self.current_on_a = 0.0
        self.current_avg_a = 0.0
        self.battery_terminal_v = self.open_circuit_v
        self.battery_on_v = self.open_circuit_v  # the terminals while the PWM is high
        # Sensor states.
        self._junction_c = self.temperature_c
        self._drift_c = 0.0
        self._drift_phase = self._rng.uniform(0.0, 2.0 * math.pi)
        s = p.sensors
        self._tc_period = 1.0 / s.thermocouple_rate_hz
        tau_j = s.thermocouple_time_constant_s
        self._junction_gain = 1.0 - math.exp(-self._dt / tau_j) if tau_j > 0.0 else 1.0
        self._drift_gain = 1.0 - math.exp(-self._dt / s.thermocouple_drift_time_constant_s)
        self._tc_next = 0.0
        self.thermocouple_raw_c = self.temperature_c  # the KMeter's last reading
        self._read_thermocouple()

    # --- inputs -------------------------------------------------------------------
    def set_duty(self, duty: float) -> float:
        """Apply a PWM duty (clamped to 0..1; NaN -> 0); returns what was applied."""
        self.duty = 0.0 if not math.isfinite(duty) else min(1.0, max(0.0, duty))
        return self.duty

    def set_motor_torque(self, torque_nm: float) -> float:
        """Set the motor's torque in torque mode (load.mode: motor), clamped to its limit."""
        limit = self.params.load.motor_torque_limit_nm
        self.motor_torque_nm = 0.0 if not math.isfinite(torque_nm) \
            else min(limit, max(0.0, torque_nm))
        return self.motor_torque_nm

    # --- derived state ------------------------------------------------------------
    @property
    def load_force_n(self) -> float:
        p = self.params.load
        if p.mode == "mass":
            return p.force_n
        return self.motor_torque_nm / p.motor_spool_radius_m

    @property
    def _moving_mass_kg(self) -> float:
        p = self.params
        wheel = p.mechanics.wheel_inertia_kg_m2 / p.mechanics.wheel_radius_m**2
        if p.load.mode == "mass":
            return p.load.force_n / GRAVITY_M_S2 + wheel
        return wheel + p.load.motor_inertia_kg_m2 / p.load.motor_spool_radius_m**2

    @property
    def martensite_fraction(self) -> float:
        return self.wire.xi

    @property
    def temperature_c(self) -> float:
        return self.wire.temperature_c

    @property
    def energy_in_j(self) -> float:
        return self.wire.energy_in_j

    @property
    def energy_convected_j(self) -> float:
        return self.wire.energy_convected_j

    @property
    def open_circuit_v(self) -> float:
        soc, volts = self._ocv_soc, self._ocv_v
        i = min(max(bisect.bisect_right(soc, self.state_of_charge), 1), len(soc) - 1)
        w = (self.state_of_charge - soc[i - 1]) / (soc[i] - soc[i - 1])
        return volts[i - 1] + w * (volts[i] - volts[i - 1])

    @property
    def displacement_m(self) -> float:
        """u(x): extension beyond the saturated-austenite reference."""
        return self.extension_m - self._zero_extension_m

    @property
    def strain(self) -> float:
        """Return the true strain by eq. 2.18, before encoder quantisation."""
        return (self.params.strain.max_extension_m - self.displacement_m) / self.params.strain.l0_m

    @property
    def wire_resistance_ohm(self) -> float:
        """Return the spring's resistance now (its phase mix at its temperature)."""
        return float(self.params.spring.resistance_ohm(self.martensite_fraction,
                                                       self.temperature_c))

    @property
    def circuit_resistance_ohm(self) -> float:
        """Return the wiring's, contacts' and MOSFET's resistance at the room's temperature."""
        e = self.params.electrical
        return e.circuit_resistance_ohm * (1.0 + e.circuit_temperature_coefficient_per_k
                                           * (self._ambient - e.circuit_reference_c))

    def conductance_w_k(self) -> float:
        """Return the wire's hA to ambient now (eq. E.7 with the still-air correlation)."""
        return self.wire.conductance_w_k(self.extension_m)

    # --- dynamics -----------------------------------------------------------------
    def advance(self, duration_s: float) -> None:
        """
        Integrate the physics over ``duration_s`` of driver time.

        Integrate the physics over ``duration_s`` of driver time: whole substeps now, the
        rest owed to the next call (``clock.SubstepClock``), so plant time keeps driver time.
        """
        for _ in range(self._clock.substeps(duration_s)):
            self._substep(self._dt)
            self._update_thermocouple()

    def _substep(self, dt: float) -> None:
        p = self.params
        xi = self.martensite_fraction
        # Electrical.
        r_sma = float(p.spring.resistance_ohm(xi, self.temperature_c))
        v_oc = self.open_circuit_v
        self.current_on_a = v_oc / (self._r_internal + self.circuit_resistance_ohm + r_sma)
        self.current_avg_a = self.duty * self.current_on_a
        self.battery_terminal_v = v_oc - self.current_avg_a * self._r_internal
        self.battery_on_v = v_oc - self.current_on_a * self._r_internal
        power_w = self.duty * self.current_on_a**2 * r_sma
        self.state_of_charge = max(0.0,
                                   self.state_of_charge - self.current_avg_a
                                   * dt / self._capacity_c)
        # Quasi-static stress from the load: the rope's ringing does not drive transformation.
        tau = p.spring.shear_stress_pa(self.load_force_n)
        xi_new = self.wire.step(dt, power_w, tau, self.extension_m)
        # Mechanics, backward Euler on the linearised spring.
        compliance = self._spring.compliance_m_n(xi_new)
        free = self._spring.free_extension_m(xi_new, tau)
        mass = self._moving_mass_kg
        k = 1.0 / compliance
        c = p.mechanics.damping_n_s_m
        force_load = self.load_force_n
        v = (self.velocity_m_s + dt / mass * (force_load - k * (self.extension_m - free))) / (
            1.0 + dt * c / mass + dt * dt * k / mass)
        self.velocity_m_s = v
        self.extension_m += dt * v
        self.spring_force_n = k * (self.extension_m - free)
        self.time_s += dt

    # --- sensors ------------------------------------------------------------------
    def _update_thermocouple(self) -> None:
        s = self.params.sensors
        self._junction_c += (self.temperature_c - self._junction_c) * self._junction_gain
        # PWM interference: a bias with the PWM current plus a slow wander, present only
        # while the heater switches, relaxing to zero when it stops (Appendix D, §3.3.2).
        if self.duty > 0.0:
            wander = s.thermocouple_drift_swing_c * math.sin(
                2.0 * math.pi * self.time_s / s.thermocouple_drift_period_s + self._drift_phase)
            target = s.thermocouple_drift_bias_c_per_a * self.current_on_a + wander
        else:
            target = 0.0
        self._drift_c += (target - self._drift_c) * self._drift_gain
        if self.time_s + 1e-12 >= self._tc_next:
            self._tc_next += self._tc_period
            self._read_thermocouple()

    def _read_thermocouple(self) -> None:
        """Return the KMeter's new conversion: the junction plus pickup, noise and resolution."""
        s = self.params.sensors
        raw = self._junction_c + self._drift_c + self._rng.gauss(0.0, s.thermocouple_noise_c)
        self.thermocouple_raw_c = quantise(raw, s.thermocouple_resolution_c)

    @property
    def thermocouple_junction_c(self) -> float:
        """The junction's true temperature (lags the wire)."""
        return self._junction_c

    @property
    def encoder_counts(self) -> int:
        """What the quadrature encoder counts now (quantised displacement, eq. 2.25)."""
        g = self.geometry
        return round(self.displacement_m / (2.0 * math.pi * g.wheel_radius_m) * g.counts_per_rev)
