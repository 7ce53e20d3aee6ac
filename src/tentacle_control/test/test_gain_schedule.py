"""The gain schedule follows the model's dε/dT and scales the PID's error."""


import numpy as np
import pytest

from tentacle_control.gain_schedule import GainScheduledPid, Schedule
from tentacle_control.pid import Pid
from tentacle_model.forc_surface import forc_from_density
from tentacle_model.hysteresis import PreisachModel

NODES = np.arange(25.0, 64.0 + 1e-9, 3.0)
FORC = forc_from_density(NODES, lambda a,
                         b: 0.004 * np.exp(-((a - 44.0) ** 2 + (b - 36.0) ** 2) / 60.0))


def scheduled(slope_reference=0.02):
    model = PreisachModel.from_forc(NODES, NODES, FORC, offset=0.9)
    return GainScheduledPid(Pid(1.0, 0.0, 0.0), model,
                            Schedule(slope_reference, gain_min=0.25, gain_max=4.0))


def test_gain_is_low_where_the_strain_is_sensitive_and_capped_where_it_is_not():
    gs = scheduled()
    gs.observe_temperature(25.0)
    cold = gs.gain(+0.1)          # heating from saturated martensite: almost no slope
    for t in np.linspace(25, 44, 40):
        gs.observe_temperature(t)
    steep = gs.gain(+0.1)         # mid-transformation on heating
    assert cold == pytest.approx(4.0)
    assert steep < 1.0
    assert steep == pytest.approx(max(0.25, 0.02 / gs.model.slope(upward=True)))


def test_the_scheduled_error_drives_the_pid():
    gs = scheduled()
    for t in np.linspace(25, 44, 40):
        gs.observe_temperature(t)
    factor = gs.gain(0.2)
    assert gs.compute(0.2, 0.025, error_dot=0.0) == pytest.approx(factor * 0.2)


def test_invalid_schedule_is_refused():
    with pytest.raises(ValueError):
        Schedule(0.0).validate()
    with pytest.raises(ValueError):
        Schedule(0.02, gain_min=2.0, gain_max=1.0).validate()


def test_standby_preheats_only_while_the_wire_is_fully_martensite():
    model = PreisachModel.from_forc(NODES, NODES, FORC, offset=0.9)
    gs = GainScheduledPid(Pid(1.0, 0.0, 0.0), model, Schedule(0.02), standby_margin_c=2.0,
                          standby_gain=0.1)
    gs.observe_temperature(22.0)
    onset = model.inverse_detail(model.strain() + gs.ONSET_STRAIN).temperature_c
    assert 25.0 < onset < 50.0
    # Cold and fully martensite: heat toward onset - margin, proportionally, never past it.
    assert gs.standby_duty(22.0) == pytest.approx(min(0.1 * (onset - 2.0 - 22.0), 1.0))
    assert gs.standby_duty(onset - 1.0) == 0.0
    # Transformed (heated into the loop): no pre-heating, the PID alone decides.
    for t in np.linspace(22.0, 50.0, 30):
        gs.observe_temperature(t)
    gs.observe_temperature(40.0)
    assert gs.standby_duty(30.0) == 0.0
    off = GainScheduledPid(Pid(1.0, 0.0, 0.0),
                           PreisachModel.from_forc(NODES, NODES, FORC, offset=0.9),
                           Schedule(0.02))
    off.observe_temperature(22.0)
    assert off.standby_duty(22.0) == 0.0


def test_gs_feeds_its_model_what_the_model_was_identified_on():
    from tentacle_control.bench_loop import GsLaw
    for input_kind, follows in (("thermocouple", "observe_thermocouple"),
                                ("estimated", "observe_estimate")):
        model = PreisachModel.from_forc(NODES, NODES, FORC, offset=0.9)
        model.input_kind = input_kind
        model.reset(25.0)
        law = GsLaw(GainScheduledPid(Pid(1.0, 0.0, 0.0), model, Schedule(0.02)))
        ignored = "observe_estimate" if follows == "observe_thermocouple" \
            else "observe_thermocouple"
        getattr(law, ignored)(60.0)
        assert model.last_temperature_c == pytest.approx(25.0)
        getattr(law, follows)(60.0)
        assert model.last_temperature_c == pytest.approx(60.0)
