"""The virtual tentacle, first cut: twelve bench springs in six antagonistic pairs.

Each joint axis (x1 y1 x2 y2 x3 y3) is driven by two SMA springs (channels 2i and 2i+1)
whose physics is the bench plant's (``BenchPlant``: Joule heating, convection, latent
heat, phase kinetics, spring mechanics, battery), each under a constant preload. The
axis angle follows the pair's length difference over the attachment arm,
θ = (u_B − u_A) / (2·arm), within ±joint_limit, and a Hall sensor per axis turns the
angle into a non-linear voltage (``hall.HallSensor``).

What this first cut leaves out, on purpose: section inertia, gravity, the coupling
between axes and the MOSFET heating of the thesis's chapter 4 (the tentacle issue's
plant). It is what the serial link needs behind the firmware core: twelve heaters that
move six Hall readings the way real springs would.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .bench import BenchPlant, load_bench_params
from .hall import JOINT_NAMES, HallCalibration, HallParams, HallSensor
from .parameters import ParameterError, bounded, from_mapping, read_yaml

DEFAULT_TENTACLE_PARAMETERS = Path(__file__).with_name("config") / "tentacle.yaml"
CHANNELS = 12


@dataclass(frozen=True)
class TentacleParams:
    version: int = bounded(low=1, high=1)
    arm_m: float = bounded(low=1e-3, high=0.2, doc="spring attachment radius about the joint")
    joint_limit_deg: float = bounded(low=1.0, high=90.0)
    spring_preload_n: float = bounded(low=0.0, high=100.0, doc="load each spring works against")
    sample_rate_hz: float = bounded(low=1.0, high=10000.0, doc="firmware report rate (tentacle)")
    hall: HallParams


def load_tentacle_params(path: str | Path | None = None) -> TentacleParams:
    path = Path(path) if path is not None else DEFAULT_TENTACLE_PARAMETERS
    try:
        return from_mapping(TentacleParams, read_yaml(path), f"{path}:")
    except ParameterError:
        raise
    except ValueError as error:
        raise ParameterError(f"{path}: {error}") from None


class KinematicTentacle:
    """Six axes, twelve springs; ``set_duties`` / ``advance`` / ``hall_voltages``."""

    def __init__(self, params: TentacleParams | None = None, spring_params_file: str | Path | None = None):
        self.params = params or load_tentacle_params()
        spring = load_bench_params(spring_params_file, load_n=self.params.spring_preload_n)
        self.springs = [BenchPlant(spring) for _ in range(CHANNELS)]
        self.hall = HallSensor(self.params.hall)
        self._limit = math.radians(self.params.joint_limit_deg)
        self._rest = np.array([s.displacement_m for s in self.springs])

    @property
    def time_s(self) -> float:
        return self.springs[0].time_s

    def set_duties(self, duties: list[float] | np.ndarray) -> None:
        for spring, duty in zip(self.springs, duties):
            spring.set_duty(float(duty))

    def advance(self, duration_s: float) -> None:
        for spring in self.springs:
            spring.advance(duration_s)

    def angles_rad(self) -> np.ndarray:
        """Joint angles x1 y1 x2 y2 x3 y3 (rad)."""
        u = np.array([s.displacement_m for s in self.springs]) - self._rest
        theta = (u[1::2] - u[0::2]) / (2.0 * self.params.arm_m)
        return np.clip(theta, -self._limit, self._limit)

    def hall_voltages(self) -> np.ndarray:
        return np.asarray(self.hall.voltage(self.angles_rad()))

    def currents_on_a(self) -> np.ndarray:
        return np.array([s.current_on_a for s in self.springs])

    def reference_calibration(self, points: int = 13, degree: int = 3) -> HallCalibration:
        """The calibration a careful user would measure: ``points`` angles over the joint range."""
        angles = np.linspace(-self._limit, self._limit, points)
        volts = np.asarray(self.hall.voltage(angles))
        fit = HallCalibration.fit("hall", volts, angles, degree)
        return HallCalibration({name: fit for name in JOINT_NAMES},
                               source=f"virtual tentacle, {points} points over ±{self.params.joint_limit_deg}°, "
                                      f"degree {degree}")
