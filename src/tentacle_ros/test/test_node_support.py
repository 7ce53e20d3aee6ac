"""The ROS helpers' pure parts: diagnostics as strings, exact stamps, declared ranges."""

from builtin_interfaces.msg import Time
from diagnostic_msgs.msg import DiagnosticStatus

from tentacle_ros.node_support import diagnostic_array, stamp_ns, stamp_seconds


def test_a_diagnostic_array_carries_one_status_with_string_values():
    array = diagnostic_array(Time(sec=5, nanosec=7), "driver", DiagnosticStatus.WARN, "late",
                             {"p99_ms": 4.5, "n": 3},
                             hardware_id="teensy")
    assert array.header.stamp.sec == 5 and len(array.status) == 1
    status = array.status[0]
    assert (status.name, status.level, status.message,
            status.hardware_id) == ("driver", DiagnosticStatus.WARN,
                                    "late", "teensy")
    assert [(v.key, v.value) for v in status.values] == [("p99_ms", "4.5"), ("n", "3")]


def test_stamps_convert_exactly_in_nanoseconds():
    stamp = Time(sec=1_700_000_000, nanosec=123_456_789)
    assert stamp_ns(stamp) == 1_700_000_000_123_456_789
    assert stamp_seconds(stamp) == 1_700_000_000.123456789
