"""
The thesis's identification programs, defined once, and their sample-by-sample playback.

A program is a list of holds: a duty for some seconds, or (Appendix D's forc-temperature) a
thermocouple temperature held for some seconds by a PI loop. ``Playback`` gives the duty for
each sample from the sample's time and the thermocouple's reading, so that the same program
plays in process on the virtual bench (``tentacle_experiments.identification_programs``) and
through the graph on whichever driver runs (``program_player``), real or mock.

- ``forc``: §3.2.2. Cooling FORCs: from martensite, heat by a duty to alpha', then duty 0
  down to beta0. Heating FORCs: from austenite (15 %), cool by a duty to beta', then heat.
- ``pwm-grid``: Appendix E. Steady states on the duty grid 0..15 % in 0.75 % steps,
  45 s each: from martensite to alpha', then down through every beta' < alpha'.
- ``excitation``: random duty holds (for least squares) with a major loop first.
- ``thermal-pulses``: first three probes of 0.1 % duty (150 s, each after a 120 s rest): the
  PWM runs, the wire barely warms, so the thermocouple shows its PWM pickup (App. D) nearly
  alone; then 1-3 s pulses of 30-50 % duty from holds at 0, 6 and 12 %: the fast heating
  that the thermal model's heat capacities and the sensor lag are fitted on.
- ``forc-temperature``: Appendix D. A PI temperature loop on the thermocouple drives
  the grid 25..64 degC (3 K): with the PWM-induced drift it tracks a moving reading,
  so the wire's true temperature leaves the intended monotone path.
"""

from __future__ import annotations

import bisect
import itertools
from dataclasses import dataclass, replace

import numpy as np

from tentacle_model.duty_programs import SATURATION_DUTY, DutyProgram

from .pid import Pid

PROGRAMS = ("forc", "pwm-grid", "excitation", "forc-temperature", "thermal-pulses")
# reversal curves per branch: 14 steps of the saturation duty, about 2.8 h of bench time
FORC_CURVES = 14
# Appendix D's grid: beta0 .. alpha0 in 3 K, each temperature held 45 s, a 120 s rest at duty 0
# before each alpha'
TEMPERATURE_GRID_C = (25.0, 64.0, 3.0)
TEMPERATURE_DWELL_S = 45.0
TEMPERATURE_REST_S = 120.0
# a sample this close to a hold's end (float rounding of n periods) belongs to the next hold
BOUNDARY_TOLERANCE_S = 1e-6


def temperature_pid() -> Pid:
    """Return Appendix D's PI loop from the thermocouple's error (K) to the duty."""
    return Pid(0.02, 0.002, 0.0, u_clamp_max=0.5, u_clamp_min=0.0,
               antiwindup_strategy="conditional_integration")


def ramp(start: float, end: float, seconds: float, step_s: float = 5.0) -> DutyProgram:
    """Return a duty ramp as short holds (the firmware takes one duty per command)."""
    count = max(1, int(round(seconds / step_s)))
    return [(start + (end - start) * (k + 1) / count, step_s) for k in range(count)]


def forc_program(curves: int = FORC_CURVES,
                 heating_ramp_s: float = 240.0) -> tuple[DutyProgram, DutyProgram]:
    """
    (cooling FORCs, heating FORCs) as duty holds.

    Cooling curves step the duty to 0 as the thesis did (no PWM, so no thermocouple
    drift). Heating curves ramp the duty to saturation over ``heating_ramp_s`` instead of
    stepping it, so that the wire heats slowly enough for the lagging thermocouple to
    follow (measured: dual-model major-loop error 10 % with a step, 3 % with the ramp).
    """
    duties = [SATURATION_DUTY * (k + 1) / curves for k in range(curves)]
    cooling: DutyProgram = [(0.0, 30.0)]
    for d in duties:
        cooling += [(d, 70.0), (0.0, 200.0)]
    heating: DutyProgram = [(SATURATION_DUTY, 90.0)]
    for d in reversed([0.0] + duties[:-1]):
        up = ramp(d, SATURATION_DUTY,
                  heating_ramp_s) if heating_ramp_s > 0 else [(SATURATION_DUTY, 1.0)]
        heating += [(d, 150.0)] + up[:-1] + [(SATURATION_DUTY, 60.0)]
    return cooling, heating


def pwm_grid_program(step: float = 0.0075, dwell_s: float = 45.0) -> DutyProgram:
    levels = [round(k * step, 6) for k in range(int(round(SATURATION_DUTY / step)) + 1)]
    program: DutyProgram = []
    for i, alpha in enumerate(levels):
        program += [(0.0, 120.0), (alpha, dwell_s)]
        program += [(beta, dwell_s) for beta in reversed(levels[:i])]
    return program


# The probes' duty: the PWM switches at the full on-current, while the wire takes 0.1 % of the
# power (a few tenths of a kelvin at the bench's conductance); 150 s holds fit
# thermal_identification's PICKUP_PROBE_HOLD_S and TAIL_S.
PICKUP_PROBE_DUTY = 0.001


def thermal_pulses_program() -> DutyProgram:
    """
    Return the thermal-pulses program.

    Pickup probes, then short high-duty pulses from cold, warm and hot holds: the fast heating
    the grid never shows.
    """
    program: DutyProgram = [(0.0, 30.0)]
    for _ in range(3):
        program += [(0.0, 120.0), (PICKUP_PROBE_DUTY, 150.0)]
    for hold in (0.0, 0.06, 0.12):
        program.append((hold, 90.0))
        for duty, seconds in ((0.5, 1.0), (0.5, 2.0), (0.3, 3.0)):
            program += [(duty, seconds), (hold, 45.0)]
    return program + [(0.0, 120.0)]


def excitation_program(seconds: float = 3000.0, seed: int = 7) -> DutyProgram:
    rng = np.random.default_rng(seed)
    program: DutyProgram = [(0.0, 30.0), (SATURATION_DUTY, 90.0), (0.0, 200.0)]
    total = sum(d for _, d in program)
    while total < seconds:
        hold = float(rng.uniform(8.0, 45.0))
        program.append((float(rng.uniform(0.0, SATURATION_DUTY)), hold))
        total += hold
    return program


def scaled(program: DutyProgram, duty_factor: float, hold_factor: float = 1.0) -> DutyProgram:
    """
    Scale ``program``'s duties by ``duty_factor`` and its holds by ``hold_factor``.

    The same experiment for a spring that saturates at another duty (every duty times
    ``duty_factor``, at most 1) and settles at another pace (every hold times ``hold_factor``).
    """
    return [(min(duty * duty_factor, 1.0), seconds * hold_factor) for duty, seconds in program]


def duty_program(name: str, saturation_duty: float = SATURATION_DUTY, hold_scale: float = 1.0,
                 *, curves: int = FORC_CURVES) -> DutyProgram | None:
    """
    Return experiment ``name``'s duty schedule, scaled to the spring; None for forc-temperature.

    forc-temperature holds temperatures, not duties (``temperature_holds``).
    """
    factor = saturation_duty / SATURATION_DUTY
    if name == "forc":
        cooling, heating = forc_program(curves)
        return scaled(cooling + heating, factor, hold_scale)
    builders = {"pwm-grid": pwm_grid_program, "excitation": excitation_program,
                "thermal-pulses": thermal_pulses_program}
    return scaled(builders[name](), factor, hold_scale) if name in builders else None


@dataclass(frozen=True)
class Hold:
    """One hold of a program: ``duty`` for ``seconds``, or the thermocouple at ``target_c``."""

    seconds: float
    duty: float = 0.0
    target_c: float | None = None


def temperature_holds(hold_scale: float = 1.0) -> list[Hold]:
    """Appendix D's grid as holds: rest at duty 0, alpha', then down through every beta'."""
    low, high, step = TEMPERATURE_GRID_C
    grid = np.arange(low, high + 1e-9, step)
    holds: list[Hold] = []
    for i, alpha in enumerate(grid):
        holds.append(Hold(TEMPERATURE_REST_S * hold_scale))
        holds += [Hold(TEMPERATURE_DWELL_S * hold_scale, target_c=float(t))
                  for t in [alpha, *grid[:i][::-1]]]
    return holds


def check_program_arguments(name: str, saturation_duty: float, hold_scale: float,
                            curves: int) -> None:
    """Raise ValueError, saying which, for an unknown program or an argument out of range."""
    if name not in PROGRAMS:
        raise ValueError(f"unknown experiment '{name}' (known: {', '.join(PROGRAMS)})")
    if not 0.0 < saturation_duty <= 1.0:
        raise ValueError(f"saturation duty {saturation_duty:g} is not in (0, 1]")
    if not 0.0 < hold_scale <= 100.0:
        raise ValueError(f"hold scale {hold_scale:g} is not in (0, 100]")
    if not 2 <= curves <= 50:
        raise ValueError(f"{curves} FORC curves: 2 .. 50 per branch")


def program_holds(name: str, saturation_duty: float = SATURATION_DUTY, hold_scale: float = 1.0,
                  *, curves: int = FORC_CURVES) -> list[Hold]:
    """Return program ``name`` as holds, checked (``check_program_arguments``) and scaled."""
    check_program_arguments(name, saturation_duty, hold_scale, curves)
    program = duty_program(name, saturation_duty, hold_scale, curves=curves)
    if program is None:
        return temperature_holds(hold_scale)
    return [Hold(seconds, duty) for duty, seconds in program]


# A hold that erases the hysteresis memory, whatever came before: duty 0 (martensite) or the
# saturation duty and above (austenite), this long at the thesis spring's pace (7 s time
# constant: the forc heating branch's 60 s at saturation, the grid's 120 s rests).
SATURATING_HOLD_S = 60.0


def saturating(hold: Hold, saturation_duty: float, hold_scale: float) -> bool:
    """Tell whether ``hold`` leaves the spring saturated, its history erased (a resume point)."""
    return (hold.target_c is None and hold.seconds >= SATURATING_HOLD_S * hold_scale - 1e-9
            and (hold.duty == 0.0 or hold.duty >= saturation_duty - 1e-9))


def resume_point(holds: list[Hold], played_s: float, saturation_duty: float = SATURATION_DUTY,
                 hold_scale: float = 1.0) -> float:
    """
    Return the program time a campaign cut at ``played_s`` resumes from (a hold's start).

    The start of the last saturating hold that finished before the cut. After a break the spring
    is cold, not where the program left it: the resumed piece plays that hold again, which
    erases the break from the spring's state, and its record counts from the hold's end
    (``counts_from_s``), where the cut piece's stops. 0 when none has finished (start again).
    """
    start = 0.0
    best = 0.0
    for hold in holds:
        end = start + hold.seconds
        if end > played_s + BOUNDARY_TOLERANCE_S:
            break
        if saturating(hold, saturation_duty, hold_scale):
            best = start
        start = end
    return best


def counts_from_s(holds: list[Hold], start_s: float) -> float:
    """Return where a piece that starts at ``start_s`` counts from: its first hold's end (0: 0)."""
    if start_s <= 0.0:
        return 0.0
    return start_s + program_slice(holds, start_s)[0].seconds


def program_slice(holds: list[Hold], start_s: float = 0.0,
                  stop_s: float | None = None) -> list[Hold]:
    """
    Return the holds from program time ``start_s`` (a hold's start) to ``stop_s``.

    ``stop_s`` None: to the end; a hold it cuts is shortened. ValueError for a ``start_s`` that is
    not a hold's start (a resume starts a hold from its beginning, ``resume_point``).
    """
    ends = list(itertools.accumulate(hold.seconds for hold in holds))
    starts = [0.0] + ends[:-1]
    first = next((k for k, t in enumerate(starts) if abs(t - start_s) <= 1e-6), None)
    if first is None:
        raise ValueError(f"program time {start_s:g} s is not the start of a hold")
    sliced = []
    for hold, begin in zip(holds[first:], starts[first:]):
        if stop_s is not None and begin >= stop_s - BOUNDARY_TOLERANCE_S:
            break
        seconds = hold.seconds if stop_s is None else min(hold.seconds, stop_s - begin)
        sliced.append(replace(hold, seconds=seconds))
    if not sliced:
        raise ValueError(f"nothing of the program lies between {start_s:g} and {stop_s:g} s")
    return sliced


class Playback:
    """
    A program played sample by sample: each sample's duty from its time and the thermocouple.

    ``step``'s ``elapsed_s`` counts from the program's first sample (0 there); callers with
    stamps of a large clock (epoch nanoseconds) subtract in integers first, so that 25 ms
    steps stay exact. Hold k runs while the time is in [start_k, start_k + seconds_k), as
    ``play_program`` counts its samples. A temperature hold's PI loop starts afresh after each
    rest, as Appendix D's did.
    """

    def __init__(self, holds: list[Hold]):
        if not holds:
            raise ValueError("a program needs at least one hold")
        self.holds = holds
        self.ends_s = list(itertools.accumulate(hold.seconds for hold in holds))
        self.duration_s = self.ends_s[-1]
        self.pid = temperature_pid()
        self.hold_index = 0
        self._last_s: float | None = None

    def step(self, elapsed_s: float, thermocouple_c: float) -> float | None:
        """Return the duty for the sample at ``elapsed_s``, or None once the program is over."""
        index = bisect.bisect_right(self.ends_s, elapsed_s + BOUNDARY_TOLERANCE_S)
        if index >= len(self.holds):
            return None
        hold = self.holds[index]
        dt = 0.0 if self._last_s is None else elapsed_s - self._last_s
        self._last_s = elapsed_s
        self.hold_index = index
        if hold.target_c is None:
            self.pid.reset()
            return hold.duty
        return self.pid.compute(hold.target_c - thermocouple_c, dt)
