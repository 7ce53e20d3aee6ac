"""
One message builder for the drivers and the bag writer.

One message builder: what a driver publishes for a sample over DDS and what the bag writer of
the offline experiments stores for the same sample are the same messages, field by field.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from sensor_msgs.msg import BatteryState, JointState, Temperature
from tentacle_bag import read_bag, typestore
from tentacle_model.topics import BENCH_TOPICS
from tentacle_msgs.msg import DutyCycle, Strain

from graph_helpers import Probe
from tentacle_bag import SAMPLE_TOPICS, SampleWriter
from tentacle_driver.publishers import BenchPublishers
from tentacle_driver.virtual_firmware import bench_firmware, play_program
from tentacle_model import topics
from tentacle_model.bench import BenchPlant, load_bench_params
from tentacle_ros import node_support as ns

pytestmark = pytest.mark.graph

CLASSES = {topics.BENCH_STRAIN: Strain, topics.BENCH_TEMPERATURE: Temperature,
           topics.BENCH_POWER: BatteryState,
           topics.BENCH_ENCODER: JointState, topics.DUTY_CYCLE_APPLIED: DutyCycle}


def as_tree(message) -> object:
    """Return a rosbags message as plain values (sequences as lists), for comparison."""
    if isinstance(message, np.ndarray):
        return [float(x) for x in message]
    if isinstance(message, (list, tuple)):
        return [as_tree(x) for x in message]
    if hasattr(message, "__dataclass_fields__"):
        return {name: as_tree(getattr(message, name)) for name in message.__dataclass_fields__
                if name != "__msgtype__"}
    return message


def same(a, b) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b


def test_the_live_sample_and_the_recorded_sample_are_the_same_messages(tmp_path):
    plant = BenchPlant(load_bench_params(None, load_n=2.5))
    sample = list(play_program(bench_firmware(plant), [(0.08, 2.0)]))[-1]
    recorder = SampleWriter(tmp_path / "bag", {"experiment": "test", "load_n": 2.5}, start_ns=0)
    recorder.sample(plant, None, sample)
    recorder.close()
    recorded = read_bag(tmp_path / "bag", SAMPLE_TOPICS)
    _, sec, nanosec = recorder.stamp(sample.time_s)

    probe = Probe("sample_probe")
    raw: dict[str, bytes] = {}
    try:
        for topic, kind in CLASSES.items():
            probe.node.create_subscription(kind, topic, lambda data,
                                           topic=topic: raw.setdefault(topic, data),
                                           ns.SENSOR_QOS, raw=True)
        out = BenchPublishers(probe.node, plant.geometry,
                              plant.params.sensors.thermocouple_noise_c ** 2)
        stamp = recorded[topics.BENCH_STRAIN].messages[0].header.stamp
        assert (stamp.sec, stamp.nanosec) == (sec, nanosec)

        def publish() -> bool:
            out.publish(Time(sec=sec, nanosec=nanosec), sample)
            probe.spin_for(0.1)
            return len(raw) == len(CLASSES)
        assert probe.spin_until(publish, 20.0), sorted(raw)
    finally:
        probe.close()
    store = typestore()
    for topic in CLASSES:
        live = as_tree(store.deserialize_cdr(raw[topic], BENCH_TOPICS[topic]))
        stored = as_tree(recorded[topic].messages[0])
        assert same(live, stored), (topic, live, stored)
    # The conventions the builder states, as a bag reader sees them.
    assert recorded[topics.BENCH_STRAIN].messages[0].header.frame_id == "bench"
    temperature = recorded[topics.BENCH_TEMPERATURE].messages[0]
    assert temperature.header.frame_id == "thermocouple"
    assert temperature.variance == pytest.approx(plant.params.sensors.thermocouple_noise_c ** 2)
    assert recorded[topics.BENCH_POWER].messages[0].current \
        == pytest.approx(-sample.current_a, rel=1e-6)
