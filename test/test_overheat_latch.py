"""
Full duty through the mock driver over DDS is cut, held and released.

Full duty through the mock driver over DDS: the cut comes before the wire passes 85 degC, holds
while the sender keeps asking, refuses a reset while hot, and ~/reset_overheat releases it once
both the driver's reading and the firmware's raw one allow it (the guard, then CLEAR_FAULT).
"""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from sensor_msgs.msg import Temperature
from std_srvs.srv import Trigger
from tentacle_msgs.msg import DutyCycle

from graph_helpers import SENDER, Probe, start_graph
from tentacle_bringup import NodeSpec
from tentacle_model import topics
from tentacle_ros import node_support as ns

pytestmark = pytest.mark.graph


def test_full_duty_is_cut_latched_and_released_only_by_the_reset_service(tmp_path):
    graph = start_graph(tmp_path, NodeSpec("tentacle_driver", "mock_driver", "mock_driver", [], {
        "rate_factor": 10.0, "duty_max": [1.0], "overheat_c": 80.0, "diagnostics_period_s": 0.25,
        "owners": [SENDER]}))
    probe = Probe(SENDER)  # the channel's configured owner
    node = probe.node
    applied, readings, plant_c, levels = [], [], [], []

    def on_diagnostics(msg: DiagnosticArray) -> None:
        for status in msg.status:
            values = {kv.key: kv.value for kv in status.values}
            if "plant_peak_temperature_c" in values:  # the true wire's peak since the start
                plant_c.append(float(values["plant_peak_temperature_c"]))
                levels.append(status.level)

    node.create_subscription(DutyCycle, topics.DUTY_CYCLE_APPLIED,
                             lambda m: applied.append(m.duty[0]), ns.SENSOR_QOS)
    node.create_subscription(Temperature, topics.BENCH_TEMPERATURE,
                             lambda m: readings.append(m.temperature),
                             ns.SENSOR_QOS)
    node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS, on_diagnostics, 10)
    command = node.create_publisher(DutyCycle, topics.DUTY_CYCLE, ns.DUTY_QOS)
    reset = node.create_client(Trigger, "/mock_driver/reset_overheat")

    def ask_full_duty() -> None:
        command.publish(DutyCycle(sender=SENDER, channels=[0], duty=[1.0]))

    def call_reset() -> Trigger.Response:
        future = reset.call_async(Trigger.Request())
        assert probe.spin_until(future.done, 10.0), "no answer from reset_overheat"
        return future.result()

    node.create_timer(0.02, ask_full_duty)
    try:
        assert reset.wait_for_service(timeout_sec=30.0)
        assert probe.spin_until(lambda: any(d > 0.9 for d in applied),
                                20.0), "full duty never applied"
        assert probe.spin_until(lambda: levels and levels[-1] == b"\x02", 20.0), \
            "no overheat cut on the diagnostics"
        cut_at = len(applied)
        early = call_reset()  # the driver's filtered reading lags far behind: the firmware decides
        assert early.success or "the cut holds" in early.message
        assert probe.spin_until(lambda: graph.log_has("mock_driver", "CLEAR_FAULT refused"),
                                10.0) or not early.success
        # Cooling under full-duty commands: the filtered reading (a 2.5 s mean of a lagging
        # junction) crests well below the wire's peak, then falls.
        assert probe.spin_until(lambda: max(readings) > 50.0 and readings[-1] < 45.0,
                                60.0), max(readings)
        assert max(applied[cut_at + 2:]) == 0.0, "reheated while latched"
        released = call_reset()
        assert released.success and "CLEAR_FAULT sent" in released.message, released.message
        assert probe.spin_until(lambda: applied and applied[-1] > 0.9,
                                10.0), "heat did not come back"
        assert graph.log_has("mock_driver", "CLEAR_FAULT accepted")
        assert max(plant_c) < 85.0, max(plant_c)
    finally:
        probe.close()
        assert graph.stop() == []
