"""
The tentacle under six axis controllers: the graph ``tentacle_bringup.graphs.tentacle_graph``.

    ros2 launch tentacle_bringup tentacle.launch.py driver:=serial_driver controller:=recommended \
        reference:=conical:20:60

Parameters come from config/tentacle.yaml: the driver's section, and the shared section of
the chosen controller (pid | recommended) for every axis_controller instance, with its
``<axis>_controller`` overrides. The other arguments are described in
``tentacle_bringup.launch_support``.
"""

from tentacle_bringup.launch_support import tentacle_launch


def generate_launch_description():
    return tentacle_launch()
