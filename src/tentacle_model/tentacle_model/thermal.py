"""The actuator's thermal model (thesis App. E) and an observer built on it (§4.4).

Eq. E.8 is the steady state: T = Te + U I / G(L), G(L) = a L + b. Its dynamic form,
C dT/dt = U I - G(L) (T - Te), adds one heat capacity C, and the thermocouple (bead
lag plus the firmware's running average) is modelled as one first-order lag tau_s.
Both are fitted from the PWM-grid and thermal-pulse bags (``fit_thermal_dynamics``). The controllers'
guards built on it (observer, heating cap) live in ``tentacle_control.thermal_guards``.
"""

from __future__ import annotations

import json
import math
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
