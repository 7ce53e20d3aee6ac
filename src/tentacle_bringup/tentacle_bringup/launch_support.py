"""What every launch file of tentacle_bringup shares: DDS discovery and the split across two hosts.

Only the launch files import this module (it needs ``launch``, which a ROS install has).

- ``discovery_range`` (default LOCALHOST: nothing leaves this machine) and ``static_peers``
  set ROS_AUTOMATIC_DISCOVERY_RANGE and ROS_STATIC_PEERS for every node the file starts; a
  lab opts into its network with ``static_peers:=<other host>`` (or ``discovery_range:=SUBNET``).
- ``host``: ``all`` (default) starts the whole graph here; ``bench`` only the driver (the
  computer with the Teensy's USB port); ``workstation`` everything else.
- ``namespace`` (default none) moves every node and topic of the graph into it, so that two
  benches share a domain (``namespace:=/lab1`` and ``namespace:=/lab2``); ``use_sim_time``
  sets that parameter of every node; ``port`` the serial driver's port (default: the YAML's).
"""

from launch.actions import DeclareLaunchArgument, SetEnvironmentVariable
from launch.conditions import IfCondition
from launch.substitutions import LaunchConfiguration, PythonExpression
from launch_ros.actions import PushROSNamespace, SetParameter

HOSTS = ("all", "bench", "workstation")
DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "OFF", "SYSTEM_DEFAULT")


def network_arguments() -> list:
    """The ``discovery_range``, ``static_peers`` and ``host`` arguments, and the environment they set."""
    return [
        DeclareLaunchArgument("discovery_range", default_value="LOCALHOST", choices=list(DISCOVERY_RANGES),
                              description="ROS_AUTOMATIC_DISCOVERY_RANGE of every node started here"),
        DeclareLaunchArgument("static_peers", default_value="",
                              description="ROS_STATIC_PEERS: the other host's address(es), ';'-separated"),
        DeclareLaunchArgument("host", default_value="all", choices=list(HOSTS),
                              description="all: the whole graph; bench: the driver only; workstation: the rest"),
        SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", LaunchConfiguration("discovery_range")),
        SetEnvironmentVariable("ROS_STATIC_PEERS", LaunchConfiguration("static_peers")),
    ]


def on_host(role: str) -> IfCondition:
    """Start a node only where ``host`` is ``all`` or ``role`` (bench | workstation)."""
    if role not in HOSTS[1:]:
        raise ValueError(f"role '{role}' is not bench or workstation")
    return IfCondition(PythonExpression(["'", LaunchConfiguration("host"), f"' in ('all', '{role}')"]))


def graph_arguments() -> list:
    """The ``namespace``, ``use_sim_time`` and ``port`` arguments, and the actions that apply them to
    every node after them in the file."""
    def given(name: str) -> IfCondition:
        return IfCondition(PythonExpression(["'", LaunchConfiguration(name), "' != ''"]))
    return [
        DeclareLaunchArgument("namespace", default_value="",
                              description="namespace of every node and topic (one per bench on a shared domain)"),
        DeclareLaunchArgument("use_sim_time", default_value="false", choices=["true", "false"],
                              description="use_sim_time of every node (true: time from /clock)"),
        DeclareLaunchArgument("port", default_value="",
                              description="serial_driver's port, e.g. /dev/ttyACM0 or auto (default: the YAML's)"),
        PushROSNamespace(LaunchConfiguration("namespace"), condition=given("namespace")),
        SetParameter(name="use_sim_time", value=LaunchConfiguration("use_sim_time")),
        SetParameter(name="port", value=LaunchConfiguration("port"), condition=given("port")),
    ]
