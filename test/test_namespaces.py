"""
Two benches on one domain, each in its own namespace.

Two benches on one domain, each in its own namespace: every node and topic of a bench moves
with it (the parameter files apply there too), and neither hears the other.
"""

from __future__ import annotations

import time

import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from graph_helpers import start_graph
from tentacle_bag import read_bag
from tentacle_bringup import share_config
from tentacle_bringup import NodeSpec
from tentacle_driver.publishers import STREAMING_MESSAGE
from tentacle_model import topics

pytestmark = pytest.mark.graph

BENCHES = {"/lab1": 1.1, "/lab2": 1.4}  # namespace -> its reference after the lead
RUN_S = 10.0  # of streaming on both benches


def bench(namespace: str, level: float, out) -> list[NodeSpec]:
    config = [share_config("bench_pid.yaml")]
    return [
        NodeSpec("tentacle_bag", "recorder", "recorder", config,
                 {"output": str(out / namespace.strip("/"))}, namespace=namespace),
        NodeSpec("tentacle_driver", "mock_driver", "mock_driver", config, {}, namespace=namespace),
        NodeSpec("tentacle_control", "bench_pid", "bench_pid", config, {}, namespace=namespace),
        NodeSpec("tentacle_control", "reference_generator", "reference_generator", config,
                 {"reference": f"step:1.0:{level}", "lead_s": 2.0, "hold_s": 60.0},
                 namespace=namespace),
    ]


def test_two_benches_in_two_namespaces_share_a_domain_without_crosstalk(tmp_path):
    specs = [spec for namespace,
             level in BENCHES.items() for spec in bench(namespace, level, tmp_path)]
    graph = start_graph(tmp_path, *specs)
    try:
        # RUN_S of streaming on both benches, however long eight processes take to start here.
        logs = [tmp_path / "logs" / f"{namespace.strip('/')}_mock_driver.log"
                for namespace in BENCHES]
        end = time.monotonic() + 60.0
        while not all(STREAMING_MESSAGE in log.read_text(errors="replace") for log in logs):
            graph.check()
            assert time.monotonic() < end, "the two mock drivers did not both stream within 60 s"
            time.sleep(0.1)
        time.sleep(RUN_S)
        graph.check()
    finally:
        assert graph.stop() == []
    for namespace, level in BENCHES.items():
        bag = tmp_path / namespace.strip("/")
        with AnyReader([bag]) as reader:
            names = {c.topic for c in reader.connections}
        assert {f"{namespace}{topics.BENCH_STRAIN}", f"{namespace}{topics.DUTY_CYCLE}",
                f"{namespace}{topics.DIAGNOSTICS}"} <= names, names
        assert all(name.startswith(namespace + "/")
                   for name in names), names  # nothing of the other bench
        data = read_bag(bag,
                        required=[topics.BENCH_STRAIN, topics.BENCH_STRAIN_REFERENCE,
                                  topics.DUTY_CYCLE,
                                  topics.BENCH_CONTROLLER_STATUS])
        references = {round(m.data, 6) for m in data[topics.BENCH_STRAIN_REFERENCE].messages}
        assert level in references and references <= {1.0, level}, (namespace, references)
        status_references = {round(m.reference,
                                   6) for m in data[topics.BENCH_CONTROLLER_STATUS].messages}
        assert status_references <= {1.0, level}, (namespace, status_references)
        # One controller's commands: one per control step, not two benches' worth.
        commands, steps = (len(data[topics.DUTY_CYCLE].messages),
                           len(data[topics.BENCH_CONTROLLER_STATUS].messages))
        assert steps > 200 and abs(commands - steps) <= 0.05 * steps, (namespace, commands, steps)
        # One driver's samples, 25 ms apart in its own stamps; two drivers' would interleave at
        # 12.5 ms. (Stamps, not counts over wall time: a busy recorder may drop a best-effort
        # sample.)
        period_s = float(np.median(np.diff(np.sort(data[topics.BENCH_STRAIN].time_s))))
        assert period_s == pytest.approx(0.025, abs=0.002), (namespace, period_s)
