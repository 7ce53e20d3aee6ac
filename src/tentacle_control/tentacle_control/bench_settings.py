"""
The bench controllers' settings as data.

The bench controllers' settings as data: one table per law (name -> default, description,
range) and the functions that build a ``BenchLoop`` from them.

The bench controller node declares each entry as a read-only ROS parameter and builds its loop
here; an offline run builds the same loop from the same parameter file's section
(``resolve``), so the two cannot drift apart. The PID gains are ``pid_parameters``'.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

from tentacle_model.documents import virtual_or_named
from tentacle_model.hysteresis import PreisachModel
from tentacle_model.thermal import DEFAULT_THERMAL_MODEL, ThermalModel, ThermalModelError

from .bench_loop import TEMPERATURE_SOURCES, BenchLoop, FfbLaw, GsLaw, PidLaw
from .cascade import CascadeConfig, FfFbCascade
from .coasting import FallingReferenceCoast
from .gain_schedule import GainScheduledPid, Schedule
from .pid import Pid, PidGains
from .thermal_guards import CAP_SETTLE_S, HeatingCap, ThermalObserver

LAWS = ("pid", "gs", "ffb")  # the bench controller's laws (bench_controller law:=...)


@dataclass(frozen=True)
class Setting:
    default: Any
    description: str
    low: float | None = None
    high: float | None = None


# The bench PID's gains when the parameter file gives none (the thesis's PID, tuned on the virtual
# bench).
PID_DEFAULTS = PidGains(3.0, 0.5, 0.3, u_clamp_max=0.5, u_clamp_min=0.0, i_clamp_max=0.5,
                        i_clamp_min=-0.5,
                        antiwindup_strategy="conditional_integration")

LOOP = {
    "rate_hz": Setting(40.0, "maximum control rate on the samples' stamps, Hz", 0.1, 1000.0),
    "channel": Setting(0, "heater channel", 0, 255),
    "stale_after_s": Setting(0.5, "no sample this long (wall time): command 0", 0.01, 60.0),
    "falling_lead_s": Setting(0.0,
                              "on a falling reference, heat off while the strain is above "
                              "reference - this "
                              "x |slope|, s (0 = off; see tentacle_control.coasting)", 0.0, 60.0),
    "falling_lead_excess_k": Setting(0.0,
                                     "the lead shrinks as this / (estimate - ambient) above this "
                                     "excess, K "
                                     "(0 = a constant lead)", 0.0, 100.0),
    "thermal_protection": Setting(True,
                                  "cap the duty on the thermal observer's estimate (leave on)"),
    "thermal_model_file": Setting("",
                                  "./tentacle identify-thermal output ('virtual', or '' with "
                                  "virtual_plant: the shipped virtual-bench model)"),
    "virtual_plant": Setting(True,
                             "the driver runs the virtual bench: '' files take the shipped ones; "
                             "false on a real device (the launch files set it from the driver)"),
    "ambient_c": Setting(math.nan, "ambient temperature, degC (NaN = the model's)"),
    "temperature_limit_c": Setting(69.0,
                                   "the cap holds the estimated wire temperature here: austenite "
                                   "saturation "
                                   "(thesis: 64) + 5 K", 30.0, 150.0),
    "cap_settle_s": Setting(CAP_SETTLE_S,
                            "the cap lets the estimate reach the limit in this time, s", 0.05,
                            60.0),
    "disagreement_cut_c": Setting(10.0,
                                  "thermocouple and observer this far apart: duty 0, latched "
                                  "until "
                                  "~/reset_thermal_fault (normal runs stay within a few K)", 1.0,
                                  100.0),
    "observer_correction_s": Setting(3.0, "time constant of the thermocouple correction, s", 0.05,
                                     600.0),
}

GS = {
    "model_file": Setting("", "hysteresis model file"),
    "load_n": Setting(math.nan, "load, N (NaN: the model's first)"),
    "slope_reference": Setting(0.04, "d(strain)/dT at which p, i, d apply, 1/K", 1e-6),
    "gain_min": Setting(0.3, "lowest schedule factor", 0.01),
    "gain_max": Setting(4.0, "highest schedule factor", 0.01),
    "standby_margin_c": Setting(2.0,
                                "pre-heat to this far below the model's heating onset while the "
                                "wire is fully "
                                "martensite, K (0 = off)", 0.0, 30.0),
    "standby_gain": Setting(0.1,
                            "pre-heating duty per K below the standby temperature (thermal "
                            "observer's "
                            "estimate)", 0.0, 10.0),
}

FFB = {
    "load_n": Setting(math.nan, "load sent with each query, N (NaN: the server's)"),
    "strain_limit_c": Setting(15.0, "|T_fb| limit, K", 0.0, 100.0),
    "strain_i_limit_c": Setting(10.0, "|integral part of T_fb| limit, K", 0.0, 100.0),
    "strain_p": Setting(30.0, "T_fb per unit strain error, K"),
    "strain_i": Setting(15.0, "T_fb per strain-error second, K/s"),
    "strain_d": Setting(0.0, "T_fb per strain/s, K s"),
    "temperature_p": Setting(0.05, "duty per K of temperature error", 0.0),
    "temperature_i": Setting(0.02, "duty per K s", 0.0),
    "duty_max": Setting(0.5, "highest duty the PI commands", 0.0, 1.0),
    "feedback_window_c": Setting(1.0, "|T - T_ff| that wakes the strain PID, K", 1e-3),
    "rearm_step": Setting(0.02, "a reference change this large is a new step", 1e-6),
    "conditional_update": Setting(False, "thesis §3.5.3: refuse a T_ff that points the wrong way"),
    "bias_time_constant_s": Setting(2.0, "low-pass of the model's output error, s (0 = off)", 0.0),
    "preview_s": Setting(2.0, "query the model this far ahead along a slow reference, s (0 = off)",
                         0.0),
    "preview_max_rate": Setting(0.05, "reference slope above which there is no preview, 1/s",
                                1e-6),
    "temperature_source": Setting("observer", f"one of {', '.join(TEMPERATURE_SOURCES)}"),
    "service_timeout_s": Setting(0.5, "no answer this long (node clock): feedback only", 0.01,
                                 60.0),
    "feedforward_rate_hz": Setting(10.0, "T_ff queries per second (node clock)", 0.1, 1000.0),
}


def resolve(settings: Mapping[str, Setting], given: Mapping[str, Any],
            where: str) -> dict[str, Any]:
    """
    Resolve every setting from ``given``, else its default.

    Every setting: ``given``'s value where it has one (a parameter file's section, say), else
    the default; a value of the wrong type or out of its range is refused naming ``where`` and the
    key. Keys of ``given`` that are not settings are left to their owner (the gains, the node's
    own).
    """
    values = {}
    for name, setting in settings.items():
        value = given.get(name, setting.default)
        kind = type(setting.default)
        if kind is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if type(value) is not kind:
            raise ValueError(f"{where}: {name} must be a {kind.__name__}, got {value!r}")
        if isinstance(value, (int, float)) and not isinstance(value,
                                                              bool) and not math.isnan(value):
            if (setting.low is not None and value < setting.low) or (setting.high is not None
                                                                     and value > setting.high):
                raise ValueError(f"{where}: {name} = {value} is outside "
                                 f"{setting.low}..{setting.high}")
        values[name] = value
    return values


def bench_loop(law: PidLaw, loop: Mapping[str, Any], on_cut=None) -> BenchLoop:
    """
    Build the loop of ``LOOP``'s values around ``law``.

    The loop of ``LOOP``'s values around ``law``: the observer on the thermal model file (or the
    shipped one), the heating cap, the coast.
    """
    try:
        model = ThermalModel.load(virtual_or_named(
            loop["thermal_model_file"], DEFAULT_THERMAL_MODEL,
            virtual_plant=loop["virtual_plant"], what="thermal model",
            make_yours="identify your spring's with `./tentacle identify-thermal` (README)",
            parameter="thermal_model_file", error=ThermalModelError))
    except ThermalModelError as error:
        raise ValueError(str(error)) from None
    ambient = loop["ambient_c"]
    observer = ThermalObserver(model, loop["observer_correction_s"],
                               None if math.isnan(ambient) else ambient)
    cap = HeatingCap(observer, loop["temperature_limit_c"], loop["cap_settle_s"])
    coast = FallingReferenceCoast(loop["falling_lead_s"], loop["falling_lead_excess_k"])
    return BenchLoop(law, observer, cap, coast, rate_hz=loop["rate_hz"],
                     protect=loop["thermal_protection"],
                     disagreement_cut_c=loop["disagreement_cut_c"], on_cut=on_cut)


def model_load(model: PreisachModel, load_n: float) -> float | None:
    """Return the load a law evaluates ``model`` at: ``load_n``, or (NaN) the model's first."""
    return load_n if math.isfinite(load_n) else next((x for x in model.loads_n
                                                      if math.isfinite(x)), None)


def gs_law(pid: Pid, gs: Mapping[str, Any], model: PreisachModel) -> GsLaw:
    """``pid`` scheduled on ``model``'s dε/dT with ``GS``'s values."""
    schedule = Schedule(gs["slope_reference"], gs["gain_min"], gs["gain_max"])
    schedule.validate()
    return GsLaw(GainScheduledPid(pid, model, schedule, model_load(model, gs["load_n"]),
                                  gs["standby_margin_c"],
                                  gs["standby_gain"]))


def ffb_law(fallback: Pid, ffb: Mapping[str, Any]) -> FfbLaw:
    """Build the cascade of ``FFB``'s values, falling back to ``fallback`` without feedforward."""
    limit, i_limit = ffb["strain_limit_c"], ffb["strain_i_limit_c"]
    strain_pid = Pid(ffb["strain_p"], ffb["strain_i"], ffb["strain_d"], u_clamp_max=limit,
                     u_clamp_min=-limit,
                     i_clamp_max=i_limit, i_clamp_min=-i_limit,
                     antiwindup_strategy="conditional_integration")
    temperature_pi = Pid(ffb["temperature_p"], ffb["temperature_i"], 0.0,
                         u_clamp_max=ffb["duty_max"],
                         u_clamp_min=0.0, antiwindup_strategy="back_calculation")
    config = CascadeConfig(feedback_window_c=ffb["feedback_window_c"],
                           rearm_step=ffb["rearm_step"],
                           conditional_update=ffb["conditional_update"],
                           bias_time_constant_s=ffb["bias_time_constant_s"],
                           preview_s=ffb["preview_s"],
                           preview_max_rate=ffb["preview_max_rate"])
    return FfbLaw(FfFbCascade(strain_pid, temperature_pi, fallback, config),
                  ffb["temperature_source"])
