r"""
The bench's identification graph: ``tentacle_bringup.graphs.identification_graph()``.

    ros2 launch tentacle_bringup bench_identification.launch.py driver:=serial_driver bag:=forc_2n5
    ros2 action send_goal --feedback /bench/run_program tentacle_msgs/action/RunProgram \\
        "{program: forc, load_n: 2.5}"

The driver, program_player (the RunProgram action: forc | pwm-grid | excitation |
thermal-pulses | forc-temperature) and the recorder, with config/bench_identification.yaml;
the arguments (driver, bag, discovery, the split across two hosts, namespace, use_sim_time,
port) are described in ``tentacle_bringup.launch_support``. The recorded bag is what
`./tentacle identify` fits.
"""

from tentacle_bringup.launch_support import identification_launch


def generate_launch_description():
    return identification_launch()
