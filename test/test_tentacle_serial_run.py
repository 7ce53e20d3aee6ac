"""
The tentacle experiment on serial_driver: the runner's path to a Teensy, over a virtual device.

``run_tentacle`` with ``driver="serial"`` and no port starts a virtual device (the firmware core
and the virtual tentacle on a pty) and serial_driver on it, in real time, with the virtual
tentacle's Hall calibration named; the six axis controllers then drive their springs through the
same firmware a Teensy runs. With a port, the CLI refuses to start without the real tentacle's
own files.
"""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest

from tentacle_bag import read_bag
from tentacle_experiments import TentacleRun, run_tentacle
from tentacle_control.tentacle_references import AXES, parse_tentacle_reference
from tentacle_model import topics

pytestmark = pytest.mark.graph


def test_the_runner_drives_the_six_axes_through_serial_driver_and_a_virtual_device(tmp_path):
    """
    The runner's serial path: a virtual device, serial_driver on it, the axes' commands applied.

    The loop's tracking through this same firmware is test_serial_driver_graph's; here the run
    is a short one (a warm-up hold and one switch, the thesis's PID), and what is checked is the
    path: the device's samples at its 100 Hz in the bag, every spring heated through it.
    """
    reference = parse_tentacle_reference("sway:x:-10:10", lead_s=3.0, hold_s=4.0, switches=1)
    metrics = run_tentacle(TentacleRun("serial_sway", reference, "pid", rate_factor=1.0,
                                       driver="serial"), tmp_path / "sway")
    assert set(metrics["axes"]) == set(AXES)
    assert metrics["finished"] is True
    # The virtual plant's own counts (wire and MOSFET temperatures) are the mock's; a device's
    # driver does not know them, and the run says so rather than 0.
    assert metrics["overheat_events"] is None and metrics["mosfet_limit_events"] is None
    bag = read_bag(tmp_path / "sway" / "bag", [topics.JOINT_STATES, topics.DUTY_CYCLE_APPLIED])
    stamps = bag[topics.JOINT_STATES].time_s
    assert np.median(np.diff(stamps)) == pytest.approx(0.010, abs=0.0005)  # device time
    applied = np.array([list(m.duty) for m in bag[topics.DUTY_CYCLE_APPLIED].messages])
    assert applied.shape[1] == 12 and np.all(applied.max(axis=0) > 0.0), applied.max(axis=0)
    assert (tmp_path / "sway" / "bag" / "metadata.yaml").is_file()


def test_a_real_tentacle_is_refused_without_its_own_files(tmp_path):
    command = [sys.executable, "-m", "tentacle_experiments", "experiment", "tentacle", "--driver",
               "serial", "--port", "/dev/ttyACM0", "--out", str(tmp_path / "run")]
    refused = subprocess.run(command, capture_output=True, text=True, timeout=60)
    assert refused.returncode == 2
    assert "--hall-calibration FILE and --guard FILE" in refused.stderr, refused.stderr
    refused = subprocess.run(command + ["--rate-factor", "2"], capture_output=True, text=True,
                             timeout=60)
    assert refused.returncode == 2 and "real time" in refused.stderr, refused.stderr
    assert not (tmp_path / "run").exists()
