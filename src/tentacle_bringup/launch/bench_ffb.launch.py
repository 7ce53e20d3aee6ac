"""
The bench under the feedforward-feedback cascade (§3.5), with preisach_server.

The bench under the feedforward-feedback cascade (§3.5), with preisach_server: the graph
``tentacle_bringup.graphs.bench_graph("ffb")``.

    ros2 launch tentacle_bringup bench_ffb.launch.py model:=dual.json reference:=sine:1.25:0.25:120

Parameters come from config/bench_ffb.yaml (the file `./tentacle experiment bench --controller ffb`
uses too). The arguments (driver, reference, bag, discovery, the split across two hosts,
namespace, use_sim_time, port) are described in ``tentacle_bringup.launch_support``.
"""

from tentacle_bringup.launch_support import bench_launch


def generate_launch_description():
    return bench_launch("ffb")
