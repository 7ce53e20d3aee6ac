"""
link_report's outage verdict on synthetic two-host bags.

link_report's outage verdict on synthetic two-host bags: a heater switched on by a command
that reliable DDS delivered late is caught, and a busy recorder that logs the first fresh
command after the report of the duty it caused is not mistaken for one.
"""

import numpy as np
import pytest

from tentacle_bag import BagWriter, rosbags_qos, typestore
from tentacle_experiments import outage_metrics

PERIOD_S = 0.025
TIMEOUT_S = 0.5
DOWN_S, UP_S = 13.0, 15.0
RESUME_S = 0.1  # the first sample after the link's return that reaches the controller
BASE_S = 1_000.0  # stamps and log times share the bench host's clock here


def _duty(store, stamp_s: float, duty: float, sender: str) -> bytes:
    T = store.types
    sec = int(stamp_s)
    header = T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](
        sec=sec, nanosec=int(round((stamp_s - sec) * 1e9))), frame_id="bench")
    message = T["tentacle_msgs/msg/DutyCycle"](header=header,
                                               channels=np.array([0], dtype=np.uint8),
                                               duty=np.array([duty], dtype=np.float32),
                                               sender=sender)
    return bytes(store.serialize_cdr(message, "tentacle_msgs/msg/DutyCycle"))


def _write(path, messages: list[tuple[float, str, bytes]]) -> None:
    qos = rosbags_qos(reliable=True, depth=10)
    writer = BagWriter(path, {topic: ("tentacle_msgs/msg/DutyCycle", qos)
                              for topic in ("/duty_cycle", "/duty_cycle/applied")})
    for log_s, topic, data in sorted(messages, key=lambda m: m[0]):
        writer.write(topic, int(round((BASE_S + log_s) * 1e9)), data)
    writer.close()


def _run(tmp_path, *, accept_late: bool, fresh_logged_late_s: float) -> dict:
    """
    Return a synthetic two-host run with a link outage.

    40 Hz samples from 10 s to 20 s, the link down 13..15 s, a command answering each sample
    5 ms after it while the link is up (from RESUME_S after its return); one command answering
    the 12.99 s sample arrives at 15 s.
    ``accept_late``: the driver applies that late command (the fault); ``fresh_logged_late_s``:
    how much later than the driver the recorder logs the first fresh command (and the
    ones queued behind it).
    """
    store = typestore()
    stamps = BASE_S + 10.0 + PERIOD_S * np.arange(400)
    messages, commands = [], []  # commands: (driver receipt, answered stamp, duty)
    for stamp in stamps:
        t = stamp - BASE_S
        if not DOWN_S <= t < UP_S + RESUME_S:
            commands.append((t + 0.005, stamp, 0.1))
    commands.append((UP_S, BASE_S + 12.99, 0.1))
    commands.sort()
    first_fresh = next(i for i, c in enumerate(commands) if c[0] > UP_S)
    applied_duty, last_accepted_s = 0.0, -np.inf
    pending = iter(commands)
    upcoming = next(pending)
    for stamp in stamps:
        t = stamp - BASE_S
        while upcoming is not None and upcoming[0] < t:
            receipt, answered, duty = upcoming
            if receipt - (answered - BASE_S) <= TIMEOUT_S or accept_late:
                applied_duty, last_accepted_s = duty, receipt
            upcoming = next(pending, None)
        on = applied_duty if t - last_accepted_s <= TIMEOUT_S else 0.0
        messages.append((t, "/duty_cycle/applied", _duty(store, stamp, on, "")))
    # the recorder takes its queue in order
    busy_until_s = commands[first_fresh][0] + fresh_logged_late_s
    for i, (receipt, answered, duty) in enumerate(commands):
        logged = max(receipt, busy_until_s) if i >= first_fresh else receipt
        messages.append((logged, "/duty_cycle", _duty(store, answered, duty, "bench_pid")))
    _write(tmp_path / "bag_bench", messages)
    _write(tmp_path / "bag",
           [(t, "/duty_cycle", data) for t, topic, data in messages if topic == "/duty_cycle"])
    return outage_metrics(tmp_path / "bag_bench", tmp_path / "bag", int((BASE_S + DOWN_S) * 1e9),
                          int((BASE_S + UP_S) * 1e9), TIMEOUT_S)


@pytest.mark.parametrize("recorder_delay_s", [0.0, 0.04])
def test_a_late_command_refused_leaves_the_heater_off_however_late_the_recorder_logs(
        tmp_path, recorder_delay_s):
    outage = _run(tmp_path, accept_late=False, fresh_logged_late_s=recorder_delay_s)
    assert outage["late_commands"] == 1 and outage["heater_on_at_outage"], outage
    assert not outage["heater_on_from_late"], outage
    assert outage["time_to_safe_ms"] is not None and outage["time_to_safe_ms"] <= TIMEOUT_S \
        * 1e3 + 30.0, outage


def test_a_late_command_applied_is_caught(tmp_path):
    outage = _run(tmp_path, accept_late=True, fresh_logged_late_s=0.04)
    assert outage["late_commands"] == 1 and outage["heater_on_from_late"], outage
