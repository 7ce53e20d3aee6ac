"""DutyGuard's owner rule: one controller per channel while its command is fresh."""

from tentacle_driver.duty_guard import DutyGuard


def test_a_second_owner_is_refused_until_the_first_goes_stale():
    guard = DutyGuard({0: 1.0, 1: 1.0}, timeout_s=0.5, overheat_c=80.0, overheat_release_c=75.0)
    assert guard.command([0, 1], [0.3, 0.2], 0.0, "x1_controller") == []
    problems = guard.command([0], [0.9], 0.1, "rogue")
    assert problems == ["channel 0 is driven by 'x1_controller': command from 'rogue' refused"]
    assert guard.applied(0.1)[0] == 0.3 and guard.counters.conflicts == 1
    assert guard.command([0], [0.4], 1.0, "rogue") == []  # x1 went quiet: the channel is free
    assert guard.applied(1.0)[0] == 0.4


def test_a_command_without_a_sender_is_refused_unless_anonymous_ones_are_allowed():
    guard = DutyGuard({0: 1.0}, timeout_s=0.5, overheat_c=80.0, overheat_release_c=75.0)
    assert guard.command([0], [0.3], 0.0, "bench_pid") == []
    assert guard.command([0], [0.9], 0.1, "") == [
        "command without a sender (DutyCycle.sender) refused: name the node that sends it"]
    assert guard.applied(0.1)[0] == 0.3 and guard.counters.unowned == 1
    lenient = DutyGuard({0: 1.0}, timeout_s=0.5, overheat_c=80.0, overheat_release_c=75.0, require_owner=False)
    assert lenient.command([0], [0.2], 0.0, "") == []
    assert lenient.applied(0.0)[0] == 0.2


def test_a_command_answering_a_sample_older_than_the_timeout_is_refused_whole():
    guard = DutyGuard({0: 1.0, 1: 1.0}, timeout_s=0.5, overheat_c=80.0, overheat_release_c=75.0)
    assert guard.command([0, 1], [0.3, 0.2], 10.0, "c", sample_age_s=0.4) == []  # fresh enough
    assert guard.applied(10.0) == {0: 0.3, 1: 0.2}
    problems = guard.command([0, 1], [0.9, 0.9], 12.0, "c", sample_age_s=0.6)  # a late delivery
    assert problems == ["command answers a sample 0.60 s old (timeout 0.50 s): refused as stale"]
    assert guard.counters.stale == 1 and guard.counters.commands == 1
    assert guard.applied(12.0) == {0: 0.0, 1: 0.0}  # the old command timed out; the stale one never applied
    assert guard.command([0], [0.4], 12.0, "c") == []  # unstamped commands are taken at receipt
    assert guard.applied(12.0)[0] == 0.4
