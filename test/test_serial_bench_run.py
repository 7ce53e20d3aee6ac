"""
``./tentacle experiment bench --driver serial --port P``: the bench run on a user's Teensy.

The runner starts no device of its own on a port it is given; a virtual device on a pty of the
test's own stands in for the Teensy on its USB port.
"""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from tentacle_driver.virtual_device import DeviceProcess

pytestmark = pytest.mark.graph


def test_a_bench_experiment_runs_on_a_given_port_as_on_a_users_teensy(tmp_path):
    """
    The bench experiment on a port the user names (here a virtual device's pty).

    ``./tentacle experiment bench --driver serial --port P`` starts no device of its own: the
    graph's serial_driver opens P, as it opens the Teensy's, and the run ends in its bag and
    metrics as any other. A port is a real spring: the shipped thermal model (made on the virtual
    bench) is taken only by name, which this one, a virtual device, may do.
    """
    link = tmp_path / "ttyACM0"
    device = DeviceProcess("bench", link)
    assert device.wait_for("plugged", 20.0), device.stop()
    command = [sys.executable, "-m", "tentacle_experiments", "experiment", "bench", "--driver",
               "serial", "--port", str(link), "--reference", "step:1.0:1.3", "--duration", "12",
               "--json", "--out", str(tmp_path / "run")]
    try:
        refused = subprocess.run(command, capture_output=True, text=True, timeout=120)
        assert refused.returncode == 2 and "--thermal-model FILE" in refused.stderr, \
            refused.stderr
        result = subprocess.run(command + ["--thermal-model", "virtual"], capture_output=True,
                                text=True, timeout=240)
        assert result.returncode == 0, result.stderr[-3000:]
        assert f"on the device on {link}" in result.stderr, result.stderr[-2000:]
        metrics = json.loads(result.stdout)
        assert metrics["strain_samples"] > 300  # 40 Hz from the device, over the reference's span
        assert metrics["finished"] is True
        assert metrics["peak_wire_true_c"] is None  # the hardware path knows no true wire
        assert (tmp_path / "run" / "bag").is_dir() and not list(tmp_path.glob("run/ttyTeensy"))
    finally:
        device.stop()
    refused = subprocess.run([sys.executable, "-m", "tentacle_experiments", "experiment", "bench",
                              "--driver", "serial", "--rate-factor", "20", "--out",
                              str(tmp_path / "fast")], capture_output=True, text=True,
                             timeout=120)
    assert refused.returncode == 2 and "real time" in refused.stderr, refused.stderr
