"""
program_player: an identification program played through the running driver, as an action.

Serves tentacle_msgs/action/RunProgram on ``bench/run_program``. A goal names one of the
thesis's programs (``identification_schedules``: forc, pwm-grid, excitation, thermal-pulses,
forc-temperature) and its scaling to the spring; the player then answers every sample the
driver publishes (/bench/temperature: its stamp, and the thermocouple that forc-temperature's
PI loop reads) with the heater's duty on /duty_cycle, stamped with that sample and sent as
this node. So whichever driver runs (mock_driver, or serial_driver on a Teensy) treats it as
any bench controller: its watchdog, limits, overheat cut and owner rule apply, and in lockstep
faster than real time it waits for each answer. Time is the samples' own clock, so a hold
lasts as many samples as it does in process.

Feedback (hold, duty, progress, time left) once a second of wall time; the result when the
program has played out. A cancel (the client's Ctrl-C), a second goal while one plays, or the
samples stopping for ``stale_after_s`` end it with the heater commanded to 0 at once; if this
node dies the driver's watchdog zeroes it. /experiment/info (transient local, what the recorder
keeps) says what plays with ``finished`` false from its first sample, true at its end.
"""

from __future__ import annotations

import json
import math
import time

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.node import Node
from rclpy.task import Future
from sensor_msgs.msg import Temperature
from std_msgs.msg import String
from tentacle_msgs.action import RunProgram
from tentacle_msgs.msg import DutyCycle

from tentacle_model import topics
from tentacle_model.duty_programs import SATURATION_DUTY
from tentacle_ros import node_support as ns

from .identification_schedules import (FORC_CURVES, Playback, counts_from_s, program_holds,
                                       program_slice)

ACTION_NAME = "bench/run_program"
FEEDBACK_PERIOD_S = 1.0
PLAYING_MESSAGE = "playing"  # logged at a program's first sample, for runners that wait on it


class Goal:
    """The program one accepted goal plays, and where it is."""

    def __init__(self, handle: ServerGoalHandle, playback: Playback, info: dict):
        self.handle = handle
        self.playback = playback
        self.info = info
        self.done: Future = Future()
        self.origin_ns: int | None = None  # stamp of the program's first sample
        self.elapsed_s = 0.0
        self.duty = 0.0
        self.last_sample_wall_s = time.monotonic()
        self.last_feedback_wall_s = -math.inf


class ProgramPlayer(Node):
    def __init__(self) -> None:
        super().__init__("program_player")
        self.channel = ns.declare(self, "channel", 0, "the heater's PWM channel", read_only=True,
                                  low=0, high=15)
        self.stale_after_s = ns.declare(self, "stale_after_s", 5.0,
                                        "end a program with the heater at 0 when no sample has "
                                        "come for this long, s (wall time)",
                                        read_only=True, low=0.1, high=600.0)
        self.sender = self.get_fully_qualified_name()
        self.pub_duty = self.create_publisher(DutyCycle, topics.local(topics.DUTY_CYCLE),
                                              ns.DUTY_QOS)
        self.pub_info = self.create_publisher(String, topics.local(topics.EXPERIMENT_INFO),
                                              ns.REFERENCE_QOS)
        self.goal: Goal | None = None
        self.create_subscription(Temperature, topics.local(topics.BENCH_TEMPERATURE),
                                 self.on_sample, ns.EVERY_SAMPLE_QOS)
        self.server = ActionServer(self, RunProgram, ACTION_NAME, self.execute,
                                   goal_callback=self.on_goal, cancel_callback=self.on_cancel)
        ns.steady_timer(self, 0.2, self.check_stale)
        self.get_logger().info(f"ready: {self.resolve_topic_name(ACTION_NAME)} "
                               "(tentacle_msgs/action/RunProgram)")

    def on_goal(self, request: RunProgram.Goal) -> GoalResponse:
        if self.goal is not None:
            self.get_logger().warning(f"refused {request.program}: "
                                      f"{self.goal.info['experiment']} is playing")
            return GoalResponse.REJECT
        try:
            self._holds(request)
        except ValueError as error:
            self.get_logger().error(f"refused goal: {error}")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def on_cancel(self, _handle: ServerGoalHandle) -> CancelResponse:
        return CancelResponse.ACCEPT

    @staticmethod
    def _arguments(request: RunProgram.Goal) -> tuple[str, float, float, int]:
        return (request.program, request.saturation_duty or SATURATION_DUTY,
                request.hold_scale or 1.0, request.curves or FORC_CURVES)

    def _holds(self, request: RunProgram.Goal):
        """Return (the whole program's holds, this goal's piece of them); ValueError if bad."""
        name, saturation, hold_scale, curves = self._arguments(request)
        holds = program_holds(name, saturation, hold_scale, curves=curves)
        return holds, program_slice(holds, request.start_s)

    async def execute(self, handle: ServerGoalHandle) -> RunProgram.Result:
        """Play the goal's program until it ends, is cancelled or its samples stop."""
        request = handle.request
        name, saturation, hold_scale, curves = self._arguments(request)
        holds, piece = self._holds(request)
        playback = Playback(piece)
        info = {"experiment": name, "load_n": request.load_n, "saturation_duty": saturation,
                "hold_scale": hold_scale, **({"curves": curves} if name == "forc" else {}),
                "duration_s": sum(hold.seconds for hold in holds),
                "start_at_s": request.start_s,
                "counts_from_s": counts_from_s(holds, request.start_s),
                "campaign": request.campaign,
                "source": f"{self.sender} through the running driver"}
        self.goal = Goal(handle, playback, info)
        self.get_logger().info(f"{name}: {playback.duration_s:.0f} s of program time from "
                               f"{request.start_s:.0f} s, {len(piece)} holds, at "
                               f"{request.load_n:g} N")
        try:
            finished, message = await self.goal.done
        finally:
            goal, self.goal = self.goal, None
            self.command(0.0, None)
        ns.end_goal(self, handle, finished, f"{name}: {message}")
        return RunProgram.Result(finished=finished, message=message,
                                 played_s=goal.elapsed_s, hold=goal.playback.hold_index,
                                 holds=len(goal.playback.holds))

    def on_sample(self, msg: Temperature) -> None:
        """Answer a sample with the duty its program time asks for."""
        goal = self.goal
        if goal is None or goal.done.done():
            return
        stamp_ns = ns.stamp_ns(msg.header.stamp)
        goal.last_sample_wall_s = time.monotonic()
        if goal.handle.is_cancel_requested:
            self.end(goal, False, f"cancelled after {goal.elapsed_s:.1f} s", msg.header)
            return
        if goal.origin_ns is None:
            goal.origin_ns = stamp_ns
            goal.info["campaign"] = (goal.info["campaign"]
                                     or f"{goal.info['experiment']}-{stamp_ns}")
            self.publish_info(goal, finished=False)
            self.get_logger().info(PLAYING_MESSAGE)
        goal.elapsed_s = (stamp_ns - goal.origin_ns) * 1e-9
        duty = goal.playback.step(goal.elapsed_s, msg.temperature)
        if duty is None:
            self.publish_info(goal, finished=True)
            self.end(goal, True, f"played {goal.elapsed_s:.1f} s", msg.header)
            return
        goal.duty = duty
        self.command(duty, msg.header)
        if goal.last_sample_wall_s - goal.last_feedback_wall_s >= FEEDBACK_PERIOD_S:
            goal.last_feedback_wall_s = goal.last_sample_wall_s
            playback = goal.playback
            played_s = goal.info["start_at_s"] + goal.elapsed_s
            goal.handle.publish_feedback(RunProgram.Feedback(
                hold=playback.hold_index, holds=len(playback.holds), duty=duty,
                progress=min(1.0, played_s / goal.info["duration_s"]),
                remaining_s=max(0.0, playback.duration_s - goal.elapsed_s)))

    def check_stale(self) -> None:
        """End a goal whose samples have stopped, or that was cancelled before any came."""
        goal = self.goal
        if goal is None or goal.done.done():
            return
        silent_s = time.monotonic() - goal.last_sample_wall_s
        if goal.handle.is_cancel_requested and goal.origin_ns is None:
            self.end(goal, False, "cancelled before its first sample", None)
        elif silent_s > self.stale_after_s:
            self.end(goal, False, f"no sample from the driver for {silent_s:.1f} s (after "
                                  f"{goal.elapsed_s:.1f} s of program): stopped", None)

    def end(self, goal: Goal, finished: bool, message: str, header) -> None:
        self.command(0.0, header)
        goal.done.set_result((finished, message))

    def command(self, duty: float, header) -> None:
        """Send ``duty`` on the heater's channel, stamped with the sample it answers (if any)."""
        msg = DutyCycle(channels=[self.channel], duty=[float(duty)], sender=self.sender)
        msg.header.stamp = header.stamp if header is not None else self.get_clock().now().to_msg()
        self.pub_duty.publish(msg)

    def publish_info(self, goal: Goal, finished: bool) -> None:
        self.pub_info.publish(String(data=json.dumps(
            {**goal.info, "start_ns": goal.origin_ns, "finished": finished})))


def main(args: list[str] | None = None) -> int:
    return ns.spin_node(ProgramPlayer, "program_player", args)


if __name__ == "__main__":
    raise SystemExit(main())
