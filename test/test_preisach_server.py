"""preisach_server over DDS: state from /bench/temperature, an inverse that keeps the state."""

import math

import numpy as np
import pytest
from sensor_msgs.msg import Temperature
from tentacle_msgs.msg import Strain
from tentacle_msgs.srv import InverseHysteresis

from graph_helpers import Probe, start_graph
from tentacle_bringup import NodeSpec
from tentacle_model import topics
from tentacle_model.forc_surface import forc_from_density
from tentacle_model.hysteresis import PreisachModel
from tentacle_control.preisach_server import INVERSE_SERVICE, STRAIN_MODEL
from tentacle_ros import node_support as ns

pytestmark = pytest.mark.graph
NODES = np.arange(25.0, 64.0 + 1e-9, 3.0)


@pytest.fixture
def server(tmp_path):
    forc = forc_from_density(NODES, lambda a,
                             b: 0.004 * np.exp(-((a - 44.0) ** 2 + (b - 36.0) ** 2) / 60.0))
    model = PreisachModel.from_forc(NODES, NODES, forc, loads_n=[2.5], offset=0.9)
    path = tmp_path / "model.json"
    model.save(path)
    graph = start_graph(tmp_path,
                        NodeSpec("tentacle_control", "preisach_server", "preisach_server", [],
                                 {"model_file": str(path)}))
    probe = Probe("probe")
    yield probe, model
    probe.close()
    assert graph.stop() == []


def call(probe, client, strain, load=math.nan):
    future = client.call_async(InverseHysteresis.Request(strain_reference=strain, load_n=load))
    assert probe.spin_until(future.done, 5.0)
    return future.result()


def test_tracks_temperature_and_inverts_without_changing_state(server):
    probe, reference = server
    node = probe.node
    strains = []
    sub = node.create_subscription(Strain, STRAIN_MODEL, strains.append, ns.SENSOR_QOS)
    pub = node.create_publisher(Temperature, topics.BENCH_TEMPERATURE, ns.SENSOR_QOS)
    client = node.create_client(InverseHysteresis, INVERSE_SERVICE)
    assert probe.spin_until(lambda: client.service_is_ready() and pub.get_subscription_count() > 0
                            and sub.get_publisher_count() > 0, 10.0)
    # Best effort: the server's side of each match may come a moment after the probe's, and a
    # sample sent before it is lost (a lost temperature would change the hysteresis state).
    probe.spin_for(0.5)
    history = [25.0, 35.0, 45.0, 50.0, 42.0]
    for temperature in history:
        pub.publish(Temperature(temperature=temperature))
        probe.spin_for(0.2)
    assert probe.spin_until(lambda: len(strains) >= len(history), 5.0)
    expected = [reference.update(t) for t in history]
    assert [m.strain for m in strains[-len(history):]] == pytest.approx(expected)
    first = call(probe, client, 1.2)
    second = call(probe, client, 1.2)
    assert first.success and not first.clamped
    # the query left the state alone
    assert first.temperature_c == pytest.approx(second.temperature_c)
    check = reference.copy()
    assert check.update(first.temperature_c) == pytest.approx(1.2, abs=0.005 * 0.62)
    too_high = call(probe, client, 5.0)
    assert too_high.success and too_high.clamped and "clamped" in too_high.message
    bad = call(probe, client, math.nan)
    assert not bad.success and "not finite" in bad.message
