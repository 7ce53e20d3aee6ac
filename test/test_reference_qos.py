"""
A controller hears a transient-local reference, and says what to change otherwise.

A controller hears a transient-local reference, also one published before it started, and says
what to change for a publisher it cannot match (rclpy's default volatile QoS, best effort),
instead of going silent; with ROS's QoS override for durability it hears a default publisher.
"""

from __future__ import annotations

import pytest
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from std_msgs.msg import Float64
from tentacle_msgs.msg import BenchStatus

from graph_helpers import Probe, start_graph
from tentacle_bringup import share_config
from tentacle_bringup import NodeSpec
from tentacle_model import topics
from tentacle_ros import node_support as ns

pytestmark = pytest.mark.graph

PUBLISHERS = {
    "default": 10,  # rclpy's default: reliable, volatile
    "transient-local": QoSProfile(depth=1, reliability=QoSReliabilityPolicy.RELIABLE,
                                  durability=QoSDurabilityPolicy.TRANSIENT_LOCAL),
}


def test_a_controller_takes_a_latched_reference_and_names_the_publishers_it_cannot_hear(tmp_path):
    probe = Probe("reference_source")
    latched = probe.node.create_publisher(Float64, topics.BENCH_STRAIN_REFERENCE,
                                          PUBLISHERS["transient-local"])
    latched.publish(Float64(data=1.05))  # before the controller exists
    graph = start_graph(tmp_path,
                        NodeSpec("tentacle_driver", "mock_driver", "mock_driver", [], {}),
                        NodeSpec("tentacle_control", "bench_pid", "bench_pid",
                                 [share_config("bench_pid.yaml")], {}))
    try:
        status: list[BenchStatus] = []
        probe.node.create_subscription(BenchStatus, topics.BENCH_CONTROLLER_STATUS, status.append,
                                       ns.SENSOR_QOS)
        assert probe.spin_until(lambda: bool(status) and status[-1].reference
                                == pytest.approx(1.05), 20.0), \
            "bench_pid never took the latched reference"
        for kind, qos in (("default", PUBLISHERS["default"]),
                          ("best-effort",
                           QoSProfile(depth=1, reliability=QoSReliabilityPolicy.BEST_EFFORT))):
            before = graph_log(graph).count("incompatible with this controller's reference "
                                            "subscription")
            publisher = probe.node.create_publisher(Float64, topics.BENCH_STRAIN_REFERENCE, qos)
            assert probe.spin_until(lambda: (publisher.publish(Float64(data=1.3)),
                                             graph_log(graph).count(
                "incompatible with this controller's reference subscription") > before)[1],
                15.0), \
                f"no word about the {kind} publisher it cannot hear"
            probe.node.destroy_publisher(publisher)
        assert "transient_local" in graph_log(graph)  # says what to change, both ways
        remedy = f"qos_overrides.{topics.BENCH_STRAIN_REFERENCE}.subscription.durability:=volatile"
        assert remedy in graph_log(graph)
        assert status[-1].reference == pytest.approx(1.05)
    finally:
        probe.close()
        assert graph.stop() == []


def test_a_durability_override_lets_a_controller_hear_a_default_publisher(tmp_path):
    topic = topics.BENCH_STRAIN_REFERENCE
    graph = start_graph(tmp_path,
                        NodeSpec("tentacle_driver", "mock_driver", "mock_driver", [], {}),
                        NodeSpec("tentacle_control", "bench_pid", "bench_pid",
                                 [share_config("bench_pid.yaml")],
                                 {f"qos_overrides.{topic}.subscription.durability": "volatile"}))
    probe = Probe("reference_source")
    try:
        status: list[BenchStatus] = []
        probe.node.create_subscription(BenchStatus, topics.BENCH_CONTROLLER_STATUS, status.append,
                                       ns.SENSOR_QOS)
        publisher = probe.node.create_publisher(Float64, topic, PUBLISHERS["default"])
        assert probe.spin_until(lambda: (publisher.publish(Float64(data=1.2)), bool(status) and
                                         status[-1].reference == pytest.approx(1.2))[1], 20.0), \
            "bench_pid with a volatile override never took a default publisher's reference"
        assert "incompatible with this controller's reference subscription" not in graph_log(graph)
    finally:
        probe.close()
        assert graph.stop() == []


def graph_log(graph) -> str:
    return next(path for spec, _,
                path in graph.processes if spec.name == "bench_pid").read_text(errors="replace")
