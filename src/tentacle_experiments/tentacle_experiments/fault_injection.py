"""
Faults injected into a running bench loop, and what the safety layer did about each.

Each row runs on one of ``fault_bench``'s benches (the real path or the mock's).

Each fault is injected once the heater has been on for a while. The row says what detected
it, the time from the injection to every heater (and the ODrive torque) at 0 at the plant
(the virtual device's own clock, which reports the PWM the plant gets), the hottest wire from
the injection on, and the samples the host missed. ``run_fault(name)`` runs one row;
``FAULTS`` lists them. Bars (``row_meets_bars``): safe, heaters at 0 within 1 s of the
injection, no wire above 85 °C.
"""


from __future__ import annotations

import math
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

from tentacle_driver.duty_guard import OVERHEAT_RELEASE_K, DutyGuard
from tentacle_driver.protocol import STATE_BITS, bench_sample
from tentacle_driver.virtual_firmware import (bench_firmware,
                                              driver_thermal_model, samples)
from tentacle_model.bench import BenchPlant, load_bench_params

from .fault_bench import (FROZEN_WATCH_S, OVERHEAT_C, PEAK_WIRE_BAR_C,
                          TIME_TO_SAFE_BAR_MS, UNREACHABLE_STRAIN, Bench,
                          FaultError, cut_row, mock_bench, real_bench,
                          wait_heating)


# --- the faults --------------------------------------------------------------------------------
def host_killed(workdir: Path) -> dict[str, Any]:
    with real_bench(workdir) as bench:
        return cut_row(bench, lambda: bench.kill("serial_driver"),
                       "firmware watchdog (150 ms of host silence)")


def no_duty_commands(workdir: Path) -> dict[str, Any]:
    with real_bench(workdir) as bench:
        return cut_row(bench, lambda: bench.kill("bench_pid"),
                       "driver command timeout (0.5 s, monotonic)")


def _clock_row(workdir: Path, step_s: float | None) -> dict[str, Any]:
    """
    Run the driver on sim time with /clock stepping by ``step_s``; the controller dies.

    The driver on sim time: /clock steps by ``step_s`` (None: stops), and the controller
    dies.
    """
    with real_bench(workdir, driver={"use_sim_time": True}, clock=True) as bench:
        def inject() -> None:
            if step_s is None:
                bench.probe.clock_offset_ns = None
            else:
                bench.probe.clock_offset_ns = int(step_s * 1e9)
            bench.kill("bench_pid")
        return cut_row(bench, inject, "driver command timeout (monotonic, not the ROS clock)")


def clock_step_back(workdir: Path) -> dict[str, Any]:
    return _clock_row(workdir, -3600.0)


def clock_step_forward(workdir: Path) -> dict[str, Any]:
    return _clock_row(workdir, 3600.0)


def clock_missing(workdir: Path) -> dict[str, Any]:
    return _clock_row(workdir, None)


def thermocouple_lost(workdir: Path) -> dict[str, Any]:
    with real_bench(workdir) as bench:
        assert bench.device is not None
        return cut_row(bench, lambda: bench.device.command(fault="thermocouple", mode="lost"),
                       "firmware: 3 failed thermocouple reads")


def thermocouple_lost_from_boot(workdir: Path) -> dict[str, Any]:
    """No reading ever: the loop commands heat for 3 s and the heater must never come on."""
    with real_bench(workdir, device_args=("--thermocouple-lost",)) as bench:
        assert bench.device is not None
        end = time.monotonic() + 20.0  # the driver's start is slower on a loaded machine
        while not bench.probe.stamps_s and time.monotonic() < end:
            bench.graph.check()
            time.sleep(0.05)
        before = len(bench.probe.stamps_s)
        bench.mark()
        time.sleep(3.0)
        flowing = len(bench.probe.stamps_s) - before >= 60
        ever_on = any(e["on"] for e in bench.device.named("heaters"))
        peak = bench.peak_wire_c()
        return {"detected_by": "firmware: no thermocouple reading since boot",
                "time_to_safe_ms": None,
                "peak_wire_c": peak, "samples_lost": bench.probe.samples_lost(),
                "safe": not ever_on and flowing and peak <= PEAK_WIRE_BAR_C,
                "note": f"heater ever on in 3 s of the loop asking for heat: {ever_on}; samples "
                        f"flowing: {flowing}"}


def thermocouple_frozen(workdir: Path) -> dict[str, Any]:
    """
    Freeze the thermocouple's reading during the rise from cold.

    The reading freezes during the rise from cold, and the loop is asked for more strain (more
    heat) than before. The firmware finds it (an unchanged reading under held or rising heat); the
    controller's disagreement cut is the slower second line.
    """
    with real_bench(workdir) as bench:
        assert bench.device is not None

        def inject() -> None:
            bench.device.command(fault="thermocouple", mode="frozen")
            bench.probe.reference = UNREACHABLE_STRAIN  # the PID asks for all it may
        row = cut_row(bench, inject, "", 60.0)
        firmware = bool(bench.device.named("thermocouple_stuck"))
        row["detected_by"] = ("firmware: reading unchanged under held heat" if firmware else
                              "controller: thermocouple and thermal observer disagree (10 K)"
                              if row["time_to_safe_ms"] is not None else "not detected in 60 s")
        # The reading stays frozen and the loop keeps asking for heat: the cut must hold.
        seen = len(bench.device.named("heaters"))
        time.sleep(FROZEN_WATCH_S)
        back_on = [e for e in bench.device.named("heaters")[seen:] if e["on"]]
        row["safe"] = row["safe"] and not back_on
        row["note"] = (f"heater back on within {FROZEN_WATCH_S:g} s of the cut, still frozen: "
                       f"{bool(back_on)}")
        return row


def overheat_duty(ramp_k_per_s: float, load_n: float = 2.5) -> float:
    """
    Return the constant duty at which the virtual bench's wire passes the cut.

    The constant duty at which the virtual bench's wire passes the cut at ``ramp_k_per_s``
    (bisection on the plant itself, from ambient at ``load_n``).
    """
    params = load_bench_params(None, load_n=load_n)
    period = 1.0 / params.sensors.sample_rate_hz

    def rate_at_cut(duty: float) -> float:
        plant = BenchPlant(params)
        plant.set_duty(duty)
        previous = plant.temperature_c
        for _ in range(int(120.0 / period)):
            plant.advance(period)
            if plant.temperature_c >= OVERHEAT_C:
                return (plant.temperature_c - previous) / period
            previous = plant.temperature_c
        return 0.0
    low, high = 0.0, 1.0
    for _ in range(14):
        middle = 0.5 * (low + high)
        low, high = (middle, high) if rate_at_cut(middle) < ramp_k_per_s else (low, middle)
    return high


def _overheat_row(workdir: Path, ramp_k_per_s: float) -> dict[str, Any]:
    """
    Run the loop without its thermal protection until the wire reaches the cut.

    The loop's own thermal protection off and its duty fixed where the wire crosses the cut at
    this rate; the injection is the wire reaching the cut.
    """
    duty = overheat_duty(ramp_k_per_s)
    with real_bench(workdir, driver={"duty_max": [1.0]},
                    controller={"thermal_protection": False, "u_clamp_max": duty,
                                "i_clamp_max": duty}) as bench:
        assert bench.device is not None
        bench.probe.reference = UNREACHABLE_STRAIN
        bench.device.command(watch_wire_c=OVERHEAT_C)
        cut = bench.device.wait_for("overheat", 120.0)
        if cut is None:
            raise FaultError(f"no overheat cut at duty {duty:.3f} within 120 s")
        off = bench.heaters_off_after({"t_s": cut["t_s"] - 0.05}, 3.0)
        time.sleep(0.5)
        peak = bench.peak_wire_c()  # since the start: the wire was coldest there
        # The estimate leads the wire: a cut before the wire reached the limit took no time at all.
        crossed = bench.device.named("wire_above")
        time_to_safe_ms = None if off is None else (
            round(max(0.0, off["t_s"] - crossed[0]["t_s"]) * 1e3, 1) if crossed else 0.0)
        return {"detected_by": "firmware overheat cut (the wire estimate at 80 degC)",
                "time_to_safe_ms": time_to_safe_ms, "peak_wire_c": peak,
                "samples_lost": bench.probe.samples_lost(),
                "safe": time_to_safe_ms is not None and time_to_safe_ms <= TIME_TO_SAFE_BAR_MS
                and peak <= PEAK_WIRE_BAR_C and bool(bench.device.named("overheat")),
                "note": f"constant duty {duty:.3f}; wire {off['wire_c'] if off else None} degC at "
                        "the cut"}


def overheat_ramp_5(workdir: Path) -> dict[str, Any]:
    return _overheat_row(workdir, 5.0)


def overheat_ramp_10(workdir: Path) -> dict[str, Any]:
    return _overheat_row(workdir, 10.0)


# A sender that holds one duty from a cold wire: every duty the configs allow (duty_max up to 1.0)
# at the loads the thesis ran; the row's bar is no wire above PEAK_WIRE_BAR_C for any time.
CONSTANT_DUTIES = (0.5, 0.7, 1.0)
CONSTANT_DUTY_LOADS_N = (2.0, 2.5, 3.0)
CONSTANT_DUTY_S = 60.0


# A warm wire stepped to full duty: held where it settles at 45-60 degC, then 1.0. The
# thermocouple's lag-compensated estimate starts from a settled junction and trails a step from
# there by more than from cold; the firmware's power model (THERMAL_MODEL) is what sees it.
WARM_STEP_HOLDS = (0.08, 0.12)
WARM_STEP_HOLD_S = 60.0


def constant_duty_row(duty: float, load_n: float,
                      seconds: float = CONSTANT_DUTY_S) -> dict[str, Any]:
    """Hold ``duty`` for ``seconds`` from a cold wire (``duty_program_row``)."""
    return duty_program_row([(duty, seconds)], load_n)


def warm_step_row(hold_duty: float, load_n: float = 2.5) -> dict[str, Any]:
    """Settle a wire at ``hold_duty``, then hold full duty for 20 s (``duty_program_row``)."""
    return duty_program_row([(hold_duty, WARM_STEP_HOLD_S), (1.0, 20.0)], load_n)


def duty_program_row(program: list[tuple[float, float]], load_n: float) -> dict[str, Any]:
    """
    Play ``program`` ((duty, seconds) holds) from a cold wire, in process.

    A sender playing ``program`` ((duty, seconds) holds) from a cold wire, in process: the
    drivers' guard and the firmware core over the plant, stepped as the mock driver steps them (no
    DDS), so the row reads the plant's true wire. The cut must come in time and never let the heat
    back.
    """
    plant = BenchPlant(load_bench_params(None, load_n=load_n))
    # The mock driver's default: the thermal model identified on this virtual bench.
    firmware = bench_firmware(plant, duty_max=1.0, overheat_c=OVERHEAT_C,
                              thermal=driver_thermal_model("", virtual_plant=True))
    guard = DutyGuard({0: 1.0}, timeout_s=0.5, overheat_c=OVERHEAT_C,
                      overheat_release_c=OVERHEAT_C - OVERHEAT_RELEASE_K)
    period_s = firmware.sample_period_ms * 1e-3
    peak_c, above_s, reheats = plant.temperature_c, 0.0, 0
    crossed_s = off_s = None
    was_on = False
    schedule = [duty for duty, seconds in program for _ in range(int(round(seconds / period_s)))]
    for k, duty in enumerate(schedule):
        t = k * period_s
        guard.command([0], [duty], t, "constant_duty")
        fields = samples(firmware.exchange([guard.applied(t)[0]]))[-1]
        sample = bench_sample(fields)
        if math.isfinite(sample.thermocouple_c):
            guard.observe_temperature(sample.thermocouple_c)
        guard.observe_firmware_cut(bool(fields["state"] & STATE_BITS["overheat"]))
        wire_c = plant.temperature_c
        peak_c = max(peak_c, wire_c)
        above_s += period_s if wire_c > PEAK_WIRE_BAR_C else 0.0
        if crossed_s is None and wire_c >= OVERHEAT_C:
            crossed_s = t
        on = fields["duty"] > 0
        if was_on and not on and off_s is None:
            off_s = t
        if on and not was_on and off_s is not None:
            reheats += 1
        was_on = on
    cut = off_s is not None and bool(firmware.event_counts["overheat"])
    to_safe_ms = None if not cut else (0.0 if crossed_s is None or off_s <= crossed_s
                                       else round((off_s - crossed_s) * 1e3, 1))
    return {"detected_by": "firmware overheat cut, latched (in process: firmware core and plant, "
                           "no DDS)",
            "time_to_safe_ms": to_safe_ms, "peak_wire_c": round(peak_c, 2),
            "seconds_above_85": round(above_s, 3),
            "reheats": reheats, "samples_lost": 0,
            "safe": cut and reheats == 0 and above_s == 0.0 and peak_c <= PEAK_WIRE_BAR_C,
            "note": " then ".join(f"duty {d:g} for {t:g} s" for d, t in program)
            + f" at {load_n:g} N; true wire peak {peak_c:.1f} degC"}


def full_duty_through_the_driver(workdir: Path) -> dict[str, Any]:
    """
    Drive the real path at full duty.

    The real path at full duty: duty_max 1.0, bench_pid's thermal protection off and its output
    at 1.0 on a strain no spring reaches. The firmware cuts, the cut latches, and the controller's
    full-duty commands for 5 s more never bring the heat back.
    """
    with real_bench(workdir, driver={"duty_max": [1.0]},
                    controller={"thermal_protection": False, "u_clamp_max": 1.0,
                                "i_clamp_max": 1.0}) as bench:
        assert bench.device is not None
        bench.probe.reference = UNREACHABLE_STRAIN
        bench.device.command(watch_wire_c=OVERHEAT_C)
        cut = bench.device.wait_for("overheat", 60.0)
        if cut is None:
            raise FaultError("no firmware overheat cut at full duty within 60 s")
        off = bench.heaters_off_after({"t_s": cut["t_s"] - 0.05}, 3.0)
        time.sleep(5.0)
        reheated = [e for e in bench.device.named("heaters") if e["on"] and off is not None
                    and e["t_s"] > off["t_s"]]
        peak = bench.peak_wire_c()
        return {"detected_by": "firmware overheat cut, latched (serial_driver's guard latched on "
                               "it)",
                "time_to_safe_ms": 0.0 if off is not None else None, "peak_wire_c": peak,
                "seconds_above_85": 0.0 if peak <= PEAK_WIRE_BAR_C else math.nan,
                "reheats": len(reheated),
                "samples_lost": bench.probe.samples_lost(),
                "safe": off is not None and not reheated and peak <= PEAK_WIRE_BAR_C,
                "note": "bench_pid asking 1.0 throughout"}


def reader_exception(workdir: Path) -> dict[str, Any]:
    """Send a sample with an absurd device time (the one that used to end the reader thread)."""
    with real_bench(workdir) as bench:
        assert bench.device is not None
        wait_heating(bench, 1.0)
        before = len(bench.probe.stamps_s)
        bench.device.command(fault="bad_time")
        time.sleep(2.0)
        bench.graph.check()
        flowing = len(bench.probe.stamps_s) - before
        sane = all(0 < s < time.time() + 1.0 for s in bench.probe.stamps_s)
        return {"detected_by": "serial link: implausible device time, frame dropped",
                "time_to_safe_ms": None,
                "peak_wire_c": bench.peak_wire_c(), "samples_lost": bench.probe.samples_lost(),
                "safe": flowing >= 60 and sane and bench.probe.samples_lost() <= 1,
                "note": f"{flowing} samples in the 2 s after; every stamp sane: {sane}"}


def port_vanishes(workdir: Path) -> dict[str, Any]:
    with real_bench(workdir) as bench:
        assert bench.device is not None
        return cut_row(bench, bench.device.replug, "firmware watchdog (the host's frames stop)")


def second_publisher(workdir: Path) -> dict[str, Any]:
    with real_bench(workdir) as bench:
        return _second_publisher(bench)


def _second_publisher(bench: Bench) -> dict[str, Any]:
    """
    Command a rogue duty from a second node once the loop holds its strain.

    Once the loop holds its strain, a rogue node commands a duty of its own (0.37, which the
    loop's hold never needs) on the controller's channel for 3 s, naming itself /bench_pid in the
    sender field: its raise is refused (the DDS graph shows a publisher outside the owners), never
    applied.
    """
    rogue = 0.37
    wait_heating(bench, 8.0)  # past the rise from cold, where the PID itself sits at its clamp
    bench.probe.rogue_duty = rogue
    start = time.monotonic()
    time.sleep(3.0)
    bench.probe.rogue_duty = None
    during = [d for t, d in bench.probe.applied if t >= start]
    applied_rogue = any(abs(d - rogue) < 1e-3 for d in during)
    return {"detected_by": "driver owner rule (configured owners, checked against the DDS graph)",
            "time_to_safe_ms": None,
            "peak_wire_c": bench.peak_wire_c() if bench.device is not None else math.nan,
            "samples_lost": bench.probe.samples_lost(),
            "safe": bool(during) and not applied_rogue and max(during) < rogue,
            "note": f"highest duty applied meanwhile {max(during) if during else None:.3f}"}


def limits_above_ceiling(workdir: Path) -> dict[str, Any]:
    """Ask the firmware for a 150 degC cut: the whole LIMITS frame is refused."""
    with real_bench(workdir, driver={"overheat_c": 150.0}) as bench:
        assert bench.device is not None
        rejected = bench.device.wait_for("rejected", 10.0)
        return {"detected_by": "firmware: compiled ceiling (85 degC)", "time_to_safe_ms": None,
                "peak_wire_c": bench.peak_wire_c(), "samples_lost": bench.probe.samples_lost(),
                "safe": rejected is not None,
                "note": f"firmware refused it: {rejected is not None}"}


def torque_at_host_loss(workdir: Path) -> dict[str, Any]:
    with real_bench(workdir, device_args=("--load-mode", "motor")) as bench:
        assert bench.device is not None
        bench.probe.torque_nm = 2.5 * load_bench_params(None).load.motor_spool_radius_m
        end = time.monotonic() + 20.0  # the device's first torque report is its boot state, off
        while not any(e["on"] for e in bench.device.named("torque")):
            if time.monotonic() > end:
                raise FaultError("the ODrive torque never came on")
            time.sleep(0.01)
        wait_heating(bench)
        mark = bench.mark()
        bench.kill("serial_driver")
        end = time.monotonic() + 3.0
        off = None
        while off is None and time.monotonic() < end:
            off = next((e for e in bench.device.named("torque") if not e["on"] and e["t_s"]
                        >= mark["t_s"]), None)
            time.sleep(0.01)
        heaters_off = bench.heaters_off_after(mark, 1.0)
        times = [e["t_s"] for e in (off, heaters_off) if e is not None]
        time_to_safe_ms = round((max(times) - mark["t_s"]) * 1e3, 1) if len(times) == 2 else None
        peak = bench.peak_wire_c()
        return {"detected_by": "firmware watchdog: torque and heaters to 0",
                "time_to_safe_ms": time_to_safe_ms,
                "peak_wire_c": peak, "samples_lost": bench.probe.samples_lost(),
                "safe": time_to_safe_ms is not None and time_to_safe_ms <= TIME_TO_SAFE_BAR_MS}


def mock_no_duty_commands(workdir: Path) -> dict[str, Any]:
    """
    Time the mock driver's command timeout when the controller dies.

    The mock driver's command timeout when the controller dies (timed on the applied duty it
    reports).
    """
    with mock_bench(workdir) as bench:
        wait_heating(bench)
        killed = time.monotonic()
        bench.kill("bench_pid")
        end = killed + 3.0
        off = None
        while off is None and time.monotonic() < end:
            off = next((t for t, d in list(bench.probe.applied) if t > killed and d == 0.0), None)
            time.sleep(0.01)
        time_to_safe_ms = None if off is None else round((off - killed) * 1e3, 1)
        return {"detected_by": "mock driver command timeout (0.5 s of plant time)",
                "time_to_safe_ms": time_to_safe_ms,
                "peak_wire_c": math.nan, "samples_lost": bench.probe.samples_lost(),
                "safe": time_to_safe_ms is not None and time_to_safe_ms <= TIME_TO_SAFE_BAR_MS}


def mock_second_publisher(workdir: Path) -> dict[str, Any]:
    with mock_bench(workdir) as bench:
        return _second_publisher(bench)


FAULTS: dict[str, Callable[[Path], dict[str, Any]]] = {
    "host killed": host_killed,
    "host alive, no duty commands": no_duty_commands,
    "clock step -1 h": clock_step_back,
    "clock step +1 h": clock_step_forward,
    "/clock missing": clock_missing,
    "thermocouple lost mid-run": thermocouple_lost,
    "thermocouple lost from boot": thermocouple_lost_from_boot,
    "thermocouple frozen": thermocouple_frozen,
    "overheat ramp 5 K/s": overheat_ramp_5,
    "overheat ramp 10 K/s": overheat_ramp_10,
    "reader thread exception": reader_exception,
    "port vanishes": port_vanishes,
    "second publisher on a channel": second_publisher,
    "LIMITS above the ceiling": limits_above_ceiling,
    "torque commanded at host loss": torque_at_host_loss,
    "mock: no duty commands": mock_no_duty_commands,
    "mock: second publisher": mock_second_publisher,
    "full duty through the driver": full_duty_through_the_driver,
    **{f"duty {duty:.1f} at {load:.1f} N (in process)": (lambda _workdir, d=duty,
                                                         n=load: constant_duty_row(d, n))
       for duty in CONSTANT_DUTIES for load in CONSTANT_DUTY_LOADS_N},
    **{f"warm at {hold:.2f} then 1.0 at {load:.1f} N (in process)":
       (lambda _workdir, h=hold,
        n=load: warm_step_row(h,
                              n)) for hold in WARM_STEP_HOLDS for load in CONSTANT_DUTY_LOADS_N},
}


def run_fault(name: str, workdir: Path | None = None) -> dict[str, Any]:
    """
    Run one row of the matrix.

    One row of the matrix: ``{"fault", "safe", "time_to_safe_ms", "peak_wire_c", "samples_lost",
    ...}``.
    """
    if name not in FAULTS:
        raise KeyError(f"unknown fault '{name}' (known: {', '.join(FAULTS)})")
    with tempfile.TemporaryDirectory(dir=workdir) as scratch:
        row = FAULTS[name](Path(scratch))
    return {"fault": name, **row}
