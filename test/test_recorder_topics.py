"""
The recorder as a ROS user expects it.

The recorder as a ROS user expects: any topic (a type it learns from the graph) with its
publishers' offered QoS stored, every topic with all_topics, and a timestamped default name.
"""

from __future__ import annotations

import time

import pytest
from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy
from rosbags.highlevel import AnyReader
from sensor_msgs.msg import Imu
from std_msgs.msg import String

from graph_helpers import Probe, start_graph
from tentacle_bringup import NodeSpec
from tentacle_model import topics

pytestmark = pytest.mark.graph


def test_any_topic_is_recorded_with_the_qos_its_publisher_offers(tmp_path):
    probe = Probe("user_node")
    offered = QoSProfile(depth=7, reliability=QoSReliabilityPolicy.RELIABLE,
                         durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
    notes = probe.node.create_publisher(String, "/lab/notes", offered)
    imu = probe.node.create_publisher(Imu, "/lab/imu", 10)
    notes.publish(String(data="cold start"))  # before the recorder exists: latched history
    graph = start_graph(tmp_path, NodeSpec("tentacle_bag", "recorder", "recorder", [], {
        "output": str(tmp_path / "bag"), "topics": [topics.BENCH_STRAIN, "/lab/notes"],
        "all_topics": False}))
    try:
        # Until the recorder's subscription has matched (the publisher sees it), not merely been
        # created.
        end = time.monotonic() + 30.0
        while (not graph.log_has("recorder",
                                 "recording /lab/notes") or notes.get_subscription_count() == 0) \
                and time.monotonic() < end:
            notes.publish(String(data="cold start"))
            imu.publish(Imu())
            probe.spin_for(0.1)
        for k in range(20):
            notes.publish(String(data=f"note {k}"))
            imu.publish(Imu())
            probe.spin_for(0.05)
    finally:
        probe.close()
        assert graph.stop() == []
    with AnyReader([tmp_path / "bag"]) as reader:
        connections = {c.topic: c for c in reader.connections}
        notes_read = [reader.deserialize(raw, c.msgtype).data for c, _, raw in reader.messages()
                      if c.topic == "/lab/notes"]
    assert "/lab/imu" not in connections  # not asked for
    assert connections["/lab/notes"].msgtype == "std_msgs/msg/String"
    qos = connections["/lab/notes"].ext.offered_qos_profiles[0]
    # DDS discovery conveys reliability and durability, not the history depth (rosbag2 stores 0
    # too).
    assert qos.reliability.name == "RELIABLE" and qos.durability.name == "TRANSIENT_LOCAL"
    assert notes_read[-1] == "note 19" and notes_read[-20:] == [f"note {k}"
                                                                for k in range(20)], notes_read
    assert notes_read[0] == "cold start"  # transient local offered, transient local recorded
    # The stack's own topics carry what its publishers offer (sensor data: best effort).
    assert connections[topics.BENCH_STRAIN].ext.offered_qos_profiles[0].reliability.name \
        == "BEST_EFFORT"


def test_all_topics_and_a_timestamped_name(tmp_path):
    import os

    from tentacle_bringup import Graph

    probe = Probe("user_node")
    imu = probe.node.create_publisher(Imu, "/lab/imu", 10)
    graph = Graph(tmp_path / "logs", int(os.environ["ROS_DOMAIN_ID"]))
    graph.start(NodeSpec("tentacle_bag", "recorder", "recorder", [],
                         {"topics": [topics.BENCH_STRAIN], "all_topics": True}), cwd=tmp_path)
    try:
        end = time.monotonic() + 30.0
        while not graph.log_has("recorder", "recording /lab/imu") and time.monotonic() < end:
            imu.publish(Imu())
            probe.spin_for(0.1)
        for _ in range(10):
            imu.publish(Imu())
            probe.spin_for(0.05)
    finally:
        probe.close()
        assert graph.stop() == []
    bags = [p for p in tmp_path.iterdir() if p.name.startswith("tentacle_20")]
    assert len(bags) == 1 \
        and not bags[0].name.endswith(".partial"), sorted(p.name for p in tmp_path.iterdir())
    with AnyReader(bags) as reader:
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts.get("/lab/imu", 0) >= 10 and topics.BENCH_STRAIN in counts, counts


def test_recorders_started_together_each_get_a_bag_and_none_crashes(tmp_path):
    """
    Recorders started together each get a bag, and none crashes.

    Four recorders started in the same second, all on the default timestamped name in one
    folder: each takes the first free name (``_2``, ``_3``, ...) and closes a complete bag.
    """
    graph = start_graph(tmp_path)
    for k in range(4):
        graph.start(NodeSpec("tentacle_bag", "recorder", f"recorder{k}", [], {}), cwd=tmp_path)
    try:
        end = time.monotonic() + 30.0
        while time.monotonic() < end and not all(graph.log_has(f"recorder{k}",
                                                               "recording") for k in range(4)):
            graph.check()
            time.sleep(0.1)
        graph.check()  # none exited
    finally:
        assert graph.stop() == []
    bags = sorted(p for p in tmp_path.iterdir() if p.name.startswith("tentacle_"))
    assert len(bags) == 4 and not any(p.name.endswith(".partial") for p in bags), bags
    for bag in bags:
        assert (bag / "metadata.yaml").is_file(), bag
