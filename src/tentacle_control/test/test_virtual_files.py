"""
A real device takes no file made on the virtual plant unless it is named.

The bench controllers' thermal model and the recommended axis law's guard default to the shipped
files, made on the virtual bench and tentacle; with ``virtual_plant`` false (the launch files set
it for serial_driver) an empty name is refused with what to do, and ``virtual`` still loads them.
"""

from __future__ import annotations

import pytest

from tentacle_control.axis_law import AxisSettings, build_law, default_gains
from tentacle_control.bench_loop import PidLaw
from tentacle_control.bench_settings import LOOP, PID_DEFAULTS, bench_loop, resolve
from tentacle_control.pid import Pid
from tentacle_model.parameters import ParameterError


def loop_of(**given):
    return bench_loop(PidLaw(Pid(**vars(PID_DEFAULTS))), resolve(LOOP, given, "test"))


def test_the_bench_observer_takes_the_virtual_model_on_a_real_device_only_by_name(tmp_path):
    assert loop_of().observer is not None  # the virtual plant: the shipped model
    with pytest.raises(ValueError, match="thermal_model_file.*identify-thermal.*:=virtual"):
        loop_of(virtual_plant=False)
    assert loop_of(virtual_plant=False, thermal_model_file="virtual").observer is not None
    with pytest.raises(ValueError, match="missing.json"):
        loop_of(virtual_plant=False, thermal_model_file=str(tmp_path / "missing.json"))


def test_the_axis_guard_takes_the_virtual_guard_on_a_real_device_only_by_name():
    gains = default_gains(0.6)
    assert build_law(AxisSettings(controller="recommended"), gains) is not None
    with pytest.raises(ParameterError, match="guard_file.*guard_file:=virtual"):
        build_law(AxisSettings(controller="recommended", virtual_plant=False), gains)
    assert build_law(AxisSettings(controller="recommended", virtual_plant=False,
                                  guard_file="virtual"), gains) is not None
    # The thesis's PID has no guard: nothing to load.
    assert build_law(AxisSettings(controller="pid", virtual_plant=False), gains) is not None
