"""
The bench under the gain-scheduled PID (§3.6).

The bench under the gain-scheduled PID (§3.6): the graph
``tentacle_bringup.graphs.bench_graph("gs")``.

    ros2 launch tentacle_bringup bench_gs.launch.py model:=dual.json reference:=steps:0.9:1.5:0.1

Parameters come from config/bench_gs.yaml (the file `./tentacle experiment bench --controller gs`
uses too). The arguments (driver, reference, bag, discovery, the split across two hosts,
namespace, use_sim_time, port) are described in ``tentacle_bringup.launch_support``.
"""

from tentacle_bringup.launch_support import bench_launch


def generate_launch_description():
    return bench_launch("gs")
