"""
The bench under the PID (thesis §3.4): the graph ``tentacle_bringup.graphs.bench_graph("pid")``.

    ros2 launch tentacle_bringup bench_pid.launch.py driver:=mock_driver
reference:=steps:0.9:1.5:0.1

Parameters come from config/bench_pid.yaml (the file `./tentacle experiment bench --controller pid`
uses too). The arguments (driver, reference, bag, discovery, the split across two hosts,
namespace, use_sim_time, port) are described in ``tentacle_bringup.launch_support``.
"""

from tentacle_bringup.launch_support import bench_launch


def generate_launch_description():
    return bench_launch("pid")
