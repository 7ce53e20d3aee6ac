"""A controller hears a reference from any reliable publisher (rclpy's default QoS, which
`ros2 topic pub` uses too, and a transient-local one), and says what to change for one it
cannot match, instead of going silent."""

from __future__ import annotations

import pytest
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from std_msgs.msg import Float64
from tentacle_msgs.msg import BenchStatus

from graph_helpers import Probe, start_graph
from tentacle_bringup.bench_experiment import share_config
from tentacle_bringup.graph import NodeSpec
from tentacle_model import node_support as ns

pytestmark = pytest.mark.graph

PUBLISHERS = {
    "default": 10,  # rclpy's default: reliable, volatile
    "transient-local": QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                                  durability=QoSDurabilityPolicy.TRANSIENT_LOCAL),
}


def test_a_controller_takes_its_reference_from_any_reliable_publisher(tmp_path):
    graph = start_graph(tmp_path,
                        NodeSpec("tentacle_driver", "mock_driver", "mock_driver", [], {}),
                        NodeSpec("tentacle_control", "bench_pid", "bench_pid", [share_config("bench_pid.yaml")], {}))
    probe = Probe("reference_source")
    try:
        status: list[BenchStatus] = []
        probe.node.create_subscription(BenchStatus, ns.BENCH_CONTROLLER_STATUS, status.append, ns.SENSOR_QOS)
        for value, (kind, qos) in zip((1.05, 1.15), PUBLISHERS.items()):
            publisher = probe.node.create_publisher(Float64, ns.BENCH_STRAIN_REFERENCE, qos)

            def heard() -> bool:
                publisher.publish(Float64(data=value))
                return bool(status) and status[-1].reference == pytest.approx(value)
            assert probe.spin_until(heard, 20.0), f"bench_pid never took the reference of a {kind} publisher"
            probe.node.destroy_publisher(publisher)
        best_effort = probe.node.create_publisher(
            Float64, ns.BENCH_STRAIN_REFERENCE, QoSProfile(depth=1, reliability=QoSReliabilityPolicy.BEST_EFFORT))
        assert probe.spin_until(lambda: (best_effort.publish(Float64(data=1.3)), graph.log_has(
            "bench_pid", "incompatible with this controller's reference subscription"))[1], 15.0), \
            "no word about the best-effort publisher it cannot hear"
        assert status[-1].reference == pytest.approx(1.15)
    finally:
        probe.close()
        assert graph.stop() == []


def test_each_reference_is_taken_once_and_a_latched_one_reaches_a_late_subscriber():
    probe = Probe("late_controller")
    try:
        latched = probe.node.create_publisher(Float64, "/lab/reference", PUBLISHERS["transient-local"])
        volatile = probe.node.create_publisher(Float64, "/lab/reference", PUBLISHERS["default"])
        latched.publish(Float64(data=0.5))  # before anyone listens
        probe.spin_for(0.5)
        taken: list[float] = []
        ns.subscribe_reference(probe.node, "/lab/reference", lambda m: taken.append(m.data))
        assert probe.spin_until(lambda: taken == [0.5], 10.0), taken  # the latched one, once
        for k in range(5):
            latched.publish(Float64(data=1.0 + k))  # both subscriptions match it: still once each
            probe.spin_for(0.1)
            volatile.publish(Float64(data=1.0 + k))  # a genuine repeat of the same value, later: taken
            probe.spin_for(0.1)
        probe.spin_for(0.5)
        assert taken[1:] == [v for k in range(5) for v in (1.0 + k, 1.0 + k)], taken
    finally:
        probe.close()
