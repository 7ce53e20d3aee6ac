"""A recording killed with SIGKILL: what reached the disk is a complete bag after
`./tentacle bag recover`, short of at most the flush period."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from graph_helpers import start_graph
from tentacle_bringup.bags import FLUSH_PERIOD_S, read_bag
from tentacle_bringup.graph import NodeSpec
from tentacle_model import node_support as ns

pytestmark = pytest.mark.graph


def test_a_killed_recording_is_recovered_but_for_its_last_second(tmp_path):
    bag = tmp_path / "bag"
    graph = start_graph(tmp_path,
                        NodeSpec("tentacle_driver", "mock_driver", "mock_driver", [], {"rate_factor": 1.0}),
                        NodeSpec("tentacle_bringup", "recorder", "recorder", [], {"output": str(bag)}))
    try:
        end = time.monotonic() + 20.0
        while not graph.log_has("recorder", "recording") and time.monotonic() < end:
            time.sleep(0.05)
        recorder = next(process for spec, process, _ in graph.processes if spec.name == "recorder")
        time.sleep(10.0)
        os.killpg(recorder.pid, signal.SIGKILL)
        killed_at = time.time()
    finally:
        graph.stop()
    partial = tmp_path / "bag.partial"
    assert not bag.exists() and not (partial / "metadata.yaml").exists()  # not finished, and does not look it
    result = subprocess.run([sys.executable, "-m", "tentacle_bringup.cli", "bag", "recover", str(partial)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    strain = read_bag(bag, [ns.BENCH_STRAIN])[ns.BENCH_STRAIN]
    stamps = strain.stamp_s
    assert stamps[-1] - stamps[0] >= 9.0, (stamps[0], stamps[-1])
    # Lost: at most the flush period (and the kill's own latency) before the kill.
    assert killed_at - stamps[-1] <= FLUSH_PERIOD_S + 0.5, killed_at - stamps[-1]
    again = subprocess.run([sys.executable, "-m", "tentacle_bringup.cli", "bag", "recover", str(partial)],
                           capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and "already exists" in again.stderr  # never overwrites
