"""
The identification programs through the node graph: program_player's RunProgram action.

The same program the in-process path plays, played by program_player through mock_driver (faster
than real time, in lockstep) and through serial_driver over a virtual device's pty (real time, as
on a Teensy): the applied duty follows the program's holds sample by sample, the bag says it
finished, and a cancelled goal leaves the heater at 0 and its bag marked unfinished.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from graph_helpers import Probe, start_graph
from tentacle_bag import read_bag, run_finished
from tentacle_bringup import (IDENTIFICATION_CONFIG, NodeSpec, by_role, identification_graph,
                              share_config)
from tentacle_control.identification_schedules import (Playback, program_holds, program_slice,
                                                       resume_point)
from tentacle_control.program_player import ACTION_NAME, PLAYING_MESSAGE
from tentacle_experiments import ProgramRun, read_histories, run_program_graph
from tentacle_model import topics
from tentacle_model.bench import SATURATION_DUTY
from tentacle_msgs.action import RunProgram

pytestmark = pytest.mark.graph

# Two counts of the firmware's 16-bit duty (protocol.DUTY_FULL): the applied duty is rounded
# to one.
DUTY_TOLERANCE = 2.0 / 65535


def program_agreement(bag, holds, lags: tuple[int, ...] = (1,)) -> tuple[float, int]:
    """
    Return the share of applied samples whose duty is the program's, and their number.

    The duty a sample reports was applied while it was taken: the player's answer to sample k
    drives sample k + 1 (``lags`` (1,)), later over a real-time link on a busy machine.
    """
    series = read_bag(bag, [topics.DUTY_CYCLE_APPLIED, topics.EXPERIMENT_INFO,
                            topics.BENCH_TEMPERATURE])
    info = json.loads(series[topics.EXPERIMENT_INFO].messages[-1].data)
    applied = series[topics.DUTY_CYCLE_APPLIED]
    stamps = np.asarray(applied.time_ns)
    duty = np.array([m.duty[0] for m in applied.messages])
    playing = stamps >= info["start_ns"]
    # A temperature hold answers each sample from its thermocouple: replayed on the recorded one.
    thermocouple = series[topics.BENCH_TEMPERATURE]
    readings = np.array([m.temperature for m in thermocouple.messages])
    reading_at = np.clip(np.searchsorted(np.asarray(thermocouple.time_ns), stamps, side="right")
                         - 1, 0, readings.size - 1)
    playback = Playback(holds)
    expected = []
    for stamp, index in zip(stamps[playing], reading_at[playing]):
        value = playback.step((stamp - info["start_ns"]) * 1e-9, float(readings[index]))
        expected.append(np.nan if value is None else value)
    expected = np.array(expected)
    inside = np.isfinite(expected)
    reported, wanted = duty[playing][inside], expected[inside]
    last = max(lags)
    hit = np.zeros(reported.size - last, dtype=bool)
    for lag in lags:
        hit |= np.abs(reported[lag:reported.size - last + lag] - wanted[:reported.size - last]) \
            <= DUTY_TOLERANCE
    return float(np.mean(hit)), int(hit.size)


def test_a_program_plays_through_mock_driver_hold_by_hold_and_its_bag_says_finished(tmp_path):
    run = ProgramRun("forc", curves=2, hold_scale=0.05, rate_factor=30.0)
    result = run_program_graph(run, tmp_path / "forc",
                               domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    assert result.finished, result.message
    assert run_finished(tmp_path / "forc") is True
    holds = program_holds("forc", hold_scale=0.05, curves=2)
    share, samples = program_agreement(tmp_path / "forc", holds)
    assert samples >= 0.98 * run.duration_s() * 40  # every sample of the program, at 40 Hz
    assert share > 0.995, share
    info = json.loads(read_bag(tmp_path / "forc", [topics.EXPERIMENT_INFO])
                      [topics.EXPERIMENT_INFO].messages[-1].data)
    assert info["experiment"] == "forc" and info["load_n"] == 2.5 and info["curves"] == 2


# Each scaled to about 2 min of bench time: holds of half a second or more at 40 Hz.
OTHER_PROGRAMS = {"pwm-grid": 0.01, "thermal-pulses": 0.1, "forc-temperature": 0.02,
                  "excitation": 0.03}


@pytest.mark.parametrize("program", sorted(OTHER_PROGRAMS))
def test_every_other_program_plays_through_mock_driver_as_defined(tmp_path, program):
    """The rest of the campaign's programs, forc-temperature's PI on the thermocouple included."""
    hold_scale = OTHER_PROGRAMS[program]
    run = ProgramRun(program, hold_scale=hold_scale, rate_factor=30.0)
    result = run_program_graph(run, tmp_path / program,
                               domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    assert result.finished, result.message
    share, samples = program_agreement(tmp_path / program,
                                       program_holds(program, hold_scale=hold_scale))
    assert samples >= 0.98 * run.duration_s() * 40
    assert share > 0.995, share


def test_a_cancelled_program_leaves_the_heater_at_zero_and_its_bag_unfinished(tmp_path):
    nodes = by_role(identification_graph())
    config = share_config(IDENTIFICATION_CONFIG)
    graph = start_graph(tmp_path,
                        NodeSpec.of(nodes["recorder"], config, {"output": str(tmp_path / "bag")}),
                        NodeSpec.of(nodes["player"], config),
                        NodeSpec.of(nodes["driver"], config, {"wait_for_subscribers": 1}))
    probe = Probe("canceller")
    from rclpy.action import ActionClient
    client = ActionClient(probe.node, RunProgram, ACTION_NAME)
    try:
        assert probe.spin_until(client.server_is_ready, 60.0)
        # excitation: 30 s at 0, then 90 s at saturation; scaled, the heater is on from 1.5 s
        sent = client.send_goal_async(RunProgram.Goal(program="excitation", load_n=2.5,
                                                      hold_scale=0.05))
        assert probe.spin_until(sent.done, 30.0) and sent.result().accepted
        handle = sent.result()
        assert probe.spin_until(lambda: graph.log_has("program_player", PLAYING_MESSAGE), 60.0)
        probe.spin_for(3.5)
        handle.cancel_goal_async()
        result = handle.get_result_async()
        assert probe.spin_until(result.done, 10.0)
        assert not result.result().result.finished
        assert "cancelled" in result.result().result.message
        probe.spin_for(1.0)
    finally:
        probe.close()
        graph.stop()
    series = read_bag(tmp_path / "bag", [topics.DUTY_CYCLE_APPLIED])[topics.DUTY_CYCLE_APPLIED]
    duty = np.array([m.duty[0] for m in series.messages])
    on = np.flatnonzero(np.abs(duty - SATURATION_DUTY) <= DUTY_TOLERANCE)
    assert on.size > 40, "the heater never reached the program's saturation hold"
    assert np.all(duty[on[-1] + 3:] == 0.0), "the heater stayed on after the cancel"
    assert run_finished(tmp_path / "bag") is False


# Over the pty in real time, about 16 s: its PI loop closes through the link, so the player
# answers each sample of the device from that sample's thermocouple (the duty programs' holds
# take the same path without reading it).
PTY_PROGRAMS = {"forc-temperature": 0.0025}


@pytest.mark.parametrize("program", sorted(PTY_PROGRAMS))
def test_a_program_plays_over_a_virtual_device_in_real_time_from_the_command_line(tmp_path,
                                                                                  program):
    """``./tentacle experiment PROGRAM --driver serial``: the Teensy's path, on a pty."""
    hold_scale = PTY_PROGRAMS[program]
    command = [sys.executable, "-m", "tentacle_experiments", "experiment", program,
               "--driver", "serial", "--hold-scale", str(hold_scale), "--self-sensing", "--out",
               str(tmp_path / "run")]
    result = subprocess.run(command, capture_output=True, text=True, timeout=240)
    assert result.returncode == 0, result.stderr[-3000:]
    assert "through the graph on a virtual device on a pty" in result.stderr
    assert run_finished(tmp_path / "run") is True
    share, samples = program_agreement(tmp_path / "run", program_holds(program,
                                                                       hold_scale=hold_scale),
                                       lags=(1, 2, 3, 4, 5))  # up to 125 ms late
    assert samples > 500 and share > 0.97, (share, samples)
    # --self-sensing: the device's RESISTANCE frames reached the bag through serial_driver.
    resistance = read_bag(tmp_path / "run", [topics.BENCH_RESISTANCE])[topics.BENCH_RESISTANCE]
    assert len(resistance.messages) > 0.3 * samples
    assert np.all((resistance.values("resistance") > 1.0)
                  & (resistance.values("resistance") < 1.5))
    refused = subprocess.run(command[:-2] + ["--rate-factor", "20", "--out",
                                             str(tmp_path / "fast")],
                             capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and "real time" in refused.stderr, refused.stderr


def test_ctrl_c_keeps_a_readable_unfinished_bag_and_resume_completes_the_campaign(tmp_path):
    """Ctrl-C mid-campaign, then ``--resume BAG``: two bags that identification joins as one."""
    command = [sys.executable, "-m", "tentacle_experiments", "experiment", "forc", "--driver",
               "mock", "--curves", "2", "--hold-scale", "0.2", "--rate-factor", "20"]
    cut = subprocess.Popen(command + ["--out", str(tmp_path / "piece1")], stderr=subprocess.PIPE,
                           text=True)
    lines: list[str] = []
    reader = threading.Thread(target=lambda: lines.extend(cut.stderr), daemon=True)
    reader.start()
    try:
        # A quarter of the program's 310 s (its progress line says so, however fast the machine
        # runs it) is past the first curve's 40 s rest: a saturating hold has finished.
        deadline = time.monotonic() + 180.0
        while not any("25 %" in line for line in lines):
            assert time.monotonic() < deadline and cut.poll() is None, "".join(lines)[-2000:]
            time.sleep(0.2)
        cut.send_signal(signal.SIGINT)
        cut.wait(timeout=60)
        reader.join(timeout=10)
        stderr = "".join(lines)
    finally:
        cut.kill()
    assert cut.returncode == 130, stderr[-2000:]
    assert "heater is off" in stderr and run_finished(tmp_path / "piece1") is False
    resumed = subprocess.run(command + ["--resume", str(tmp_path / "piece1"),
                                        "--out", str(tmp_path / "piece2")],
                             capture_output=True, text=True, timeout=240)
    assert resumed.returncode == 0, resumed.stderr[-3000:]
    assert "resuming from" in resumed.stderr
    infos = [json.loads(read_bag(tmp_path / name, [topics.EXPERIMENT_INFO])
                        [topics.EXPERIMENT_INFO].messages[-1].data)
             for name in ("piece1", "piece2")]
    assert infos[1]["campaign"] == infos[0]["campaign"] and infos[1]["finished"] is True
    holds = program_holds("forc", hold_scale=0.2, curves=2)
    start = infos[1]["start_at_s"]
    assert start > 0.0
    assert resume_point(holds, infos[1]["counts_from_s"], hold_scale=0.2) == start
    replayed = program_slice(holds, start)[0]
    assert replayed.duty in (0.0, SATURATION_DUTY) and replayed.seconds >= 0.2 * 60.0
    # in this process (workers=1): forking one that has run DDS nodes can crash the child
    by_load, _ = read_histories([str(tmp_path / "piece1"), str(tmp_path / "piece2")],
                                workers=1)
    [record] = by_load[2.5]  # one campaign, one record
    assert record.t[-1] == pytest.approx(sum(h.seconds for h in holds), abs=5.0)
    refused = subprocess.run(command + ["--resume", str(tmp_path / "piece2"),
                                        "--out", str(tmp_path / "piece3")],
                             capture_output=True, text=True, timeout=120)
    assert refused.returncode == 2 and "nothing to resume" in refused.stderr, refused.stderr
