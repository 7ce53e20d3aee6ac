"""The driver's outgoing messages (docs/architecture.md), built in one place for every driver.

mock_driver and serial_driver publish the same topics with the same types, frames and
QoS; these classes own those publishers and turn a sample into its messages.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from sensor_msgs.msg import BatteryState, JointState, Temperature
from tentacle_msgs.msg import DutyCycle, HallVoltages, Strain

from tentacle_model import topics
from tentacle_model.bench import BenchGeometry
from tentacle_model.hall import JOINT_NAMES
from tentacle_ros import node_support as ns


STREAMING_MESSAGE = "streaming: first sample out"  # both drivers log it once; a runner waits for the line


def _applied(stamp: Any, channels: Sequence[int], duties: Sequence[float]) -> DutyCycle:
    msg = DutyCycle()
    msg.header.stamp = stamp
    msg.channels = list(channels)
    msg.duty = [float(d) for d in duties]
    return msg


class BenchPublishers:
    """/bench/strain, /bench/temperature, /bench/power, /bench/encoder, /duty_cycle/applied."""

    def __init__(self, node: Node, geometry: BenchGeometry, temperature_variance: float):
        self.geometry = geometry
        self.temperature_variance = temperature_variance
        self.strain = node.create_publisher(Strain, topics.local(topics.BENCH_STRAIN), ns.SENSOR_QOS)
        self.temperature = node.create_publisher(Temperature, topics.local(topics.BENCH_TEMPERATURE), ns.SENSOR_QOS)
        self.power = node.create_publisher(BatteryState, topics.local(topics.BENCH_POWER), ns.SENSOR_QOS)
        self.encoder = node.create_publisher(JointState, topics.local(topics.BENCH_ENCODER), ns.SENSOR_QOS)
        self.applied = node.create_publisher(DutyCycle, topics.local(topics.DUTY_CYCLE_APPLIED), ns.SENSOR_QOS)

    def publish(self, stamp: Any, encoder_counts: int, temperature_c: float | None, battery_v: float,
                current_a: float, duty: float, channel: int = 0) -> None:
        """One sample's messages; ``temperature_c`` None: no valid thermocouple reading, none published."""
        g = self.geometry
        strain = Strain()
        strain.header.stamp = stamp
        strain.header.frame_id = "bench"
        strain.strain = g.strain(encoder_counts)
        strain.displacement_m = g.displacement_m(encoder_counts)
        self.strain.publish(strain)
        if temperature_c is not None:
            temperature = Temperature()
            temperature.header.stamp = stamp
            temperature.header.frame_id = "thermocouple"
            temperature.temperature = float(temperature_c)
            temperature.variance = self.temperature_variance
            self.temperature.publish(temperature)
        power = BatteryState()
        power.header.stamp = stamp
        power.voltage = float(battery_v)
        power.current = -float(current_a)  # discharging: negative (sensor_msgs/BatteryState)
        power.present = True
        power.power_supply_technology = BatteryState.POWER_SUPPLY_TECHNOLOGY_LION
        power.percentage = power.charge = power.capacity = power.design_capacity = power.temperature = math.nan
        self.power.publish(power)
        encoder = JointState()
        encoder.header.stamp = stamp
        encoder.name = ["spool"]
        encoder.position = [g.spool_angle_rad(encoder_counts)]
        self.encoder.publish(encoder)
        self.applied.publish(_applied(stamp, [channel], [duty]))


def _joints(stamp: Any, frame_id: str, values: Sequence[float]) -> JointState:
    msg = JointState()
    msg.header.stamp = stamp
    msg.header.frame_id = frame_id
    msg.name = list(JOINT_NAMES)
    msg.position = [float(v) for v in values]
    return msg


class TentaclePublishers:
    """/tentacle/joint_states (x1 y1 x2 y2 x3 y3, rad), /tentacle/hall_voltage (tentacle_msgs/
    HallVoltages: the filtered Hall outputs, V, what ./tentacle calibrate-hall needs) and
    /duty_cycle/applied (12 channels)."""

    def __init__(self, node: Node):
        self.joint_states = node.create_publisher(JointState, topics.local(topics.JOINT_STATES), ns.SENSOR_QOS)
        self.hall = node.create_publisher(HallVoltages, topics.local(topics.TENTACLE_HALL_VOLTAGE), ns.SENSOR_QOS)
        self.applied = node.create_publisher(DutyCycle, topics.local(topics.DUTY_CYCLE_APPLIED), ns.SENSOR_QOS)

    def publish(self, stamp: Any, angles_rad: Sequence[float], duties: Sequence[float],
                hall_volts: Sequence[float]) -> None:
        """The joint states go last: they are what the controllers answer, so the driver is
        back in its executor, free to take the answers, as soon as they are out."""
        self.publish_aux(stamp, duties, hall_volts)
        self.publish_joints(stamp, angles_rad)

    def publish_aux(self, stamp: Any, duties: Sequence[float], hall_volts: Sequence[float]) -> None:
        hall = HallVoltages(axis=list(JOINT_NAMES), voltage=[float(v) for v in hall_volts])
        hall.header.stamp = stamp
        self.hall.publish(hall)
        self.applied.publish(_applied(stamp, range(len(duties)), duties))

    def publish_joints(self, stamp: Any, angles_rad: Sequence[float]) -> None:
        self.joint_states.publish(_joints(stamp, "tentacle_base", angles_rad))


def diagnostics_publisher(node: Node):
    return node.create_publisher(DiagnosticArray, topics.local(topics.DIAGNOSTICS), 10)
