"""
serial_driver's lifecycle over a real pty to the firmware core.

Nothing reaches the device before activate or after deactivate.

configure opens the port and checks the firmware's HELLO, activate arms the outputs and
starts the samples, deactivate zeroes every output the device drives (its own ``heaters`` and
``torque`` events say so), cleanup closes the port; a configure with no firmware behind the
port fails and says what it waited for.
"""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from lifecycle_msgs.msg import Transition
from lifecycle_msgs.srv import ChangeState, GetState
from std_msgs.msg import Float64
from tentacle_msgs.msg import DutyCycle, Strain

from graph_helpers import SENDER, Probe, start_graph
from tentacle_bringup import NodeSpec
from tentacle_driver.virtual_device import DeviceProcess
from tentacle_model import topics
from tentacle_ros import node_support as ns

pytestmark = pytest.mark.graph


def switched_on(device: DeviceProcess, output: str) -> list[dict]:
    """Return the device's reports of ``output`` ("heaters" | "torque") going from 0 to not."""
    return [event for event in device.named(output) if event["on"]]


def manual_driver(port: str, **parameters) -> NodeSpec:
    return NodeSpec("tentacle_driver", "serial_driver", "serial_driver", [],
                    {"port": port, "profile": "bench", "autostart": False,
                     "diagnostics_period_s": 0.2, "owners": [SENDER], **parameters})


class Lifecycle:
    """The probe's side of /serial_driver's lifecycle services, its diagnostics and samples."""

    def __init__(self, probe: Probe):
        self.probe = probe
        self.change = probe.node.create_client(ChangeState, "/serial_driver/change_state")
        self.get = probe.node.create_client(GetState, "/serial_driver/get_state")
        self.diagnostics: list[DiagnosticArray] = []
        self.strain: list[Strain] = []
        probe.node.create_subscription(DiagnosticArray, topics.DIAGNOSTICS,
                                       self.diagnostics.append, 10)
        probe.node.create_subscription(Strain, topics.BENCH_STRAIN, self.strain.append,
                                       ns.SENSOR_QOS)
        self.duty = probe.node.create_publisher(DutyCycle, topics.DUTY_CYCLE, ns.DUTY_QOS)
        self.torque = probe.node.create_publisher(Float64, topics.BENCH_LOAD_TORQUE,
                                                  ns.COMMAND_QOS)
        assert probe.spin_until(lambda: self.change.service_is_ready()
                                and self.get.service_is_ready(), 60.0)

    def call(self, client, request):
        future = client.call_async(request)
        assert self.probe.spin_until(future.done, 30.0), "no answer from the lifecycle service"
        return future.result()

    def transition(self, transition_id: int) -> bool:
        request = ChangeState.Request()
        request.transition.id = transition_id
        return self.call(self.change, request).success

    def state(self) -> str:
        return self.call(self.get, GetState.Request()).current_state.label

    def diag(self) -> dict[str, str]:
        if not self.diagnostics:
            return {}
        return {kv.key: kv.value for kv in self.diagnostics[-1].status[0].values}

    def wait_diag(self, key: str, value: str) -> bool:
        return self.probe.spin_until(lambda: self.diag().get(key) == value, 15.0)

    def command_for(self, seconds: float) -> None:
        """Ask for heat and load the whole time (as a controller would, every sample)."""
        self.probe.spin_until(lambda: (self.duty.publish(DutyCycle(sender=SENDER, channels=[0],
                                                                   duty=[0.3])),
                                       self.torque.publish(Float64(data=0.05)), False)[2],
                              seconds)


def test_outputs_reach_the_device_only_between_activate_and_deactivate(tmp_path):
    link = tmp_path / "ttyTeensy"
    device = DeviceProcess("bench", link)
    assert device.wait_for("plugged", 20.0), device.stop()
    graph = start_graph(tmp_path, manual_driver(str(link)))
    probe = Probe(SENDER)
    try:
        life = Lifecycle(probe)
        assert life.state() == "unconfigured"
        assert life.wait_diag("lifecycle_state", "unconfigured"), life.diag()
        assert life.diag()["link_state"] == "disconnected"  # the port is not even open

        assert life.transition(Transition.TRANSITION_CONFIGURE)
        assert life.state() == "inactive"
        assert life.wait_diag("link_state", "connected"), life.diag()
        life.command_for(2.0)
        assert switched_on(device, "heaters") == [] and switched_on(device, "torque") == []
        assert life.strain == [], "an inactive driver published samples"
        assert int(life.diag()["samples"]) == 0

        assert life.transition(Transition.TRANSITION_ACTIVATE)
        assert life.state() == "active"
        life.command_for(1.0)
        assert probe.spin_until(lambda: len(life.strain) > 20, 20.0)
        assert probe.spin_until(lambda: switched_on(device, "heaters")
                                and switched_on(device, "torque"), 10.0), device.events[-5:]
        heaters, torques = len(device.named("heaters")), len(device.named("torque"))
        life.torque.publish(Float64(data=-0.1))  # the spool only pulls: refused, counted
        assert probe.spin_until(lambda: life.diag().get("load_refused") == "1", 15.0), life.diag()

        assert life.transition(Transition.TRANSITION_DEACTIVATE)
        off = device.wait_for("heaters", 5.0, count=heaters + 1)
        assert off is not None and off["on"] is False, device.events[-5:]
        torque_off = device.wait_for("torque", 5.0, count=torques + 1)
        assert torque_off is not None and torque_off["on"] is False
        life.command_for(1.0)  # still asking: refused
        assert len(device.named("heaters")) == heaters + 1
        assert len(device.named("torque")) == torques + 1
        stopped = len(life.strain)
        probe.spin_for(0.5)
        assert len(life.strain) == stopped, "samples after deactivate"

        assert life.transition(Transition.TRANSITION_CLEANUP)
        assert life.state() == "unconfigured"
        assert life.wait_diag("link_state", "disconnected"), life.diag()
        # And back: configure opens the same port again.
        assert life.transition(Transition.TRANSITION_CONFIGURE)
        assert life.wait_diag("link_state", "connected"), life.diag()
        graph.check()
    finally:
        probe.close()
        graph.stop()
        device.stop()


def test_configure_without_firmware_fails_and_says_what_it_waited_for(tmp_path):
    port = tmp_path / "ttyNothing"
    graph = start_graph(tmp_path, manual_driver(str(port), configure_timeout_s=0.5))
    probe = Probe(SENDER)
    try:
        life = Lifecycle(probe)
        assert not life.transition(Transition.TRANSITION_CONFIGURE)
        assert life.state() == "unconfigured"
        assert probe.spin_until(lambda: "no compatible firmware answered"
                                in (life.diagnostics[-1].status[0].message
                                    if life.diagnostics else ""), 15.0)
        message = life.diagnostics[-1].status[0].message
        assert str(port) in message and "cannot open" in message, message
        graph.check()
    finally:
        probe.close()
        graph.stop()


@pytest.mark.parametrize("odrive", [True, False])
def test_the_odrive_is_armed_or_said_to_be_silent(tmp_path, odrive):
    """The firmware arms the ODrive before a torque reaches it, or says that none answers."""
    link = tmp_path / "ttyTeensy"
    device = DeviceProcess("bench", link, "--load-mode", "motor",
                           *([] if odrive else ["--no-odrive"]))
    assert device.wait_for("plugged", 20.0), device.stop()
    graph = start_graph(tmp_path, manual_driver(str(link), autostart=True))
    probe = Probe(SENDER)
    try:
        life = Lifecycle(probe)
        assert life.wait_diag("lifecycle_state", "active"), life.diag()
        expected = "armed" if odrive else "silent (no ODrive answers)"
        assert probe.spin_until(lambda: (life.torque.publish(Float64(data=0.05)),
                                         life.diag().get("odrive") == expected)[1],
                                20.0), life.diag()
        probe.spin_for(1.0)
        assert bool(switched_on(device, "torque")) == odrive, device.events[-5:]
        if not odrive:
            assert life.diagnostics[-1].status[0].message.startswith("ODrive silent")
            assert graph.log_has("serial_driver", "no ODrive answers")
        graph.check()
    finally:
        probe.close()
        graph.stop()
        device.stop()
