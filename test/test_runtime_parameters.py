"""
Runtime parameter changes over DDS meet the start-up rules.

Runtime parameter changes over DDS meet the start-up rules: a controller refuses a gain set out
of range, non-finite or with an empty output range, and any node refuses a switch of use_sim_time,
each with its reason; a valid change still goes through.
"""

from __future__ import annotations

import math

import pytest
from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
from rcl_interfaces.srv import GetParameters, SetParameters

from graph_helpers import Probe, start_graph
from tentacle_bringup import share_config
from tentacle_bringup import NodeSpec

pytestmark = pytest.mark.graph


def double(name: str, value: float) -> Parameter:
    return Parameter(name=name,
                     value=ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=value))


def boolean(name: str, value: bool) -> Parameter:
    return Parameter(name=name,
                     value=ParameterValue(type=ParameterType.PARAMETER_BOOL, bool_value=value))


@pytest.mark.parametrize("node, executable, config", [
    ("bench_pid", "bench_pid", "bench_pid.yaml"),
    ("x1_controller", "axis_controller", "tentacle.yaml"),
])
def test_a_running_controller_refuses_what_its_start_up_would(tmp_path, node, executable, config):
    params = {"axis": "x1"} if executable == "axis_controller" else {}
    graph = start_graph(tmp_path,
                        NodeSpec("tentacle_control", executable, node, [share_config(config)],
                                 params))
    probe = Probe("parameter_probe")
    try:
        client = probe.node.create_client(SetParameters, f"/{node}/set_parameters")
        getter = probe.node.create_client(GetParameters, f"/{node}/get_parameters")
        assert client.wait_for_service(timeout_sec=30.0)

        def set_(*parameters: Parameter) -> list[tuple[bool, str]]:
            future = client.call_async(SetParameters.Request(parameters=list(parameters)))
            assert probe.spin_until(future.done, 20.0), "no answer from set_parameters"
            return [(r.successful, r.reason) for r in future.result().results]

        def p_value() -> float:
            future = getter.call_async(GetParameters.Request(names=["p"]))
            assert probe.spin_until(future.done, 20.0)
            return future.result().values[0].double_value

        before = p_value()
        assert set_(double("u_clamp_max", 1.0)) == [(True, "")]
        refused = {
            "negative gain": set_(double("p", -50.0)),
            "huge gain": set_(double("p", 1e308)),
            "infinite integral clamp": set_(double("i_clamp_max", math.inf)),
            "empty output range": set_(double("u_clamp_min", 1.0)),  # = u_clamp_max
            "clock switch": set_(boolean("use_sim_time", True)),
        }
        for what, [(ok, reason)] in refused.items():
            assert not ok and reason, f"{what}: accepted"
        assert "use_sim_time is fixed" in refused["clock switch"][0][1]
        assert "u_clamp_min" in refused["empty output range"][0][1]
        assert p_value() == before
        [(ok, reason)] = set_(double("p", before * 1.5))  # a valid change still applies
        assert ok, reason
        assert p_value() == pytest.approx(before * 1.5)
    finally:
        probe.close()
        assert graph.stop() == []
