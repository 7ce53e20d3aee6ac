"""
Hall-effect angle sensing of the tentacle's joints (thesis §4.1, Appendix H).

``HallSensor`` is the physics the virtual plant uses: a magnet on the moving section,
a ratiometric Hall IC on the base, field ~ 1/d³ in the magnet distance d(θ), so the
output is strongly non-linear in the angle. ``HallCalibration`` is the driver's side:
a polynomial from the (filtered) sensor voltage to the joint angle, fitted by least
squares to calibration points — the thesis's cubic through four points is the special
case of four points and degree 3.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .documents import read_document, read_text, virtual_or_named
from .outputs import write_text
from .parameters import ParameterError, bounded
from .topics import TENTACLE_AXES

DEFAULT_HALL_CALIBRATION = Path(__file__).with_name("config") / "hall_calibration.json"
CALIBRATION_FORMAT = "tentacle-hall-calibration"
JOINT_NAMES = TENTACLE_AXES  # the joint_states names
ADC_VOLTS_PER_COUNT = 3.3 / 4095  # the Teensy 4.0's 12-bit ADC on its 3.3 V reference
HALL_COUNT_SUBDIVISIONS = 16  # a sample's Hall values are in 1/16 ADC count (firmware/PROTOCOL.md)


@dataclass(frozen=True)
class HallParams:
    quiescent_v: float = bounded(low=0.0, high=5.0, doc="output at zero field")
    sensitivity_v_per_mt: float = bounded(low=0.0, high=1.0)
    field_at_reference_mt: float = bounded(low=0.0, high=1000.0,
                                           doc="field at the reference distance")
    reference_distance_m: float = bounded(low=1e-4, high=0.1)
    gap_m: float = bounded(low=1e-4, high=0.1, doc="magnet distance at 0 rad")
    lever_m: float = bounded(low=0.0, high=0.1, doc="d(θ) = gap − lever·sin θ")
    noise_v: float = bounded(low=0.0, high=1.0,
                             doc="per ADC sample, before the 500-sample average")
    supply_v: float = bounded(low=0.0, high=5.0, doc="output saturates at 0 and this")


class HallSensor:
    """Sensor voltage as a function of the joint angle (rad), noise-free."""

    def __init__(self, params: HallParams):
        if params.lever_m >= params.gap_m:
            raise ParameterError("hall: lever_m must be smaller than gap_m (the magnet would "
                                 "touch the sensor)")
        self.params = params

    def voltage(self, angle_rad: float | np.ndarray) -> float | np.ndarray:
        p = self.params
        distance = p.gap_m - p.lever_m * np.sin(angle_rad)
        field = p.field_at_reference_mt * (p.reference_distance_m / distance) ** 3
        return np.clip(p.quiescent_v + p.sensitivity_v_per_mt * field, 0.0, p.supply_v)


@dataclass(frozen=True)
class HallCalibration:
    """angle = Σ c_k v^k per sensor (coefficients highest power first, numpy.polyval)."""

    coefficients: dict[str, tuple[float, ...]]
    source: str = ""

    @classmethod
    def fit(cls, name: str, voltages: np.ndarray, angles_rad: np.ndarray,
            degree: int = 3) -> tuple[float, ...]:
        """Least-squares polynomial through calibration points (at least degree + 1 of them)."""
        v, a = np.asarray(voltages, float), np.asarray(angles_rad, float)
        if v.shape != a.shape or v.size < degree + 1:
            raise ValueError(f"{name}: {v.size} calibration points cannot fix a degree-{degree} "
                             "polynomial")
        if np.ptp(v) <= 0.0:
            raise ValueError(f"{name}: the calibration voltages do not vary")
        return tuple(float(c) for c in np.polyfit(v, a, degree))

    def angle_rad(self, name: str, voltage: float | np.ndarray) -> float | np.ndarray:
        return np.polyval(self.coefficients[name], voltage)

    def angles_rad(self, volts: np.ndarray) -> np.ndarray:
        """Return the six joints' angles (JOINT_NAMES order) from their sensors' volts."""
        return np.array([float(self.angle_rad(joint, v)) for joint, v in zip(JOINT_NAMES, volts)])

    def save(self, path: str | Path) -> None:
        data = {"format": CALIBRATION_FORMAT, "version": 1, "source": self.source,
                "unit": "angle rad = polyval(coefficients, sensor volts)",
                "sensors": {name: list(c) for name, c in self.coefficients.items()}}
        write_text(path, json.dumps(data, indent=2) + "\n")

    @classmethod
    def for_driver(cls, value: str, *, virtual_plant: bool) -> "HallCalibration":
        """
        Return the calibration a driver publishes its joint angles with.

        ``value``: a calibration file, ``virtual`` (the shipped one, made on the virtual
        tentacle) or '' (that one for the mock driver, refused on a real device:
        ``documents.virtual_or_named``).
        """
        return cls.load(virtual_or_named(value, DEFAULT_HALL_CALIBRATION,
                                         virtual_plant=virtual_plant, what="Hall calibration",
                                         make_yours="make yours with `./tentacle calibrate-hall "
                                                    "--live` (README)",
                                         parameter="hall_calibration_file",
                                         error=ParameterError))

    @classmethod
    def load(cls, path: str | Path | None = None) -> "HallCalibration":
        path = Path(path) if path else DEFAULT_HALL_CALIBRATION
        data = read_document(path, ParameterError, "Hall calibration", CALIBRATION_FORMAT, (1,),
                             "re-run ./tentacle calibrate-hall")
        sensors = data.get("sensors", {})
        if not isinstance(sensors, dict):
            raise ParameterError(f"{path}: 'sensors' must be an object of axis -> coefficients")
        missing = [name for name in JOINT_NAMES if name not in sensors]
        if missing:
            raise ParameterError(f"{path}: no calibration for {', '.join(missing)}")
        coefficients = {}
        for name in JOINT_NAMES:
            values = sensors[name]
            if (not isinstance(values, list) or not values
                    or not all(isinstance(c, (int, float)) and math.isfinite(c) for c in values)):
                raise ParameterError(f"{path}: sensors.{name} must be a list of finite numbers")
            coefficients[name] = tuple(float(c) for c in values)
        return cls(coefficients, str(data.get("source", "")))


def read_points(path: str | Path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """
    Read calibration points from a CSV of ``axis,angle_deg,volts`` rows.

    Calibration points from a CSV of ``axis,angle_deg,volts`` rows (a header line is
    allowed): axis -> (volts, angles rad). Errors name the file and the line.
    """
    import csv
    points: dict[str, tuple[list[float], list[float]]] = {}
    path = Path(path)
    rows = list(csv.reader(read_text(path, ParameterError)[0].splitlines()))
    for number, row in enumerate(rows, 1):
        if not row or row[0].strip().startswith("#") or row[0].strip() == "axis":
            continue
        if len(row) != 3:
            raise ParameterError(f"{path}:{number}: expected axis,angle_deg,volts, got {len(row)} "
                                 "fields")
        axis = row[0].strip()
        if axis not in JOINT_NAMES:
            raise ParameterError(f"{path}:{number}: unknown axis '{axis}' "
                                 f"({' '.join(JOINT_NAMES)})")
        try:
            angle, volts = float(row[1]), float(row[2])
        except ValueError:
            raise ParameterError(f"{path}:{number}: angle and volts must be numbers") from None
        if not (math.isfinite(angle) and math.isfinite(volts)):
            raise ParameterError(f"{path}:{number}: angle and volts must be finite")
        v, a = points.setdefault(axis, ([], []))
        v.append(volts)
        a.append(math.radians(angle))
    return {axis: (np.array(v), np.array(a)) for axis, (v, a) in points.items()}
