"""
One tentacle axis's settings and control law.

One tentacle axis's settings and control law, as the axis_controller node and an offline
(in-process) run both build them: the thesis's antagonistic PID (``pid``) or the same law with a
thermal guard on each spring's wire and MOSFET (``recommended``, from ``ChannelGuardModel``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from tentacle_model.documents import virtual_or_named
from tentacle_model.parameters import ParameterError

from .antagonistic import AntagonisticPid, GuardedAntagonisticPid, PairThermals
from .axis_loop import AxisLoop
from .pid import Pid, PidGains
from .pid_parameters import GAIN_NAMES, gains_from
from .thermal_guards import DEFAULT_TENTACLE_GUARD, ChannelGuardModel, LumpedHeater

CONTROLLERS = ("pid", "recommended")


@dataclass(frozen=True)
class AxisSettings:
    """An axis controller's parameters besides its PID gains, with the node's defaults."""

    controller: str = "pid"
    k_ff: float = 0.25
    duty_max: float = 0.6
    rate_hz: float = 40.0
    reference_limit_deg: float = 30.0
    start_warm_s: float = 0.0
    wire_limit_c: float = 75.0
    mosfet_limit_c: float = 65.0
    guard_settle_s: float = 2.0
    guard_file: str = ""
    virtual_plant: bool = True  # '' takes the shipped guard (made on the virtual tentacle)

    @classmethod
    def from_section(cls, section: dict) -> tuple["AxisSettings", PidGains]:
        """
        Read settings and gains from a parameter section, unknown keys ignored.

        Settings and gains from a parameter section (config/tentacle.yaml's), unknown keys
        ignored: gains not given are the node's defaults (``default_gains``).
        """
        names = {f.name for f in dataclasses.fields(cls)}
        settings = cls(**{k: v for k, v in section.items() if k in names})
        defaults = default_gains(settings.duty_max)
        gains = gains_from({name: section.get(name,
                                              getattr(defaults, name)) for name in GAIN_NAMES},
                           -1.0)
        return settings, gains


def default_gains(duty_max: float) -> PidGains:
    return PidGains(1.2, 0.6, 0.0, u_clamp_max=duty_max, u_clamp_min=-duty_max,
                    i_clamp_max=duty_max,
                    i_clamp_min=-duty_max, antiwindup_strategy="conditional_integration")


def build_law(settings: AxisSettings, gains: PidGains) -> AntagonisticPid:
    """Build the axis's law; ValueError (ParameterError, ThermalModelError) on a bad setting."""
    if settings.controller not in CONTROLLERS:
        raise ValueError(f"controller '{settings.controller}' is not one of "
                         f"{', '.join(CONTROLLERS)}")
    pid = Pid(**{name: getattr(gains, name) for name in GAIN_NAMES})
    if settings.controller == "pid":
        return AntagonisticPid(pid, settings.k_ff, settings.duty_max)
    m = ChannelGuardModel.load(virtual_or_named(
        settings.guard_file, DEFAULT_TENTACLE_GUARD, virtual_plant=settings.virtual_plant,
        what="guard (channel electrics and spring thermal model)",
        make_yours="measure your channels, identify your springs (README \"The tentacle\")",
        parameter="guard_file", error=ParameterError))

    def heater(capacity: float, conductance: float, limit: float) -> LumpedHeater:
        return LumpedHeater(capacity, conductance, m.ambient_c, limit, settings.guard_settle_s)
    wires = tuple(heater(m.wire_heat_capacity_j_k, m.wire_conductance_w_k,
                         settings.wire_limit_c) for _ in range(2))
    mosfets = tuple(heater(m.mosfet_heat_capacity_j_k, m.mosfet_conductance_w_k,
                           settings.mosfet_limit_c)
                    for _ in range(2))
    return GuardedAntagonisticPid(pid, settings.k_ff, settings.duty_max,
                                  PairThermals(m.wire_full_power_w, m.mosfet_full_power_w), wires,
                                  mosfets)


def build_loop(settings: AxisSettings, gains: PidGains, phase: float) -> AxisLoop:
    return AxisLoop(build_law(settings, gains), settings.rate_hz, phase,
                    math.radians(settings.reference_limit_deg),
                    settings.start_warm_s)
