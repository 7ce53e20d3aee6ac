"""
The tentacle's loop latency, measured where the bar means it: in real time, as on the hardware.

    ./tentacle exec python benchmarks/loop_latency.py [--seconds 150] [--runs 1] [--rate-factor 1]

Runs the tentacle's full graph (mock_driver, the six axis controllers, reference generator,
recorder over DDS) on the cone of the bar under each controller and in both layouts of the
controllers (six nodes in one process, the default; six processes), and prints the mock
driver's loop latency over each whole run, p50 and p99: from its publish of a
/tentacle/joint_states sample to the first /duty_cycle command stamped with that sample arriving
back at the driver (wall time; bar p99 <= 5 ms). Beside them, the same afternoon, a bare DDS hop:
this process publishes the samples at the driver's rate to six nodes in one other process that
answer each at once, no control law; the layout's bar is a p99 within 2x the bare hop's.

``--rate-factor`` above 1 shows what the same 2 cores do with that many times the message rate
(faster than real time the loop runs in lockstep, so there the latency costs wall time only).
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from tentacle_bringup import (TENTACLE_CONTROLLERS, TENTACLE_LAYOUTS, free_domain_id,
                              isolated_environment)
from tentacle_control.tentacle_references import parse_tentacle_reference
from tentacle_experiments import LATENCY_BAR_P99_MS, LEAD_S, TentacleRun, run_tentacle

HOP_BAR_FACTOR = 2.0
SAMPLE_RATE_HZ = 100.0  # the tentacle firmware's report rate (tentacle.yaml)
ECHO = """
import sys
from sensor_msgs.msg import JointState
from tentacle_msgs.msg import DutyCycle
from tentacle_model import topics
from tentacle_ros import node_support as ns
from rclpy.node import Node

class Echo(Node):
    def __init__(self, index):
        super().__init__(f"echo_{index}")
        self.out = self.create_publisher(DutyCycle, topics.local(topics.DUTY_CYCLE), ns.DUTY_QOS)
        self.create_subscription(JointState, topics.local(topics.JOINT_STATES), self.answer,
                                 ns.SENSOR_QOS)

    def answer(self, msg):
        reply = DutyCycle()
        reply.header.stamp = msg.header.stamp
        reply.sender = self.get_name()
        self.out.publish(reply)

sys.exit(ns.spin_nodes([lambda i=i: Echo(i) for i in range(6)], "echo", sys.argv[1:]))
"""


def bare_hop_ms(seconds: float) -> tuple[float, float]:
    """Return (p50, p99) of a sample's hop to the first of six echo nodes in another process."""
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from sensor_msgs.msg import JointState
    from tentacle_msgs.msg import DutyCycle

    from tentacle_model import topics
    from tentacle_ros import node_support as ns

    environment = isolated_environment(free_domain_id())
    echo = subprocess.Popen([sys.executable, "-c", ECHO], env=environment)
    saved = {key: os.environ.get(key) for key in environment}
    os.environ.update(environment)
    context = rclpy.Context()
    rclpy.init(context=context)
    try:
        node = rclpy.create_node("hop_source", context=context)
        sent: dict[int, float] = {}
        latencies: list[float] = []
        out = node.create_publisher(JointState, topics.local(topics.JOINT_STATES), ns.SENSOR_QOS)

        def on_answer(msg: DutyCycle) -> None:
            published = sent.pop(ns.stamp_ns(msg.header.stamp), None)
            if published is not None:
                latencies.append(time.monotonic() - published)

        node.create_subscription(DutyCycle, topics.local(topics.DUTY_CYCLE), on_answer,
                                 ns.DUTY_QOS)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        while out.get_subscription_count() < 6:
            executor.spin_once(timeout_sec=0.1)
        time.sleep(1.0)
        end = time.monotonic() + seconds
        next_s = time.monotonic()
        while time.monotonic() < end:
            if time.monotonic() >= next_s:
                msg = JointState()
                msg.header.stamp = node.get_clock().now().to_msg()
                msg.name, msg.position = ["x1"], [0.0]
                sent[ns.stamp_ns(msg.header.stamp)] = time.monotonic()
                out.publish(msg)
                next_s += 1.0 / SAMPLE_RATE_HZ
            executor.spin_once(timeout_sec=max(0.0, min(next_s - time.monotonic(), 0.01)))
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.shutdown(context=context)
        echo.terminate()
        echo.wait(10)
        for key, value in saved.items():
            if value is None:
                os.environ.pop(key, None)
            else:
                os.environ[key] = value
    values = 1e3 * np.asarray(latencies)
    return float(np.percentile(values, 50)), float(np.percentile(values, 99))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.strip().splitlines()[0])
    parser.add_argument("--seconds", type=float, default=LEAD_S + 30.0,
                        help=f"sim time per run, the {LEAD_S:g} s lead included (default: lead + "
                             "30 s)")
    parser.add_argument("--runs", type=int, default=1, help="runs per controller and layout")
    parser.add_argument("--rate-factor", type=float, default=1.0)
    parser.add_argument("--hop-seconds", type=float, default=60.0,
                        help="length of the bare hop's measurement")
    args = parser.parse_args()
    if not args.seconds > LEAD_S + 1.0:
        parser.error(f"--seconds must exceed the {LEAD_S:g} s lead")
    reference = parse_tentacle_reference("conical:20:60", lead_s=LEAD_S,
                                         hold_s=args.seconds - LEAD_S)
    print(f"loop latency, conical:20:60 for {args.seconds:g} s at {args.rate_factor:g}x real time "
          f"(bar: p99 <= {LATENCY_BAR_P99_MS:g} ms, and <= {HOP_BAR_FACTOR:g}x the bare hop's)",
          flush=True)
    hop_p50, hop_p99 = bare_hop_ms(args.hop_seconds)
    print(f"  bare DDS hop to six nodes in one process: p50 {hop_p50:.2f} ms  p99 {hop_p99:.2f} "
          "ms", flush=True)
    worst = {layout: 0.0 for layout in TENTACLE_LAYOUTS}
    with tempfile.TemporaryDirectory() as scratch:
        for layout in TENTACLE_LAYOUTS:
            for controller in TENTACLE_CONTROLLERS:
                for run_index in range(args.runs):
                    name = f"latency-{layout}-{controller}-{run_index}"
                    metrics = run_tentacle(TentacleRun(name, reference, controller,
                                                       args.rate_factor, layout=layout),
                                           Path(scratch) / name)
                    latency = metrics["latency_ms"]
                    worst[layout] = max(worst[layout], latency["p99"])
                    print(f"  {layout:<9} {controller:<11} run {run_index + 1}: p50 "
                          f"{latency['p50']:.2f} ms  "
                          f"p99 {latency['p99']:.2f} ms  RMSE x1 y1 x2 y2 "
                          f"{metrics['mean_rmse_deg_x1y1x2y2']:.3f} deg", flush=True)
    hop_p50_after, hop_p99_after = bare_hop_ms(args.hop_seconds)
    print(f"  bare DDS hop again, after the runs: p50 {hop_p50_after:.2f} ms  p99 "
          f"{hop_p99_after:.2f} ms")
    hop = max(hop_p99, hop_p99_after)
    for layout, p99 in worst.items():
        print(f"{layout}: worst p99 {p99:.2f} ms = {p99 / hop:.2f}x the bare hop's {hop:.2f} ms "
              f"(bar <= {HOP_BAR_FACTOR:g}x: "
              f"{'met' if p99 <= HOP_BAR_FACTOR * hop else 'missed'}; "
              f"<= {LATENCY_BAR_P99_MS:g} ms: {'met' if p99 <= LATENCY_BAR_P99_MS else 'missed'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
