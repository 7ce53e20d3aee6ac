"""The bench under the feedforward-feedback cascade: driver (mock by default), preisach_server,
bench_ffb, reference generator, recorder.

    ros2 launch tentacle_bringup bench_ffb.launch.py model:=dual.json reference:=sine:1.25:0.25:120

Parameters come from config/bench_ffb.yaml (the file `./tentacle experiment bench --controller ffb` uses).

Discovery (``discovery_range``, ``static_peers``), the split across two hosts (``host:=bench``:
the driver; ``host:=workstation``: the rest), ``namespace``, ``use_sim_time`` and ``port`` are the
arguments of ``tentacle_bringup.launch_support``.
"""

import os

from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from tentacle_bringup.launch_support import graph_arguments, network_arguments, on_host


def generate_launch_description():
    params = os.path.join(get_package_share_directory("tentacle_bringup"), "config", "bench_ffb.yaml")
    driver = LaunchConfiguration("driver")
    reference = LaunchConfiguration("reference")
    bag = LaunchConfiguration("bag")
    return LaunchDescription([
        *network_arguments(),
        *graph_arguments(),
        DeclareLaunchArgument("driver", default_value="mock_driver", description="mock_driver or serial_driver"),
        DeclareLaunchArgument("reference", default_value="step:1.0:1.5", description="reference spec"),
        DeclareLaunchArgument("model", description="hysteresis model file (./tentacle identify)"),
        DeclareLaunchArgument("bag", default_value="", description="bag directory to create "
                              "(default: tentacle_<date>-<time>, as ros2 bag record names them)"),
        Node(package="tentacle_driver", executable=driver, name=driver, parameters=[params],
             condition=on_host("bench")),
        Node(package="tentacle_control", executable="preisach_server", name="preisach_server",
             parameters=[params, {"model_file": LaunchConfiguration("model")}],
             condition=on_host("workstation")),
        Node(package="tentacle_control", executable="bench_ffb", name="bench_ffb", parameters=[params],
             condition=on_host("workstation")),
        Node(package="tentacle_control", executable="reference_generator", name="reference_generator",
             parameters=[params, {"reference": reference}],
             condition=on_host("workstation")),
        Node(package="tentacle_bringup", executable="recorder", name="recorder",
             parameters=[params, {"output": bag}],
             condition=on_host("workstation")),
    ])
