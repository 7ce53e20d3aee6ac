"""The tentacle under six axis controllers: driver, x1…y3 controllers, references, recorder.

    ros2 launch tentacle_bringup tentacle.launch.py driver:=serial_driver controller:=recommended \
        reference:=conical:20:60

Parameters come from config/tentacle.yaml: the driver's section, and the shared section of
the chosen controller (pid | recommended) for every axis_controller instance.

Discovery (``discovery_range``, ``static_peers``), the split across two hosts (``host:=bench``:
the driver; ``host:=workstation``: the rest), ``namespace``, ``use_sim_time`` and ``port`` are the
arguments of ``tentacle_bringup.launch_support``.
"""

import os

import yaml
from ament_index_python.packages import get_package_share_directory
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch.substitutions import LaunchConfiguration
from launch_ros.actions import Node

from tentacle_bringup.launch_support import graph_arguments, network_arguments, on_host
from tentacle_model.topics import TENTACLE_AXES

AXES = TENTACLE_AXES


def controllers(context):
    params = os.path.join(get_package_share_directory("tentacle_bringup"), "config", "tentacle.yaml")
    with open(params) as f:
        config = yaml.safe_load(f)
    chosen = LaunchConfiguration("controller").perform(context)
    if chosen not in ("pid", "recommended"):
        raise RuntimeError(f"controller:={chosen}: pid or recommended")
    shared = config[chosen]["ros__parameters"]
    # Per-axis sections (<axis>_controller) override the shared set, e.g. gains or channel_a/_b.
    return [Node(package="tentacle_control", executable="axis_controller", name=f"{axis}_controller",
                 parameters=[{**shared, **(config.get(f"{axis}_controller") or {}).get("ros__parameters", {}),
                              "axis": axis}],
                 condition=on_host("workstation")) for axis in AXES]


def generate_launch_description():
    params = os.path.join(get_package_share_directory("tentacle_bringup"), "config", "tentacle.yaml")
    driver = LaunchConfiguration("driver")
    return LaunchDescription([
        *network_arguments(),
        *graph_arguments(),
        DeclareLaunchArgument("driver", default_value="mock_driver", description="mock_driver or serial_driver"),
        DeclareLaunchArgument("controller", default_value="recommended",
                              description="recommended (thermal guard on every wire and MOSFET) or pid (the thesis's)"),
        DeclareLaunchArgument("reference", default_value="conical:20:60",
                              description="sway:x:-25:25 | incremental:x:-30:30:10 | conical:CONE_DEG:PERIOD_S"),
        DeclareLaunchArgument("bag", default_value="", description="bag directory to create "
                              "(default: tentacle_<date>-<time>, as ros2 bag record names them)"),
        Node(package="tentacle_driver", executable=driver, name=driver, parameters=[params],
             condition=on_host("bench")),
        OpaqueFunction(function=controllers),
        Node(package="tentacle_control", executable="reference_generator", name="reference_generator",
             parameters=[params, {"reference": LaunchConfiguration("reference")}],
             condition=on_host("workstation")),
        Node(package="tentacle_bringup", executable="recorder", name="recorder",
             parameters=[params, {"output": LaunchConfiguration("bag"),
                                  "topics": ["/tentacle/joint_states", "/tentacle/hall_voltage", "/duty_cycle",
                                             "/duty_cycle/applied", "/diagnostics",
                                             *[f"/tentacle/{a}/reference" for a in AXES],
                                             *[f"/tentacle/{a}/status" for a in AXES]]}],
             condition=on_host("workstation")),
    ])
