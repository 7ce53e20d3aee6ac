"""The actuator's thermal model (thesis App. E) and an observer built on it (§4.4).

Eq. E.8 is the steady state: T = Te + U I / G(L), G(L) = a L + b. Its dynamic form,
C dT/dt = U I - G(L) (T - Te), adds one heat capacity C, and the thermocouple (bead
lag plus the firmware's running average) is modelled as one first-order lag tau_s.
Both are fitted from the same PWM-grid bags (``fit_thermal_dynamics``).

``ThermalObserver`` runs that model on the measured power and corrects it with the
thermocouple through the modelled lag, so the estimate leads the reading by the
sensor's lag; ``HeatingCap`` turns the estimate into a duty ceiling that brings the
actuator to a temperature limit within ``settle_s`` and no further.
"""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

THERMAL_FORMAT = "tentacle-thermal"
THERMAL_VERSION = 2
DEFAULT_THERMAL_MODEL = Path(__file__).with_name("config") / "thermal_bench.json"
MIN_CONDUCTANCE_W_K = 1e-4


class ThermalModelError(ValueError):
    """A thermal model file that cannot be used; the message names the file and the field."""


@dataclass(frozen=True)
class ThermalModel:
    """Eq. E.8 plus its dynamics; L in m, a in W/(K m), b in W/K, C in J/K."""

    a_w_per_k_m: float
    b_w_per_k: float
    ambient_c: float
    rmse_c: float
    points: int
    heat_capacity_j_k: float = math.nan  # sensible: wire, crimps, bead
    sensor_time_constant_s: float = math.nan
    dynamic_rmse_c: float = math.nan
    sensor_average_s: float = 0.0  # the firmware's running mean over the reading (a fact, not fitted)
    # Latent heat as an apparent capacity inside the transformation range (eq. E.5 lumped):
    latent_heat_capacity_j_k: float = 0.0
    transformation_low_c: float = 25.0
    transformation_high_c: float = 64.0
    # L from the strain (eq. 2.18 solved for the displacement u): L = L0 + u_max - strain L0
    l0_m: float = 0.040
    max_extension_m: float = 0.064

    def length_m(self, strain):
        return self.l0_m + self.max_extension_m - np.asarray(strain) * self.l0_m

    def capacity_j_k(self, temperature_c: float) -> float:
        """C(T): sensible, plus the latent part inside the transformation range."""
        inside = self.transformation_low_c <= temperature_c <= self.transformation_high_c
        return self.heat_capacity_j_k + (self.latent_heat_capacity_j_k if inside else 0.0)

    def conductance_w_k(self, length_m):
        """G(L) = a L + b, floored so that a fit extrapolated off its range stays physical."""
        return np.maximum(self.a_w_per_k_m * np.asarray(length_m) + self.b_w_per_k, MIN_CONDUCTANCE_W_K)

    def relax_c(self, temperature_c: float, power_w: float, conductance_w_k: float, dt_s: float,
                ambient_c: float) -> float:
        """One step of C(T) dT/dt = P - G (T - Te): exact for P, G and C constant over dt_s."""
        target = ambient_c + power_w / conductance_w_k
        return target + (temperature_c - target) * math.exp(-conductance_w_k * dt_s / self.capacity_j_k(temperature_c))

    def temperature_c(self, voltage_v, current_a, length_m, ambient_c: float | None = None):
        """Steady-state temperature (eq. E.8)."""
        te = self.ambient_c if ambient_c is None else ambient_c
        return te + np.asarray(voltage_v) * np.asarray(current_a) / self.conductance_w_k(length_m)

    @property
    def has_dynamics(self) -> bool:
        return math.isfinite(self.heat_capacity_j_k) and math.isfinite(self.sensor_time_constant_s)

    def save(self, path: str | Path, bags: list[str]) -> None:
        data = {"format": THERMAL_FORMAT, "version": THERMAL_VERSION,
                "equation": "E.8: T = Te + U I / (a L + b); C dT/dt = U I - (a L + b)(T - Te)",
                **asdict(self), "bags": bags}
        Path(path).write_text(json.dumps(data, indent=2) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> "ThermalModel":
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except (OSError, ValueError) as error:
            raise ThermalModelError(f"{path}: cannot read a thermal model ({error})") from None
        if not isinstance(data, dict) or data.get("format") != THERMAL_FORMAT:
            raise ThermalModelError(f"{path}: not a {THERMAL_FORMAT} file")
        if data.get("version") != THERMAL_VERSION:
            raise ThermalModelError(f"{path}: version {data.get('version')} (this build reads {THERMAL_VERSION}; "
                                    "re-run ./tentacle identify-thermal)")
        fields = {}
        for name, kind in (("a_w_per_k_m", float), ("b_w_per_k", float), ("ambient_c", float),
                           ("rmse_c", float), ("points", int), ("heat_capacity_j_k", float),
                           ("sensor_time_constant_s", float), ("dynamic_rmse_c", float),
                           ("sensor_average_s", float), ("latent_heat_capacity_j_k", float),
                           ("transformation_low_c", float), ("transformation_high_c", float),
                           ("l0_m", float), ("max_extension_m", float)):
            value = data.get(name)
            if value is None or isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ThermalModelError(f"{path}: field '{name}' is missing or not a number")
            fields[name] = kind(value)
        model = cls(**fields)
        if not model.has_dynamics or model.heat_capacity_j_k <= 0 or model.sensor_time_constant_s < 0 \
                or model.sensor_average_s < 0 or model.latent_heat_capacity_j_k < 0 \
                or not model.transformation_low_c < model.transformation_high_c:
            raise ThermalModelError(f"{path}: need heat_capacity_j_k > 0; sensor_time_constant_s, sensor_average_s, "
                                    "latent_heat_capacity_j_k >= 0; transformation_low_c < transformation_high_c")
        return model


def running_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Mean of the last ``window`` values at each index (fewer at the start), like the firmware's."""
    if window <= 1:
        return values.copy()
    sums = np.cumsum(np.concatenate(([0.0], values)))
    index = np.arange(1, values.size + 1)
    first = np.maximum(index - window, 0)
    return (sums[index] - sums[first]) / (index - first)


def simulate_temperature(model: ThermalModel, power_w: np.ndarray, length_m: np.ndarray, dt_s: np.ndarray,
                         start_c: float, ambient_c: float | None = None) -> tuple[np.ndarray, np.ndarray]:
    """(actuator, sensor) temperatures under ``model``'s dynamics, each step exact for constant input
    and capacity; the sensor is a first-order lag, then the firmware's running mean."""
    te = model.ambient_c if ambient_c is None else ambient_c
    g = model.conductance_w_k(length_m)
    sensor_decay = np.exp(-dt_s / max(model.sensor_time_constant_s, 1e-6))
    actual = np.empty_like(power_w)
    lagged = np.empty_like(power_w)
    t, s = start_c, start_c
    for k in range(power_w.size):
        t = model.relax_c(t, float(power_w[k]), float(g[k]), float(dt_s[k]), te)
        s = t + (s - t) * sensor_decay[k]
        actual[k], lagged[k] = t, s
    step = float(np.median(dt_s)) if dt_s.size else 1.0
    return actual, running_mean(lagged, max(1, int(round(model.sensor_average_s / step))))


class ThermalObserver:
    """Actuator temperature from the measured power, corrected by the thermocouple through its lag."""

    def __init__(self, model: ThermalModel, correction_time_constant_s: float = 3.0,
                 ambient_c: float | None = None):
        if not model.has_dynamics:
            raise ThermalModelError("the thermal observer needs heat_capacity_j_k and sensor_time_constant_s")
        if not correction_time_constant_s > 0.0:
            raise ValueError(f"correction_time_constant_s must be > 0, got {correction_time_constant_s}")
        self.model = model
        self.correction_time_constant_s = correction_time_constant_s
        self.ambient_c = model.ambient_c if ambient_c is None else ambient_c
        self.estimate_c = math.nan  # actuator
        self.lagged_c = math.nan  # the junction, behind the wire by sensor_time_constant_s
        self._window: deque[float] | None = None  # the junction over the firmware's averaging window
        self.innovation_c = 0.0

    @property
    def initialised(self) -> bool:
        return math.isfinite(self.estimate_c)

    @property
    def sensor_estimate_c(self) -> float:
        """What the thermocouple should read now."""
        return sum(self._window) / len(self._window) if self._window else self.lagged_c

    def reset(self, temperature_c: float) -> None:
        self.estimate_c = self.lagged_c = temperature_c
        self._window = None
        self.innovation_c = 0.0

    def predict(self, power_w: float, length_m: float, dt_s: float) -> None:
        """Advance by dt_s with power_w in the wire (the interval's mean U I)."""
        if not self.initialised or not (dt_s > 0.0 and math.isfinite(power_w) and math.isfinite(length_m)):
            return
        g = float(self.model.conductance_w_k(length_m))
        self.estimate_c = self.model.relax_c(self.estimate_c, max(power_w, 0.0), g, dt_s, self.ambient_c)
        lag = max(self.model.sensor_time_constant_s, 1e-6)
        self.lagged_c = self.estimate_c + (self.lagged_c - self.estimate_c) * math.exp(-dt_s / lag)
        if self._window is None:
            self._window = deque(maxlen=max(1, int(round(self.model.sensor_average_s / dt_s))))
        self._window.append(self.lagged_c)

    def correct(self, thermocouple_c: float, dt_s: float) -> None:
        """Shift every state toward the reading by the innovation, at correction_time_constant_s."""
        if not math.isfinite(thermocouple_c):
            return
        if not self.initialised:
            self.reset(thermocouple_c)
            return
        self.innovation_c = thermocouple_c - self.sensor_estimate_c
        shift = (1.0 - math.exp(-max(dt_s, 0.0) / self.correction_time_constant_s)) * self.innovation_c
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


class HeatingCap(_BitingCap):
    """Duty ceiling from the observer: reach ``limit_c`` in about ``settle_s`` and hold it there."""

    def __init__(self, observer: ThermalObserver, limit_c: float, settle_s: float = 1.0):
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
        if not (math.isfinite(estimate) and math.isfinite(self.full_power_w) and math.isfinite(length_m)):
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
    """A first-order thermal estimate, C dT/dt = P − G (T − Tₑ), and the duty that keeps it
    at or below ``limit_c``: the tentacle controllers' guard for each spring's wire and
    each PWM MOSFET (thesis §4.3.2, §4.4), from the duty they command and the power that
    duty delivers at full on-time (no sensor needed)."""

    def __init__(self, heat_capacity_j_k: float, conductance_w_k: float, ambient_c: float, limit_c: float,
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
        """Largest duty (0..1) that brings the estimate to the limit no sooner than ``settle_s``."""
        if not full_power_w > 0.0:
            return 1.0
        allowed_w = (self.conductance_w_k * (self.limit_c - self.ambient_c)
                     + self.heat_capacity_j_k * (self.limit_c - self.temperature_c) / self.settle_s)
        return min(max(allowed_w / full_power_w, 0.0), 1.0)

    def apply(self, duty: float, full_power_w: float) -> float:
        """``duty`` under the ceiling; counts an event each time the cap starts biting."""
        return self._cap(duty, self.ceiling(full_power_w))
