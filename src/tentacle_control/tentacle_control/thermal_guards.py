"""
The controllers' thermal guards (thesis §4.4).

The controllers' thermal guards (thesis §4.4): an observer of the wire's temperature and the
duty ceilings that keep it, or a tentacle spring and its MOSFET, under a limit.

``ThermalObserver`` runs the identified thermal model (``tentacle_model.thermal``) on the
measured power and corrects it with the thermocouple through the modelled lag and PWM pickup,
so the estimate leads the reading by the sensor's lag and carries none of the pickup;
``HeatingCap`` turns the estimate into a duty ceiling that brings the actuator to a temperature
limit within ``settle_s`` and no further; ``LumpedHeater`` is the sensorless first-order guard of
each tentacle channel, and
``ChannelGuardModel`` its constants, from a user's file and an identified thermal model.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass
from pathlib import Path

from tentacle_model.parameters import bounded, from_mapping, read_yaml
from tentacle_model.thermal import ThermalModel, ThermalModelError


class ThermalObserver:
    """Actuator temperature from the measured power, corrected by the thermocouple's reading."""

    def __init__(self, model: ThermalModel, correction_time_constant_s: float = 3.0,
                 ambient_c: float | None = None):
        if not model.has_dynamics:
            raise ThermalModelError("the thermal observer needs heat_capacity_j_k and "
                                    "sensor_time_constant_s")
        if not correction_time_constant_s > 0.0:
            raise ValueError("correction_time_constant_s must be > 0, got "
                             f"{correction_time_constant_s}")
        self.model = model
        self.correction_time_constant_s = correction_time_constant_s
        self.ambient_c = model.ambient_c if ambient_c is None else ambient_c
        self.estimate_c = math.nan  # actuator
        self.lagged_c = math.nan  # the junction, behind the wire by sensor_time_constant_s
        self.pickup_c = 0.0  # the thermocouple's PWM pickup (model.pickup_c_per_a)
        # junction plus pickup over the firmware's averaging window
        self._window: deque[float] | None = None
        self.innovation_c = 0.0

    @property
    def initialised(self) -> bool:
        return math.isfinite(self.estimate_c)

    @property
    def sensor_estimate_c(self) -> float:
        """What the thermocouple should read now."""
        return sum(self._window) / len(self._window) if self._window else self.lagged_c \
            + self.pickup_c

    def reset(self, temperature_c: float) -> None:
        self.estimate_c = self.lagged_c = temperature_c
        self._window = None
        self.innovation_c = 0.0

    def forget(self) -> None:
        """
        Forget the estimate until the next thermocouple reading seeds one.

        No estimate until the next thermocouple reading seeds one (after a hole in the power
        record, which no prediction can cross).
        """
        self.reset(math.nan)

    def predict(self, power_w: float, length_m: float, dt_s: float,
                pickup_drive_a: float = 0.0) -> None:
        """
        Advance the estimate by ``dt_s``.

        Advance by dt_s with power_w in the wire (the interval's mean U I) and the pickup's
        drive (``thermal.PickupDrive``) over the interval.
        """
        if not (dt_s > 0.0 and math.isfinite(pickup_drive_a)):
            return
        self.pickup_c = self.model.pickup_step_c(self.pickup_c, pickup_drive_a, dt_s)
        if not self.initialised or not (math.isfinite(power_w) and math.isfinite(length_m)):
            return
        g = float(self.model.conductance_w_k(length_m))
        self.estimate_c = self.model.relax_c(self.estimate_c, max(power_w, 0.0), g, dt_s,
                                             self.ambient_c)
        lag = max(self.model.sensor_time_constant_s, 1e-6)
        self.lagged_c = self.estimate_c + (self.lagged_c - self.estimate_c) * math.exp(-dt_s / lag)
        if self._window is None:
            self._window = deque(maxlen=max(1, int(round(self.model.sensor_average_s / dt_s))))
        self._window.append(self.lagged_c + self.pickup_c)

    def correct(self, thermocouple_c: float, dt_s: float) -> None:
        """Shift every state toward the reading, at correction_time_constant_s."""
        if not math.isfinite(thermocouple_c):
            return
        if not self.initialised:
            self.reset(thermocouple_c - self.pickup_c)
            return
        self.innovation_c = thermocouple_c - self.sensor_estimate_c
        shift = (1.0 - math.exp(-max(dt_s,
                                     0.0) / self.correction_time_constant_s)) * self.innovation_c
        self.estimate_c += shift
        self.lagged_c += shift
        if self._window:
            self._window = deque((v + shift for v in self._window), maxlen=self._window.maxlen)


class _BitingCap:
    """Counts an event each time a duty cap starts to bite (not every step it holds)."""

    events: int
    active: bool

    def _cap(self, duty: float, ceiling: float) -> float:
        biting = duty > ceiling + 1e-9
        if biting and not self.active:
            self.events += 1
        self.active = biting
        return min(duty, ceiling)


# The cap lets the estimate approach its limit over this time. A one-lump observer trails a
# wire that heats at tens of K/s (the bench's 0.5 mm wire at full duty) by a share of the
# rise; a slower approach keeps that share from carrying the wire far past the limit.
CAP_SETTLE_S = 3.0


class HeatingCap(_BitingCap):
    """Duty ceiling from the observer: reach ``limit_c`` in about ``settle_s`` and hold it."""

    def __init__(self, observer: ThermalObserver, limit_c: float, settle_s: float = CAP_SETTLE_S):
        if not settle_s > 0.0:
            raise ValueError(f"settle_s must be > 0, got {settle_s}")
        self.observer = observer
        self.limit_c = limit_c
        self.settle_s = settle_s
        self.full_power_w = math.nan  # U I at duty 1, learnt from the samples
        self.events = 0
        self.active = False

    MIN_LEARNING_DUTY = 0.1  # below, the current sensor's noise dominates U I / duty

    def observe_power(self, power_w: float, duty: float) -> None:
        """Learn the power at full duty from a sample's U I and the duty applied in that sample."""
        if duty >= self.MIN_LEARNING_DUTY and math.isfinite(power_w) and power_w > 0.0:
            full = power_w / duty
            self.full_power_w = full if not math.isfinite(self.full_power_w) else \
                0.9 * self.full_power_w + 0.1 * full

    def ceiling(self, length_m: float) -> float:
        """Highest duty allowed now (1.0 before the observer or the power is known)."""
        estimate = self.observer.estimate_c
        if not (math.isfinite(estimate) and math.isfinite(self.full_power_w)
                and math.isfinite(length_m)):
            return 1.0
        model = self.observer.model
        g = float(model.conductance_w_k(length_m))
        allowed_w = g * (estimate - self.observer.ambient_c) + \
            model.capacity_j_k(estimate) * (self.limit_c - estimate) / self.settle_s
        return float(min(max(allowed_w / self.full_power_w, 0.0), 1.0))

    def apply(self, duty: float, length_m: float) -> float:
        """``duty`` capped; counts an event each time the cap starts to bite."""
        return self._cap(duty, self.ceiling(length_m))


class LumpedHeater(_BitingCap):
    """
    A first-order thermal estimate and the duty that keeps it at or below ``limit_c``.

    A first-order thermal estimate, C dT/dt = P − G (T − Tₑ), and the duty that keeps it
    at or below ``limit_c``: the tentacle controllers' guard for each spring's wire and
    each PWM MOSFET (thesis §4.3.2, §4.4), from the duty they command and the power that
    duty delivers at full on-time (no sensor needed).
    """

    def __init__(self, heat_capacity_j_k: float, conductance_w_k: float, ambient_c: float,
                 limit_c: float,
                 settle_s: float = 2.0):
        if not (heat_capacity_j_k > 0.0 and conductance_w_k > 0.0 and settle_s > 0.0):
            raise ValueError("heat capacity, conductance and settle time must be > 0")
        if not limit_c > ambient_c:
            raise ValueError(f"limit {limit_c} degC must lie above ambient {ambient_c} degC")
        self.heat_capacity_j_k = heat_capacity_j_k
        self.conductance_w_k = conductance_w_k
        self.ambient_c = ambient_c
        self.limit_c = limit_c
        self.settle_s = settle_s
        self.temperature_c = ambient_c
        self.events = 0
        self.active = False

    def predict(self, power_w: float, dt_s: float) -> float:
        """Advance the estimate by ``dt_s`` s of ``power_w`` W (exact for a constant power)."""
        if dt_s > 0.0 and math.isfinite(power_w):
            steady = self.ambient_c + power_w / self.conductance_w_k
            self.temperature_c = steady + (self.temperature_c - steady) * math.exp(
                -dt_s * self.conductance_w_k / self.heat_capacity_j_k)
        return self.temperature_c

    def ceiling(self, full_power_w: float) -> float:
        """Return the largest duty (0..1) that reaches the limit no sooner than ``settle_s``."""
        if not full_power_w > 0.0:
            return 1.0
        allowed_w = (self.conductance_w_k * (self.limit_c - self.ambient_c)
                     + self.heat_capacity_j_k
                     * (self.limit_c - self.temperature_c) / self.settle_s)
        return min(max(allowed_w / full_power_w, 0.0), 1.0)

    def apply(self, duty: float, full_power_w: float) -> float:
        """``duty`` under the ceiling; counts an event each time the cap starts biting."""
        return self._cap(duty, self.ceiling(full_power_w))


DEFAULT_TENTACLE_GUARD = Path(__file__).with_name("config") / "tentacle_guard.yaml"


@dataclass(frozen=True)
class MosfetFacts:
    on_resistance_ohm: float = bounded(low=0.0, high=10.0, doc="R_ds(on) at the gate drive used")
    heat_capacity_j_k: float = bounded(low=1e-4, high=100.0)
    conductance_w_k: float = bounded(low=1e-5, high=100.0, doc="to ambient")


@dataclass(frozen=True)
class ChannelFacts:
    """
    What a user knows of one tentacle channel, from a file of their own.

    What a user knows of one tentacle channel: a file of their own (config/tentacle_guard.yaml),
    never the virtual plant's.
    """

    version: int = bounded(low=1, high=1, doc="file format")
    thermal_model: str = bounded(doc="identify-thermal's file for one spring on the bench, "
                                     "relative to this file")
    bench_circuit_resistance_ohm: float = bounded(low=0.0, high=100.0,
                                                  doc="the bench's wiring and MOSFET while "
                                                  "that spring was measured: its U I heated both")
    supply_v: float = bounded(low=0.5, high=48.0, doc="the tentacle's supply voltage, measured")
    wire_resistance_ohm: float = bounded(low=1e-3, high=100.0,
                                         doc="one spring's, hot (austenite), measured")
    circuit_resistance_ohm: float = bounded(low=0.0, high=100.0,
                                            doc="the tentacle's wiring per channel, measured")
    mosfet: MosfetFacts = bounded(doc="the PWM module's MOSFET, from its datasheet")


@dataclass(frozen=True)
class ChannelGuardModel:
    """
    One channel as the tentacle controllers' guard sees it.

    One channel as the tentacle controllers' guard sees it: first-order lumps of the wire and
    of the MOSFET, with the heat each gets at full on-time.

    The wire's lump is the thermal model identified on the bench, which relates the bench's
    U I (wire and bench circuit together, eq. E.8) to the wire's temperature: its sensible
    capacity and its conductance at the contracted length (a wire is hot only there). Full
    on-time on the tentacle puts I² R_wire into the wire, which the bench would have needed
    I² (R_wire + R_bench) of U I to match, so that is the full power in the model's terms.
    """

    ambient_c: float
    wire_full_power_w: float
    wire_heat_capacity_j_k: float
    wire_conductance_w_k: float
    mosfet_full_power_w: float
    mosfet_heat_capacity_j_k: float
    mosfet_conductance_w_k: float

    @classmethod
    def load(cls, path: str | Path | None = None) -> "ChannelGuardModel":
        path = Path(path) if path else DEFAULT_TENTACLE_GUARD
        facts = from_mapping(ChannelFacts, read_yaml(path), f"{path}:")
        model = ThermalModel.load(path.parent / facts.thermal_model)
        # Contracted (austenite, L = l0): a wire is only hot enough for the cap to matter there.
        conductance = float(model.conductance_w_k(model.l0_m))
        current = facts.supply_v / (facts.wire_resistance_ohm + facts.circuit_resistance_ohm
                                    + facts.mosfet.on_resistance_ohm)
        return cls(model.ambient_c,
                   current**2 * (facts.wire_resistance_ohm + facts.bench_circuit_resistance_ohm),
                   model.heat_capacity_j_k, conductance,
                   current**2 * facts.mosfet.on_resistance_ohm,
                   facts.mosfet.heat_capacity_j_k, facts.mosfet.conductance_w_k)
