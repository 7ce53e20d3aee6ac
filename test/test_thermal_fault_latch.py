"""
A bench controller's thermal fault latch over DDS.

A bench controller over DDS: a thermocouple that disagrees with the thermal observer cuts the
heat and keeps it cut when the reading looks plausible again, until ~/reset_thermal_fault.
"""

from __future__ import annotations

import pytest
from sensor_msgs.msg import BatteryState, Temperature
from std_msgs.msg import Float64
from std_srvs.srv import Trigger
from tentacle_msgs.msg import DutyCycle, Strain

from graph_helpers import Probe, start_graph
from tentacle_bringup import share_config
from tentacle_bringup import NodeSpec
from tentacle_model import topics
from tentacle_ros import node_support as ns

pytestmark = pytest.mark.graph

AMBIENT_C = 22.0


class FakeBench:
    """
    The driver's side of the loop, played by the test at 40 Hz.

    The driver's side of the loop, played by the test at 40 Hz: a spring at rest, no heater
    power, and a thermocouple reading whatever ``reading_c`` says.
    """

    def __init__(self, probe: Probe):
        node = probe.node
        self.probe = probe
        self.reading_c = AMBIENT_C
        self.duties: list[float] = []
        self.strain = node.create_publisher(Strain, topics.BENCH_STRAIN, ns.SENSOR_QOS)
        self.power = node.create_publisher(BatteryState, topics.BENCH_POWER, ns.SENSOR_QOS)
        self.temperature = node.create_publisher(Temperature, topics.BENCH_TEMPERATURE,
                                                 ns.SENSOR_QOS)
        self.reference = node.create_publisher(Float64, topics.BENCH_STRAIN_REFERENCE,
                                               ns.REFERENCE_QOS)
        node.create_subscription(DutyCycle, topics.DUTY_CYCLE,
                                 lambda m: self.duties.append(float(m.duty[0])),
                                 ns.DUTY_QOS)
        node.create_timer(0.025, self.tick)
        self.reset = node.create_client(Trigger, "/bench_pid/reset_thermal_fault")

    def tick(self) -> None:
        stamp = self.probe.node.get_clock().now().to_msg()
        power = BatteryState(voltage=3.9, current=0.0)
        power.header.stamp = stamp
        self.power.publish(power)
        reading = Temperature(temperature=self.reading_c)
        reading.header.stamp = stamp
        self.temperature.publish(reading)
        strain = Strain(strain=1.0, displacement_m=0.0)
        strain.header.stamp = stamp
        self.strain.publish(strain)
        self.reference.publish(Float64(data=1.3))

    def duties_for(self, seconds: float) -> list[float]:
        start = len(self.duties)
        self.probe.spin_for(seconds)
        return self.duties[start:]

    def call_reset(self) -> Trigger.Response:
        future = self.reset.call_async(Trigger.Request())
        assert self.probe.spin_until(future.done, 10.0), "no answer from reset_thermal_fault"
        return future.result()


def test_a_disagreement_latches_the_heater_off_until_a_reset(tmp_path):
    probe = Probe("fake_bench")
    graph = start_graph(tmp_path, NodeSpec("tentacle_control", "bench_pid", "bench_pid",
                                           [share_config("bench_pid.yaml")],
                                           {"ambient_c": AMBIENT_C}))
    try:
        bench = FakeBench(probe)
        assert bench.reset.wait_for_service(timeout_sec=30.0)
        assert probe.spin_until(lambda: any(d > 0.0 for d in bench.duties[-5:]),
                                30.0), bench.duties[-5:]
        response = bench.call_reset()
        assert response.success and response.message == "no fault latched"
        bench.reading_c = 95.0  # a reading no unpowered wire can have
        assert probe.spin_until(lambda: bench.duties and bench.duties[-1] == 0.0, 10.0)
        bench.reading_c = AMBIENT_C  # plausible again: the cut holds
        assert max(bench.duties_for(3.0)) == 0.0
        assert probe.spin_until(lambda: bench.call_reset().success,
                                30.0)  # once observer and reading agree
        assert probe.spin_until(lambda: any(d > 0.0 for d in bench.duties[-5:]), 10.0)
        assert graph.log_has("bench_pid", "heater off, latched")
    finally:
        probe.close()
        assert graph.stop() == []
