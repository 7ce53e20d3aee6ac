"""The bench under PID: driver (mock by default), bench_pid, reference generator, recorder.

    ros2 launch tentacle_bringup bench_pid.launch.py driver:=mock_driver reference:=steps:0.9:1.5:0.1

Parameters come from config/bench_pid.yaml (the file the demo uses too).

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
    params = os.path.join(get_package_share_directory("tentacle_bringup"), "config", "bench_pid.yaml")
    driver = LaunchConfiguration("driver")
    reference = LaunchConfiguration("reference")
    bag = LaunchConfiguration("bag")
    return LaunchDescription([
        *network_arguments(),
        *graph_arguments(),
        DeclareLaunchArgument("driver", default_value="mock_driver", description="mock_driver or serial_driver"),
        DeclareLaunchArgument("reference", default_value="step:1.0:1.5", description="reference spec"),
        DeclareLaunchArgument("bag", default_value="", description="bag directory to create "
                              "(default: tentacle_<date>-<time>, as ros2 bag record names them)"),
        Node(package="tentacle_driver", executable=driver, name=driver, parameters=[params],
             condition=on_host("bench")),
        Node(package="tentacle_control", executable="bench_pid", name="bench_pid", parameters=[params],
             condition=on_host("workstation")),
        Node(package="tentacle_control", executable="reference_generator", name="reference_generator",
             parameters=[params, {"reference": reference}],
             condition=on_host("workstation")),
        Node(package="tentacle_bringup", executable="recorder", name="recorder",
             parameters=[params, {"output": bag}],
             condition=on_host("workstation")),
    ])
