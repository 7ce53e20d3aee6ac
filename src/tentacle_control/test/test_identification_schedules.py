"""The identification programs, and their sample-by-sample playback against play_program's."""

from __future__ import annotations

import numpy as np
import pytest

from tentacle_control.identification_schedules import (PROGRAMS, Hold, Playback, counts_from_s,
                                                       duty_program, program_holds,
                                                       program_slice, resume_point,
                                                       temperature_holds)

PERIOD_S = 0.025  # the bench firmware's 40 Hz


def played_in_process(program) -> np.ndarray:
    """Return the duty of each sample as ``virtual_firmware.play_program`` counts them."""
    return np.concatenate([np.full(int(round(seconds / PERIOD_S)), duty)
                           for duty, seconds in program])


@pytest.mark.parametrize("name", ["forc", "pwm-grid", "thermal-pulses"])
def test_playback_gives_each_sample_the_duty_play_program_gives_it(name):
    program = duty_program(name)
    expected = played_in_process(program)
    playback = Playback(program_holds(name))
    played = np.array([playback.step(n * PERIOD_S, 25.0) for n in range(expected.size)])
    assert np.array_equal(played, expected)
    assert playback.step(expected.size * PERIOD_S, 25.0) is None  # over after its last sample
    assert playback.duration_s == pytest.approx(sum(seconds for _, seconds in program))


def test_a_stamp_a_few_nanoseconds_short_of_a_hold_end_is_still_the_next_hold():
    playback = Playback([Hold(1.0, 0.1), Hold(1.0, 0.2)])
    assert playback.step(0.0, 25.0) == 0.1
    assert playback.step(1.0 - 3e-9, 25.0) == 0.2  # float rounding of 40 periods
    assert playback.step(2.0, 25.0) is None


def test_the_temperature_grid_heats_toward_each_target_and_rests_at_zero():
    holds = temperature_holds()
    assert holds[0].target_c is None and holds[1].target_c == 25.0
    assert sum(h.target_c is not None for h in holds) == sum(range(1, 15))  # 14 alpha' levels
    playback = Playback(holds)
    assert playback.step(0.0, 22.0) == 0.0  # the rest
    t = holds[0].seconds
    duties = [playback.step(t + k * PERIOD_S, 22.0) for k in range(40)]
    assert 0.0 < duties[-1] <= 0.5  # PI on a cold reading: heating, within its clamp
    rest_again = sum(h.seconds for h in holds[:2])
    assert playback.step(rest_again, 22.0) == 0.0 and playback.pid.i_term == 0.0


@pytest.mark.parametrize("name, kwargs, message", [
    ("forc2", {}, "unknown experiment 'forc2'"),
    ("forc", {"saturation_duty": 0.0}, "saturation duty 0 is not in"),
    ("forc", {"hold_scale": 0.0}, "hold scale 0 is not in"),
    ("forc", {"curves": 1}, "1 FORC curves"),
])
def test_a_bad_program_argument_is_refused_saying_which(name, kwargs, message):
    with pytest.raises(ValueError, match=message):
        program_holds(name, **kwargs)


def test_every_program_has_holds():
    for name in PROGRAMS:
        assert len(program_holds(name)) > 10


def test_a_cut_campaign_resumes_with_the_last_saturating_hold_that_finished():
    holds = [Hold(30.0), Hold(70.0, 0.05), Hold(200.0), Hold(70.0, 0.1), Hold(200.0)]
    assert resume_point(holds, 250.0) == 0.0  # the 200 s rest has not finished: the first one
    assert resume_point(holds, 310.0) == 100.0  # it has: played again from its start
    assert counts_from_s(holds, 100.0) == 300.0 and counts_from_s(holds, 0.0) == 0.0
    assert [h.seconds for h in program_slice(holds, 100.0, 330.0)] == [200.0, 30.0]
    with pytest.raises(ValueError, match="not the start of a hold"):
        program_slice(holds, 150.0)
    # a forc campaign cut anywhere resumes where the spring is saturated, never mid-curve
    forc = program_holds("forc")
    for cut in np.linspace(500.0, 10000.0, 25):
        start = resume_point(forc, cut)
        first = program_slice(forc, start)[0]
        assert first.duty in (0.0, 0.15) and first.seconds >= 60.0 and start <= cut
