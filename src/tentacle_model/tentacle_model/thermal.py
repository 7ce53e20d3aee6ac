"""
The actuator's thermal model (thesis App. E) and an observer built on it (§4.4).

Eq. E.8 is the steady state: T = Te + U I / G(L), G(L) = a L + b. Its dynamic form,
C dT/dt = U I - G(L) (T - Te), adds one heat capacity C, and the thermocouple (bead
lag plus the firmware's running average) is modelled as one first-order lag tau_s. The
thermocouple also picks up the PWM (App. D, §3.3.2): an offset proportional to the heater's
on-current while the PWM switches, relaxing to zero with its own time constant once it stops
(``pickup_c_per_a``, ``pickup_time_constant_s``); the reading is the junction plus that offset.
All are fitted from the PWM-grid and thermal-pulse bags (``fit_thermal_model``,
``fit_thermal_dynamics``). The controllers' guards built on it (observer, heating cap) live in
``tentacle_control.thermal_guards``.
``smooth_temperature`` reconstructs the wire's temperature along a whole recording from the
thermocouple and the measured power (offline: it sees the future, the observer cannot).
"""

from __future__ import annotations

import json
import math
from collections import deque
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from .documents import read_document
from .outputs import write_text

THERMAL_FORMAT = "tentacle-thermal"
THERMAL_VERSION = 3
READABLE_VERSIONS = (2, 3)  # version 2 had no pickup term: read as none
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
    # the firmware's running mean over the reading (a fact, not fitted)
    sensor_average_s: float = 0.0
    # Latent heat as an apparent capacity inside the transformation range (eq. E.5 lumped):
    latent_heat_capacity_j_k: float = 0.0
    transformation_low_c: float = 25.0
    transformation_high_c: float = 64.0
    # L from the strain (eq. 2.18 solved for the displacement u): L = L0 + u_max - strain L0
    l0_m: float = 0.040
    max_extension_m: float = 0.064
    # The thermocouple's PWM pickup (App. D): degC per A of on-current while the heater switches.
    pickup_c_per_a: float = 0.0
    pickup_time_constant_s: float = 1.0

    def length_m(self, strain):
        return self.l0_m + self.max_extension_m - np.asarray(strain) * self.l0_m

    def capacity_j_k(self, temperature_c):
        """Return C(T): sensible, plus the latent part inside the transformation range."""
        inside = (temperature_c >= self.transformation_low_c) & (temperature_c
                                                                 <= self.transformation_high_c)
        return self.heat_capacity_j_k + self.latent_heat_capacity_j_k * inside

    def conductance_w_k(self, length_m):
        """G(L) = a L + b, floored so that a fit extrapolated off its range stays physical."""
        return np.maximum(self.a_w_per_k_m * np.asarray(length_m) + self.b_w_per_k,
                          MIN_CONDUCTANCE_W_K)

    def relax_c(self, temperature_c: float, power_w: float, conductance_w_k: float, dt_s: float,
                ambient_c: float) -> float:
        """One step of C(T) dT/dt = P - G (T - Te): exact for P, G and C constant over dt_s."""
        target = ambient_c + power_w / conductance_w_k
        decay = math.exp(-conductance_w_k * dt_s / self.capacity_j_k(temperature_c))
        return target + (temperature_c - target) * decay

    def pickup_step_c(self, pickup_c: float, drive_a: float, dt_s: float) -> float:
        """Return the pickup offset after ``dt_s`` of ``drive_a``: exact for a constant drive."""
        target = self.pickup_c_per_a * drive_a
        return target + (pickup_c - target) * math.exp(-dt_s / max(self.pickup_time_constant_s,
                                                                   1e-6))

    def pickup_series_c(self, drive_a: np.ndarray, dt_s: np.ndarray) -> np.ndarray:
        """Return the pickup offset along a record's drive (zero at its start, as after a rest)."""
        out = np.zeros(drive_a.shape)
        if self.pickup_c_per_a == 0.0:
            return out
        pickup = 0.0
        for k in range(drive_a.size):
            pickup = self.pickup_step_c(pickup, float(drive_a[k]), float(dt_s[k]))
            out[k] = pickup
        return out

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
        write_text(path, json.dumps(data, indent=2) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> "ThermalModel":
        path = Path(path)
        data = read_document(path, ThermalModelError, "thermal model", THERMAL_FORMAT,
                             READABLE_VERSIONS, "re-run ./tentacle identify-thermal")
        version = data["version"]
        names = [("a_w_per_k_m", float), ("b_w_per_k", float), ("ambient_c", float),
                 ("rmse_c", float), ("points", int), ("heat_capacity_j_k", float),
                 ("sensor_time_constant_s", float), ("dynamic_rmse_c", float),
                 ("sensor_average_s", float), ("latent_heat_capacity_j_k", float),
                 ("transformation_low_c", float), ("transformation_high_c", float),
                 ("l0_m", float), ("max_extension_m", float)]
        if version >= 3:
            names += [("pickup_c_per_a", float), ("pickup_time_constant_s", float)]
        fields = {}
        for name, kind in names:
            value = data.get(name)
            if value is None or isinstance(value, bool) or not isinstance(value, (int, float)):
                raise ThermalModelError(f"{path}: field '{name}' is missing or not a number")
            fields[name] = kind(value)
        model = cls(**fields)
        if not model.has_dynamics or model.heat_capacity_j_k <= 0 \
                or model.sensor_time_constant_s < 0 or model.sensor_average_s < 0 \
                or model.latent_heat_capacity_j_k < 0 \
                or not model.transformation_low_c < model.transformation_high_c \
                or model.pickup_c_per_a < 0 or not model.pickup_time_constant_s > 0:
            raise ThermalModelError(f"{path}: need heat_capacity_j_k > 0; sensor_time_constant_s, "
                                    "sensor_average_s, "
                                    "latent_heat_capacity_j_k, pickup_c_per_a >= 0; "
                                    "pickup_time_constant_s > 0; "
                                    "transformation_low_c < transformation_high_c")
        return model


def running_mean(values: np.ndarray, window: int) -> np.ndarray:
    """Return the mean of the last ``window`` values at each index, like the firmware's."""
    if window <= 1:
        return values.copy()
    sums = np.cumsum(np.concatenate(([0.0], values)))
    index = np.arange(1, values.size + 1)
    first = np.maximum(index - window, 0)
    return (sums[index] - sums[first]) / (index - first)


def simulate_temperature(model: ThermalModel, power_w: np.ndarray, length_m: np.ndarray,
                         dt_s: np.ndarray,
                         start_c: float, ambient_c: float | None = None,
                         pickup_drive_a: np.ndarray
                         | None = None) -> tuple[np.ndarray, np.ndarray]:
    """
    Simulate the (actuator, sensor) temperatures under ``model``'s dynamics.

    (actuator, sensor) temperatures under ``model``'s dynamics, each step exact for constant
    input and capacity; the sensor is a first-order lag plus the PWM pickup (``pickup_drive_a``,
    none when None), then the firmware's running mean.
    """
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
    if pickup_drive_a is not None:
        lagged += model.pickup_series_c(pickup_drive_a, dt_s)
    step = float(np.median(dt_s)) if dt_s.size else 1.0
    return actual, running_mean(lagged, max(1, int(round(model.sensor_average_s / step))))


# The on-current is learnt as a ratio of means over this trailing window: the firmware's current
# is itself a 2 s mean of the PWM-modulated current, so a sample's current over its duty spikes
# at every duty step, while over 10 s the 2 s lag is a small share. A window whose mean duty is
# under MIN_WINDOW_DUTY keeps the last value: there the current's mean is mostly the sensor's
# noise (about 1 mA after the firmware's mean, fig. 2.17b over 2000 readings); half the pickup
# probes' 0.1 % duty still learns within about 15 %.
ON_CURRENT_WINDOW_S = 10.0
MIN_WINDOW_DUTY = 0.0005


class PickupDrive:
    """
    What drives the thermocouple's PWM pickup (App. D).

    What drives the thermocouple's PWM pickup (App. D): the heater's on-current while the PWM
    switches (applied duty > 0), 0 A while it does not. The on-current is not reported, so it is
    learnt from the mean current and the applied duty (``ON_CURRENT_WINDOW_S``); until it is
    known, the drive is 0. The same rule runs live (the observer) and offline (the smoother).
    """

    def __init__(self, window_s: float = ON_CURRENT_WINDOW_S):
        self.window_s = window_s
        self._samples: deque[tuple[float, float, float]] = deque()  # (dt, duty dt, current dt)
        self._span_s = self._duty_s = self._charge = 0.0
        self.on_current_a = math.nan

    def update(self, duty: float, current_a: float, dt_s: float) -> float:
        """Take one sample's applied duty and mean current, ``dt_s`` on; return the drive (A)."""
        if dt_s > 0.0 and math.isfinite(duty) and math.isfinite(current_a):
            self._samples.append((dt_s, duty * dt_s, current_a * dt_s))
            self._span_s += dt_s
            self._duty_s += duty * dt_s
            self._charge += current_a * dt_s
            while self._span_s - self._samples[0][0] >= self.window_s:
                old = self._samples.popleft()
                self._span_s -= old[0]
                self._duty_s -= old[1]
                self._charge -= old[2]
            if self._duty_s >= MIN_WINDOW_DUTY * self._span_s:
                self.on_current_a = self._charge / self._duty_s
        switching = math.isfinite(duty) and duty > 0.0
        return self.on_current_a if switching and math.isfinite(self.on_current_a) else 0.0


def pickup_drive_a(duty: np.ndarray, current_a: np.ndarray, t_s: np.ndarray) -> np.ndarray:
    """``PickupDrive`` along a record: the drive at each sample."""
    drive = PickupDrive()
    dt = np.diff(t_s, prepend=t_s[0])
    return np.array([drive.update(float(d), float(i), float(step)) for d, i,
                     step in zip(duty, current_a, dt)])


# The thermocouple reports at 10 Hz (the bench's MAX31855 read loop): the dynamic fit and the
# smoother work on blocks of this length, the power and length averaged over each.
THERMOCOUPLE_PERIOD_S = 0.1


@dataclass(frozen=True)
class ThermalRecord:
    """
    One recording's series on the sample times t_s.

    One recording's series on the sample times t_s: U I (W), wire length (m), thermocouple, and
    the pickup's drive (A, ``pickup_drive_a``; None: a record without duty and current).
    """

    t_s: np.ndarray
    power_w: np.ndarray
    length_m: np.ndarray
    thermocouple_c: np.ndarray
    pickup_drive_a: np.ndarray | None = None

    def blocks(self, period_s: float = THERMOCOUPLE_PERIOD_S) -> "ThermalRecord | None":
        """
        Return the record on blocks of ``period_s``.

        The record on blocks of ``period_s``: mean power and length over each block, the
        reading and time at its end; None when shorter than two blocks.
        """
        stride = max(1, int(round(period_s / float(np.median(np.diff(self.t_s))))))
        n = self.t_s.size // stride * stride
        if n < 2 * stride:
            return None

        def mean(values: np.ndarray | None) -> np.ndarray | None:
            return None if values is None else values[:n].reshape(-1, stride).mean(axis=1)
        return ThermalRecord(self.t_s[stride - 1:n:stride], mean(self.power_w),
                             mean(self.length_m),
                             self.thermocouple_c[stride - 1:n:stride], mean(self.pickup_drive_a))

    def sensor_pickup_c(self, model: ThermalModel) -> np.ndarray:
        """Return the pickup in each reading (0 without a drive), as the running mean sees it."""
        if self.pickup_drive_a is None or model.pickup_c_per_a == 0.0:
            return np.zeros(self.t_s.shape)
        dt = self.steps_s()
        window = max(1, int(round(model.sensor_average_s / float(np.median(dt)))))
        return running_mean(model.pickup_series_c(self.pickup_drive_a, dt), window)

    def steps_s(self) -> np.ndarray:
        """Each sample's interval (the first one repeats the second)."""
        return np.diff(self.t_s, prepend=self.t_s[0] - (self.t_s[1] - self.t_s[0]))


# The smoother's defaults. The reading's noise: the MAX31855's 0.25 degC step as a uniform error
# (0.25 / sqrt 12). The model's: a wire that departs from C dT/dt = U I - G (T - Te) by a random
# walk of 0.5 K/sqrt(s), the size of the bench model's dynamic rmse over its time constant.
# Neither is critical: on the identification programs the smoother's error moves by about
# 0.1 K over 0.5..16 K/sqrt(s).
SMOOTHER_SENSOR_NOISE_C = 0.072
SMOOTHER_PROCESS_NOISE_K_PER_SQRT_S = 0.5
SMOOTHER_PASSES = 3


def smooth_temperature(model: ThermalModel, record: ThermalRecord, *,
                       ambient_c: float | None = None,
                       sensor_noise_c: float = SMOOTHER_SENSOR_NOISE_C,
                       process_noise_k_per_sqrt_s: float = SMOOTHER_PROCESS_NOISE_K_PER_SQRT_S
                       ) -> np.ndarray:
    """
    Return the wire's temperature at ``record.t_s``, from thermocouple and power.

    A fixed-interval smoother: on the thermocouple's blocks it finds the junction temperatures s
    whose firmware running mean matches the readings and whose wire temperatures
    T_k = (s_k - b_k s_{k-1}) / (1 - b_k) (the lag, b = exp(-dt / tau)) follow the model's step
    T_k = a_k T_{k-1} + (1 - a_k)(Te + P_k / G_k) with the least process noise, both weighted by
    their variances: one banded least-squares solve. The model's PWM pickup (from the record's
    drive) is taken off the readings first; a record without a drive, for a model with a pickup, is
    refused. The heat capacity depends on T (latent heat), so the solve is repeated on the last
    estimate (``SMOOTHER_PASSES``). Between block ends the model's own step from the smoothed state
    gives the 40 Hz values.
    """
    # scipy here, not at the top: the controllers' observer imports this module, and a node's start
    # should not pay for the offline smoother's solver.
    from scipy import sparse
    from scipy.linalg import solveh_banded

    if not model.has_dynamics:
        raise ThermalModelError("the smoother needs a thermal model with heat_capacity_j_k and "
                                "sensor_time_constant_s")
    if not (sensor_noise_c > 0.0 and process_noise_k_per_sqrt_s > 0.0):
        raise ValueError("sensor_noise_c and process_noise_k_per_sqrt_s must be > 0")
    if model.pickup_c_per_a > 0.0 and record.pickup_drive_a is None:
        raise ThermalModelError("the thermal model has a PWM pickup, and the record no duty and "
                                "current to drive it")
    missing = ~np.isfinite(record.thermocouple_c)
    if missing.any():
        raise ThermalModelError(
            f"{np.count_nonzero(missing)} of {missing.size} samples have no valid thermocouple "
            f"reading (the firmware's lost or frozen flag), the first at "
            f"{record.t_s[missing][0]:.1f} s: the smoother needs one at every sample")
    block = record.blocks()
    if block is None:
        raise ThermalModelError(f"the record is too short to smooth ({record.t_s.size} samples)")
    te = model.ambient_c if ambient_c is None else ambient_c
    dt = block.steps_s()
    n = dt.size
    g = model.conductance_w_k(block.length_m)
    target = te + np.maximum(block.power_w, 0.0) / g
    lag = np.exp(-dt / max(model.sensor_time_constant_s, 1e-6))
    window = max(1, int(round(model.sensor_average_s / float(np.median(dt)))))
    # T = B s: the lag undone (T_0 = s_0: the record starts at rest).
    scale = 1.0 / (1.0 - lag)
    scale[0] = 1.0
    to_wire = sparse.diags([scale, -(lag * scale)[1:]], [0, -1], shape=(n, n), format="csr")
    # R s: the running mean of the last ``window`` junction values (fewer at the start).
    counts = np.minimum(np.arange(1, n + 1), window).astype(float)
    reading = sparse.diags([1.0 / counts[j:] for j in range(min(window, n))],
                           [-j for j in range(min(window, n))],
                           shape=(n, n), format="csr")
    readings = block.thermocouple_c - block.sensor_pickup_c(model)
    estimate = readings.copy()
    for _ in range(SMOOTHER_PASSES):
        decay = np.exp(-g[1:]
                       * dt[1:] / model.capacity_j_k(estimate[:-1]))  # relax_c's decay, per block
        # w = E T - c, k >= 1: the model's step residual.
        step = sparse.diags([np.ones(n - 1), -decay], [1, 0], shape=(n - 1, n), format="csr")
        forcing = (1.0 - decay) * target[1:]
        dynamics = step @ to_wire
        weight = sparse.diags(1.0 / (process_noise_k_per_sqrt_s ** 2 * dt[1:]))
        normal = (reading.T @ reading) / sensor_noise_c ** 2 + dynamics.T @ weight @ dynamics
        rhs = reading.T @ readings / sensor_noise_c ** 2 + dynamics.T @ (weight @ forcing)
        junction = solveh_banded(_upper_bands(normal.tocsr(), window), rhs)
        estimate = to_wire @ junction
    return _between_blocks(model, record, block, estimate, te)


def _upper_bands(matrix, bandwidth: int) -> np.ndarray:
    """Return a symmetric banded (scipy.sparse) matrix in ``solveh_banded``'s upper form."""
    n = matrix.shape[0]
    bands = np.zeros((bandwidth, n))
    for offset in range(bandwidth):
        bands[bandwidth - 1 - offset, offset:] = matrix.diagonal(offset)
    return bands


def _between_blocks(model: ThermalModel, record: ThermalRecord, block: ThermalRecord,
                    block_c: np.ndarray,
                    ambient_c: float) -> np.ndarray:
    """
    Carry ``block_c`` (at the block ends) onto every sample of ``record``.

    ``block_c`` (at the block ends) carried onto every sample of ``record``: each sample steps
    the model from the previous block's end under its own power, and the step's miss at the block's
    end is spread linearly over the block, so the block ends keep the smoothed values.
    """
    t = record.t_s
    g = model.conductance_w_k(record.length_m)
    dt = record.steps_s()
    end = np.searchsorted(t, block.t_s)                  # index of each block end in the record
    out = np.interp(t, block.t_s,
                    block_c)                # before the first block end, and a fallback
    for k in range(1, end.size):
        first, last = end[k - 1] + 1, end[k]
        temp = float(block_c[k - 1])
        path = np.empty(last - first + 1)
        for j, i in enumerate(range(first, last + 1)):
            temp = model.relax_c(temp, max(float(record.power_w[i]), 0.0), float(g[i]),
                                 float(dt[i]), ambient_c)
            path[j] = temp
        share = np.arange(1, path.size + 1) / path.size
        out[first:last + 1] = path + share * (float(block_c[k]) - path[-1])
    return out
