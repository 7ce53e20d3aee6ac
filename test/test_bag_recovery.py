"""
A recording killed with SIGKILL recovers to a complete bag.

A recording killed with SIGKILL: what reached the disk is a complete bag after
`./tentacle bag recover`, short of at most the flush period.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest

from graph_helpers import start_graph
from tentacle_bag import FLUSH_PERIOD_S, read_bag
from tentacle_bringup import NodeSpec
from tentacle_model import topics

pytestmark = pytest.mark.graph


def test_a_killed_recording_is_recovered_but_for_its_last_second(tmp_path):
    bag = tmp_path / "bag"
    graph = start_graph(tmp_path,
                        NodeSpec("tentacle_driver", "mock_driver", "mock_driver", [],
                                 {"rate_factor": 1.0}),
                        NodeSpec("tentacle_bag", "recorder", "recorder", [], {"output": str(bag)}))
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
    # not finished, and does not look it
    assert not bag.exists() and not (partial / "metadata.yaml").exists()
    result = subprocess.run([sys.executable, "-m", "tentacle_experiments", "bag", "recover",
                             str(partial)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    strain = read_bag(bag, [topics.BENCH_STRAIN])[topics.BENCH_STRAIN]
    stamps = strain.stamp_s
    assert stamps[-1] - stamps[0] >= 9.0, (stamps[0], stamps[-1])
    # Lost: at most the flush period (and the kill's own latency) before the kill.
    assert killed_at - stamps[-1] <= FLUSH_PERIOD_S + 0.5, killed_at - stamps[-1]
    again = subprocess.run([sys.executable, "-m", "tentacle_experiments", "bag", "recover",
                            str(partial)],
                           capture_output=True, text=True, timeout=120)
    assert again.returncode == 2 and "already exists" in again.stderr  # never overwrites


def test_a_full_disk_stops_the_recording_with_an_error_and_a_readable_prefix(tmp_path):
    """
    A full disk stops the recording with an error and a readable prefix.

    A file-size limit (what a full disk looks like to the writer) on the recorder: it stops
    recording, says ERROR on /diagnostics and in its log, and what it wrote recovers.
    """
    from graph_helpers import Probe
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus

    bag = tmp_path / "bag"
    graph = start_graph(tmp_path, NodeSpec("tentacle_driver", "mock_driver", "mock_driver", [],
                                           {"rate_factor": 5.0}))
    spec = NodeSpec("tentacle_bag", "recorder", "recorder", [], {"output": str(bag)})
    log_path = tmp_path / "recorder.log"
    probe = Probe("diagnostics_watch")
    errors: list[DiagnosticArray] = []
    probe.node.create_subscription(
        DiagnosticArray, topics.DIAGNOSTICS,
        lambda m: errors.append(m) if m.status and m.status[0].name == "recorder"
        and m.status[0].level == DiagnosticStatus.ERROR else None, 10)
    with log_path.open("w") as log:
        recorder = subprocess.Popen(["prlimit", "--fsize=300000", "--", *spec.command()],
                                    stdout=log,
                                    stderr=subprocess.STDOUT, env=graph.env,
                                    start_new_session=True)
    try:
        assert probe.spin_until(lambda: bool(errors), 60.0), log_path.read_text()[-2000:]
        assert recorder.poll() is None  # it stopped recording, not running
        os.killpg(recorder.pid, signal.SIGINT)
        recorder.wait(10.0)
    finally:
        if recorder.poll() is None:
            os.killpg(recorder.pid, signal.SIGKILL)
        probe.close()
        graph.stop()
    text = log_path.read_text()
    assert "recording stopped" in text and "Traceback" not in text, text[-2000:]
    partial = tmp_path / "bag.partial"
    assert not bag.exists()
    result = subprocess.run([sys.executable, "-m", "tentacle_experiments", "bag", "recover",
                             str(partial)],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    stamps = read_bag(bag, [topics.BENCH_STRAIN])[topics.BENCH_STRAIN].stamp_s
    assert stamps.size > 100 and stamps[-1] - stamps[0] > 2.0
