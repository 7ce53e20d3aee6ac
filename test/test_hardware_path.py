"""
The README's hardware path, with a virtual device on the Teensy's port.

The bench's campaign ends in a model and a run on it: a FORC bag recorded through the graph,
``identify`` on it, then ``experiment bench --controller gs --driver serial --port P`` with that
model and a thermal model named on a port that, for all the runner knows, is a real Teensy (here
a virtual device's pty, which is why the shipped ``virtual`` thermal model is the right one).
The FORC bag comes from mock_driver faster than real time: its path through program_player is the
serial one's (``test_program_graph``), and at 1x a campaign outlasts CI.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys

import pytest

from tentacle_bag import run_finished
from tentacle_driver.virtual_device import DeviceProcess
from tentacle_experiments import ProgramRun, run_program_graph

pytestmark = pytest.mark.graph


def tentacle(*arguments: str, timeout_s: float = 300.0) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "tentacle_experiments", *arguments],
                          capture_output=True, text=True, timeout=timeout_s)


def test_a_forc_bag_identifies_a_model_that_gs_tracks_with_on_a_teensys_port(tmp_path):
    forc = tmp_path / "forc_2.5"
    result = run_program_graph(ProgramRun("forc", curves=2, hold_scale=0.2, rate_factor=30.0),
                               forc, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    assert result.finished and run_finished(forc) is True, result.message
    identified = tentacle("identify", str(forc), "--out", str(tmp_path / "model.json"))
    assert identified.returncode == 0, identified.stderr[-2000:]

    link = tmp_path / "ttyACM0"
    device = DeviceProcess("bench", link)
    assert device.wait_for("plugged", 20.0), device.stop()
    try:
        run = tentacle("experiment", "bench", "--driver", "serial", "--port", str(link),
                       "--controller", "gs", "--model", str(tmp_path / "model.json"),
                       "--thermal-model", "virtual", "--reference", "step:1.0:1.3",
                       "--duration", "15", "--json", "--out", str(tmp_path / "gs"))
    finally:
        device.stop()
    assert run.returncode == 0, run.stderr[-3000:]
    metrics = json.loads(run.stdout)
    assert metrics["finished"] is True
    assert metrics["strain_samples"] > 400
    # The step up to 1.3 was reached: the gs law closed its loop through the device.
    assert metrics["rmse"] < 0.15, metrics["rmse"]
