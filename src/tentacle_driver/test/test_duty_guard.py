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


def test_a_raise_without_a_sender_is_refused_unless_anonymous_ones_are_allowed():
    guard = DutyGuard({0: 1.0}, timeout_s=0.5, overheat_c=80.0, overheat_release_c=75.0)
    assert guard.command([0], [0.3], 0.0, "bench_pid") == []
    assert guard.command([0], [0.9], 0.1, "") == [
        "channel 0: raise to 0.900 from '' refused: a raise must name its sender "
        "(DutyCycle.sender)"]
    assert guard.applied(0.1)[0] == 0.3 and guard.counters.unowned == 1
    lenient = DutyGuard({0: 1.0}, timeout_s=0.5, overheat_c=80.0, overheat_release_c=75.0,
                        require_owner=False)
    assert lenient.command([0], [0.2], 0.0, "") == []
    assert lenient.applied(0.0)[0] == 0.2


def test_only_a_configured_and_trusted_owner_raises_and_anyone_lowers_without_keeping_it_on():
    guard = DutyGuard({0: 1.0}, timeout_s=0.5, overheat_c=80.0, overheat_release_c=75.0,
                      owners={0: frozenset({"bench_pid"})})
    # A claimer first: not an owner, so it takes nothing, though it came before the controller.
    assert guard.command([0], [0.12], 0.0, "/claimer") == [
        "channel 0: raise to 0.120 from '/claimer' refused: only bench_pid may raise it"]
    assert guard.applied(0.0)[0] == 0.0
    # The owner's name copied by a node the middleware does not show as an owner claims nothing.
    assert guard.command([0], [0.37], 0.0, "/bench_pid", trusted=False) == [
        "channel 0: raise to 0.370 from '/bench_pid' refused: a node outside the channels' owners "
        "publishes "
        "the command topic"]
    assert guard.command([0], [0.3], 0.0, "/bench_pid") == []
    assert guard.command([0], [0.1], 0.1, "/anyone", trusted=False) == []  # lowering: from anyone
    assert guard.applied(0.1)[0] == 0.1
    for t in (0.2, 0.3, 0.4, 0.5, 0.6):  # the stranger keeps lowering, the owner has gone quiet
        guard.command([0], [0.05], t, "/anyone", trusted=False)
    # timed out at the owner's last command: no one else holds it on
    assert guard.applied(0.6)[0] == 0.0
    assert guard.command([0], [0.2], 0.7, "/bench_pid") == [] and guard.applied(0.7)[0] == 0.2


def test_a_command_answering_a_sample_older_than_the_timeout_is_refused_whole():
    guard = DutyGuard({0: 1.0, 1: 1.0}, timeout_s=0.5, overheat_c=80.0, overheat_release_c=75.0)
    assert guard.command([0, 1], [0.3, 0.2], 10.0, "c", sample_age_s=0.4) == []  # fresh enough
    assert guard.applied(10.0) == {0: 0.3, 1: 0.2}
    problems = guard.command([0, 1], [0.9, 0.9], 12.0, "c", sample_age_s=0.6)  # a late delivery
    assert problems == ["command answers a sample 0.60 s old (timeout 0.50 s): refused as stale"]
    assert guard.counters.stale == 1 and guard.counters.commands == 1
    assert guard.applied(12.0) == {0: 0.0,
                                   # the old command timed out; the stale one never applied
                                   1: 0.0}
    assert guard.command([0], [0.4], 12.0, "c") == []  # unstamped commands are taken at receipt
    assert guard.applied(12.0)[0] == 0.4


def test_an_overheat_cut_latches_until_a_reset_below_the_release_temperature():
    guard = DutyGuard({0: 1.0}, timeout_s=0.5, overheat_c=80.0, overheat_release_c=75.0)
    guard.command([0], [1.0], 0.0, "pid")
    guard.observe_temperature(80.5)
    guard.command([0], [1.0], 0.1, "pid")  # asking again after the cut
    guard.observe_temperature(60.0)  # cooled: still latched while nobody resets
    guard.command([0], [1.0], 0.2, "pid")
    assert guard.applied(0.2) == {0: 0.0} and guard.counters.overheat_cuts == 1
    assert guard.reset_overheat() == (True, "overheat cut released at 60.0 degC")
    assert guard.applied(0.2) == {0: 1.0} and guard.counters.overheat_resets == 1
    assert guard.reset_overheat() == (True, "no overheat cut latched")


def test_a_reset_while_hot_is_refused_and_the_firmware_cut_latches_the_guard_on_its_edge():
    guard = DutyGuard({0: 1.0}, timeout_s=0.5, overheat_c=80.0, overheat_release_c=75.0)
    guard.command([0], [0.4], 0.0, "pid")
    guard.observe_temperature(78.0)
    # the firmware's estimate reached its cut before this reading did
    guard.observe_firmware_cut(True)
    assert guard.overheated and guard.applied(0.0) == {0: 0.0}
    ok, message = guard.reset_overheat()
    assert not ok and "still 78.0 degC" in message
    guard.observe_temperature(70.0)
    assert guard.reset_overheat()[0]
    # the bit the firmware still sends until CLEAR_FAULT lands: no new cut
    guard.observe_firmware_cut(True)
    assert not guard.overheated and guard.counters.overheat_cuts == 1
    guard.observe_firmware_cut(False)
    guard.observe_firmware_cut(True)  # a new cut
    assert guard.overheated and guard.counters.overheat_cuts == 2


def test_a_hold_zeroes_every_channel_until_released():
    guard = DutyGuard({0: 1.0, 1: 1.0}, timeout_s=0.5, overheat_c=80.0, overheat_release_c=75.0)
    guard.command([0, 1], [0.3, 0.4], 0.0, "pid")
    guard.hold("another driver on the bench")
    assert guard.applied(0.1) == {0: 0.0,
                                  1: 0.0} and guard.last_problem == "another driver on the bench"
    guard.release_hold()
    assert guard.applied(0.1) == {0: 0.3, 1: 0.4}
