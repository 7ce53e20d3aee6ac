"""
The tentacle experiment on serial_driver: the runner's path to a Teensy, over a virtual device.

``run_tentacle`` with ``driver="serial"`` and no port starts a virtual device (the firmware core
and the virtual tentacle on a pty) and serial_driver on it, in real time, with the virtual
tentacle's Hall calibration named; the six axis controllers then close their loops through the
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


def test_six_axes_track_a_sway_through_serial_driver_and_a_virtual_device(tmp_path):
    # A short lead (the experiments' 120 s warm-up is for scoring), and the thesis's PID, which
    # has no warm-up hold of its own: x sways to -10 deg and back; y holds 0.
    reference = parse_tentacle_reference("sway:x:-10:10", lead_s=10.0, hold_s=15.0)
    metrics = run_tentacle(TentacleRun("serial_sway", reference, "pid", rate_factor=1.0,
                                       driver="serial"), tmp_path / "sway")
    assert set(metrics["axes"]) == set(AXES)
    assert metrics["finished"] is True
    # The virtual plant's own counts (wire and MOSFET temperatures) are the mock's; a device's
    # driver does not know them, and the run says so rather than 0.
    assert metrics["overheat_events"] is None and metrics["mosfet_limit_events"] is None
    # Cold, the thesis's PID first bangs x between its stops; once the springs are warm it
    # follows the sway. A loop that never closed leaves x where it was or at a stop, 10 deg or
    # more from the sway's last level.
    bag = read_bag(tmp_path / "sway" / "bag", [topics.JOINT_STATES, topics.axis_reference_topic(
        "x1")])
    joints = bag[topics.JOINT_STATES]
    references = bag[topics.axis_reference_topic("x1")]
    t_s = joints.time_s
    x1 = np.degrees([m.position[0] for m in joints.messages])
    level = np.degrees([m.data for m in references.messages])
    at = np.searchsorted(references.time_s, t_s, side="right") - 1
    last = (t_s > t_s[-1] - 10.0) & (at >= 0)
    error = np.abs(x1[last] - level[at[last]])
    assert float(np.mean(error)) < 5.0, (float(np.mean(error)), level[at[last]][-1])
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
