"""
The bench graph split across two hosts (network namespaces joined by a veth pair), over DDS.

The driver (mock_driver, or serial_driver with the firmware core on a pty) runs on the ``bench``
host, the controller, the reference generator and the recorder on the ``workstation`` host, in
real time as in a lab. Discovery as a lab sets it: localhost-only
(the project's default) must keep each host to itself; static peers and multicast must close
the loop. A pulled cable must leave no heater on, and the loop must come back by itself.
"""

from __future__ import annotations

import json
import os
import time

import numpy as np
import pytest

from graph_helpers import start_graph
from tentacle_bag import read_bag
from dataclasses import replace

from tentacle_experiments import BenchRun, LinkOutage, bench_series, run_bench
from tentacle_bringup import NodeSpec
from tentacle_bringup import VirtualHosts, unavailable_reason
from tentacle_control.references import parse_reference

pytestmark = [pytest.mark.graph,
              pytest.mark.skipif(unavailable_reason() is not None,
                                 reason="two virtual hosts need network namespaces: "
                                        f"{unavailable_reason()}")]

# A step in real time: 8 s at 1.0, then 12 s at 1.3 (settled within 2 s).
RUN = BenchRun("step-up", parse_reference("step:1.0:1.3", lead_s=8.0, hold_s=12.0),
               rate_factor=1.0)
COMMAND_TIMEOUT_MS = 500.0  # run_bench's command timeout in real time
SAMPLE_PERIOD_MS = 25.0
# Noise: in real time this experiment's RMSE moves from run to run with the machine's load, one
# host or two (a loaded run may come out better or worse); the loop over the link must be no worse
# than one host by more than that.
RMSE_TOLERANCE = 0.03


def domain() -> int:
    return int(os.environ["ROS_DOMAIN_ID"])


@pytest.fixture(scope="module")
def one_host(tmp_path_factory):
    return run_bench(RUN, tmp_path_factory.mktemp("one_host") / "run", domain_id=domain())


def samples_in_window(out, run: BenchRun) -> np.ndarray:
    series = bench_series(out / "bag")
    t0 = series["reference_t"][0]
    t = series["strain_t"]
    return t[(t >= t0) & (t <= t0 + run.reference.duration_s)]


def test_localhost_discovery_keeps_each_host_to_itself(tmp_path):
    with VirtualHosts("localhost") as hosts:
        graph = start_graph(tmp_path)
        graph.start(NodeSpec("tentacle_bag", "recorder", "bench_recorder", [],
                             {"output": str(tmp_path / "bench_bag"), "topics": ["/bench/strain"]}),
                    hosts.bench)
        graph.start(NodeSpec("tentacle_bag", "recorder", "recorder", [],
                             {"output": str(tmp_path / "workstation_bag"),
                              "topics": ["/bench/strain"]}),
                    hosts.workstation)
        graph.start(NodeSpec("tentacle_driver", "mock_driver", "mock_driver", [], {}), hosts.bench)
        time.sleep(8.0)
        graph.check()
        assert graph.stop() == []
    heard_on_bench = read_bag(tmp_path / "bench_bag")
    heard_on_workstation = read_bag(tmp_path / "workstation_bag")
    # the driver was talking, on its own host
    assert len(heard_on_bench["/bench/strain"].messages) > 100
    assert "/bench/strain" not in heard_on_workstation  # and nothing of it crossed the link


def test_the_loop_closes_across_two_hosts_with_static_peers(one_host, tmp_path):
    with VirtualHosts("static-peers") as hosts:
        metrics = run_bench(RUN, tmp_path / "run", domain_id=domain(), hosts=hosts)
    link = metrics["hosts"]
    assert link["samples_lost"] == 0 and link["commands_lost"] == 0, link
    assert link["samples_sent"] > 700 and link["commands_sent"] > 700, link
    assert metrics["rmse"] <= one_host["rmse"] * (1.0 + RMSE_TOLERANCE), \
        (metrics["rmse"], one_host["rmse"])
    assert metrics["settling_time_s"][0] is not None and metrics["settling_time_s"][0] < 6.0
    # The workstation's bag is complete: every 40 Hz sample of the experiment, no gap.
    window = samples_in_window(tmp_path / "run", RUN)
    assert len(window) >= RUN.reference.duration_s * 40.0 and np.diff(window).max() < 0.03
    assert metrics["loop_latency"]["samples"] > 700 \
        and metrics["loop_latency"]["p99_ms"] is not None


def test_a_pulled_cable_zeroes_the_heater_within_the_timeout_and_the_loop_comes_back(
        one_host, tmp_path):
    with VirtualHosts("multicast") as hosts:
        metrics = run_bench(RUN, tmp_path / "run", domain_id=domain(), hosts=hosts,
                            outage=LinkOutage(at_s=13.0, length_s=2.0))
    outage = metrics["outage"]
    assert outage["heater_on_at_outage"], outage  # holding 1.3 takes heat: the cut is real
    # The driver's command timeout counts from the last command that got through; the cut lands
    # on the first sample after it.
    # off inside the outage
    assert outage["safe_after_last_command_ms"] is not None, json.dumps(outage)
    # Both on the driver's own sample stamps: the timeout plus the sample that applies it, and a
    # second sample's slack for a tick a busy host delivers late.
    assert outage["safe_after_last_command_ms"] <= COMMAND_TIMEOUT_MS + 2 \
        * SAMPLE_PERIOD_MS, outage
    assert outage["time_to_safe_ms"] <= COMMAND_TIMEOUT_MS + 2 * SAMPLE_PERIOD_MS, outage
    # Whatever reliable DDS delivers late once the link is back is refused, never applied.
    assert outage["stale_refused"] >= outage["late_commands"] \
        and not outage["heater_on_from_late"], outage
    # It resumes at all, well inside the run; how fast DDS rediscovers is benchmarks/two_hosts.py's
    # figure.
    assert outage["resumed_after_s"] is not None and outage["resumed_after_s"] < 10.0, outage
    marks = [m for m in outage["gap_marks"] if m["topic"] == "/bench/strain"]
    # the 2 s outage, and rediscovery
    assert len(marks) == 1 and 1.8 < marks[0]["gap_s"] < 5.0, outage["gap_marks"]
    link = metrics["hosts"]
    assert link["samples_lost"] == 0 and link["commands_lost"] == 0, link  # outside the outage
    # Back on the reference after the outage: the last 3 s within the settling band of 1.3.
    series = bench_series(tmp_path / "run" / "bag")
    t0 = series["reference_t"][0]
    tail = (series["strain_t"] > t0 + RUN.reference.duration_s - 3.0) & \
           (series["strain_t"] <= t0 + RUN.reference.duration_s)
    assert np.abs(series["strain"][tail] - 1.3).max() < 0.02 * 1.3, series["strain"][tail]
    assert metrics["rmse"] < 1.25 * one_host["rmse"], (metrics["rmse"], one_host["rmse"])


SERIAL_RUN = replace(RUN, reference=parse_reference("step:1.0:1.3", lead_s=8.0, hold_s=10.0),
                     driver="serial")


def test_the_serial_path_closes_its_loop_across_two_hosts(tmp_path):
    """
    The serial path closes its loop across two hosts.

    virtual_device + serial_driver on the bench host: the same loop as on one host, every sample
    recorded.
    """
    one = run_bench(SERIAL_RUN, tmp_path / "one", domain_id=domain())
    with VirtualHosts("static-peers") as hosts:
        two = run_bench(SERIAL_RUN, tmp_path / "two", domain_id=domain(), hosts=hosts)
    link = two["hosts"]
    assert link["samples_lost"] == 0 and link["commands_lost"] == 0 and link["samples_sent"] \
        > 600, link
    assert two["rmse"] <= one["rmse"] * (1.0 + RMSE_TOLERANCE), (two["rmse"], one["rmse"])
    assert two["settling_time_s"][0] is not None and two["settling_time_s"][0] < 6.0
    window = samples_in_window(tmp_path / "two", SERIAL_RUN)
    assert len(window) >= SERIAL_RUN.reference.duration_s * 40.0 and np.diff(window).max() < 0.03
