"""
The firmware's FORC automation (Appendix D) as the drivers' FirmwareForc action.

PROTOCOL.md "FORC automation": on ``FORC(beta0, alpha0, step, hold)`` the device itself drives
channel 0 under its temperature loop through every reversal and hold, sends ``FORC_POINT`` at
the end of each hold and ends in ``EVENT FORC_DONE``, or ``FORC_ABORTED`` on its watchdog, an
overheat, a thermocouple loss, ``MODE``, ``DUTY`` on channel 0 or ``FORC`` with hold 0. The
driver that owns the device serves ``bench/firmware_forc`` with this class: a goal sends the
frame, each point goes out on /bench/forc_point (and the recorder keeps it), the firmware's
ending is the result, a cancel sends the abort. While a sequence runs the driver must not
re-send a duty on its own (``running``): its reconnect and refresh frames would abort it; a new
command from a controller still does, as the protocol says.

The device's frames arrive on the driver's reader thread; the goal is ended by a timer on the
executor, which also notices a device whose samples no longer carry the FORC state bit (a
sequence ended while the link was down, so its event was lost).
"""

from __future__ import annotations

import json
import threading
import time
from collections.abc import Callable
from typing import Any

from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.action.server import ServerGoalHandle
from rclpy.node import Node
from rclpy.task import Future
from std_msgs.msg import String
from tentacle_msgs.action import FirmwareForc
from tentacle_msgs.msg import ForcPoint

from tentacle_model import topics
from tentacle_ros import node_support as ns

from .protocol import STATE_BITS

ACTION_NAME = "bench/firmware_forc"
HOLD_MS_MAX = 2**32 - 1
CC_RANGE_C = (-327.0, 327.0)  # the frame's centi-degC are int16
START_BUDGET_S = 2.0  # a sequence the samples never show running was refused


def forc_fields(goal: FirmwareForc.Goal, overheat_c: float) -> dict[str, int]:
    """Return the FORC frame's fields for ``goal``; ValueError saying what is out of range."""
    values = (goal.beta0_c, goal.alpha0_c, goal.step_c)
    if not all(CC_RANGE_C[0] <= v <= CC_RANGE_C[1] for v in values):
        raise ValueError(f"beta0 {goal.beta0_c:g}, alpha0 {goal.alpha0_c:g}, step {goal.step_c:g}"
                         f" degC: each within {CC_RANGE_C[0]:g} .. {CC_RANGE_C[1]:g}")
    if not goal.step_c > 0.0 or not goal.alpha0_c > goal.beta0_c:
        raise ValueError(f"a FORC grid needs step > 0 and alpha0 > beta0 (got step "
                         f"{goal.step_c:g}, {goal.beta0_c:g} .. {goal.alpha0_c:g} degC)")
    if not goal.alpha0_c < overheat_c:
        raise ValueError(f"alpha0 {goal.alpha0_c:g} degC is not below the overheat cut "
                         f"{overheat_c:g} degC (the firmware refuses it)")
    if not 0.001 <= goal.hold_s <= HOLD_MS_MAX / 1000.0:
        raise ValueError(f"hold {goal.hold_s:g} s: 0.001 .. {HOLD_MS_MAX / 1000.0:.0f} s")
    return {"beta0_cc": int(round(goal.beta0_c * 100)),
            "alpha0_cc": int(round(goal.alpha0_c * 100)),
            "step_cc": int(round(goal.step_c * 100)), "hold_ms": int(round(goal.hold_s * 1000))}


class FirmwareForcServer:
    """
    The FirmwareForc action of a driver node.

    ``send(name, fields)`` writes a frame to the device; ``strain_of_counts`` turns an encoder
    count into eq. 2.18's strain; ``overheat_c`` is the driver's cut, which alpha0 stays below;
    ``streaming()`` tells whether the device's samples flow (a goal before that is refused: the
    driver's first frames would abort the sequence, and nothing would be recorded).
    """

    def __init__(self, node: Node, send: Callable[[str, dict], Any],
                 strain_of_counts: Callable[[int], float], overheat_c: float,
                 streaming: Callable[[], bool]):
        self.node = node
        self.send = send
        self.streaming = streaming
        self.strain_of_counts = strain_of_counts
        self.overheat_c = overheat_c
        self.pub_point = node.create_publisher(ForcPoint, topics.local(topics.BENCH_FORC_POINT),
                                               ns.COMMAND_QOS)
        self.pub_info = node.create_publisher(String, topics.local(topics.EXPERIMENT_INFO),
                                              ns.REFERENCE_QOS)
        self._lock = threading.Lock()
        self._running = False
        self._ended: tuple[bool, str] | None = None  # set on the reader thread
        self._points = 0
        self._last: dict[str, float] = {}
        self._reported = 0
        self._abort_sent = False
        self._seen_running = False
        self._started_s = 0.0
        self._handle: ServerGoalHandle | None = None
        self._done: Future | None = None
        self._info: dict = {}
        ActionServer(node, FirmwareForc, ACTION_NAME, self.execute,
                     goal_callback=self.on_goal, cancel_callback=lambda _: CancelResponse.ACCEPT)
        ns.steady_timer(node, 0.2, self.poll)

    @property
    def running(self) -> bool:
        """Tell whether a sequence runs on the device: no duty may be re-sent on channel 0."""
        with self._lock:
            return self._running

    def on_goal(self, goal: FirmwareForc.Goal) -> GoalResponse:
        try:
            forc_fields(goal, self.overheat_c)
        except ValueError as error:
            self.node.get_logger().error(f"firmware FORC refused: {error}")
            return GoalResponse.REJECT
        if self.running or self._done is not None:
            self.node.get_logger().warning("firmware FORC refused: one runs already")
            return GoalResponse.REJECT
        if not self.streaming():
            self.node.get_logger().warning("firmware FORC refused: the device's samples do not "
                                           "flow yet")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    async def execute(self, handle: ServerGoalHandle) -> FirmwareForc.Result:
        """Start the sequence on the device and wait for its end (or a cancel's abort)."""
        goal = handle.request
        fields = forc_fields(goal, self.overheat_c)
        self._handle, self._done = handle, Future()
        with self._lock:
            self._running, self._ended, self._points = True, None, 0
            self._abort_sent, self._seen_running = False, False
        self._started_s = time.monotonic()
        self._info = {"experiment": "firmware-forc", "load_n": goal.load_n,
                      "beta0_c": goal.beta0_c, "alpha0_c": goal.alpha0_c, "step_c": goal.step_c,
                      "hold_s": goal.hold_s, "source": f"{self.node.get_name()}: the firmware's "
                      "FORC automation"}
        self.publish_info(finished=False)
        if not self.send("forc", fields):
            with self._lock:
                self._running, self._ended = False, (False, "the device is not connected")
        self.node.get_logger().info(f"firmware FORC: {goal.beta0_c:g} .. {goal.alpha0_c:g} degC "
                                    f"in {goal.step_c:g} K, {goal.hold_s:g} s holds")
        try:
            finished, message = await self._done
        finally:
            self._handle, self._done = None, None
        self.publish_info(finished=finished)
        ns.end_goal(self.node, handle, finished, f"firmware FORC: {message}")
        return FirmwareForc.Result(finished=finished, message=message, points=self._points)

    # --- the device's frames (reader thread) ------------------------------------------------
    def on_point(self, fields: dict[str, Any], stamp) -> None:
        point = ForcPoint(index=int(fields["index"]), alpha_c=fields["alpha_cc"] / 100.0,
                          beta_c=fields["beta_cc"] / 100.0,
                          temperature_c=fields["temperature_cc"] / 100.0,
                          strain=float(self.strain_of_counts(int(fields["encoder"]))))
        point.header.stamp = stamp
        self.pub_point.publish(point)
        with self._lock:
            self._points += 1
            self._last = {"alpha_c": point.alpha_c, "beta_c": point.beta_c,
                          "temperature_c": point.temperature_c}

    def on_event(self, name: str, arg: int) -> None:
        """Take the firmware's FORC_DONE / FORC_ABORTED (``arg``: the points it measured)."""
        if name not in ("forc_done", "forc_aborted"):
            return
        with self._lock:
            if not self._running:
                return
            self._running = False
            self._ended = ((True, f"done: {arg} points") if name == "forc_done" else
                           (False, f"aborted by the firmware after {arg} points (watchdog, "
                                   "overheat, thermocouple, MODE, DUTY on channel 0 or a cancel)"))

    def on_state(self, state: int) -> None:
        """Take a sample's state bits: a sequence seen running that no longer is ended unheard."""
        with self._lock:
            if state & STATE_BITS["forc"]:
                self._seen_running = True
            elif self._running and self._seen_running:
                self._running = False
                self._ended = (False, "the firmware's FORC stopped without a word (the link was "
                                      "down: its watchdog aborts a sequence)")

    # --- executor side ------------------------------------------------------------------------
    def poll(self) -> None:
        """End the goal the reader thread saw end; relay a cancel; publish the feedback."""
        handle, done = self._handle, self._done
        if handle is None or done is None or done.done():
            return
        with self._lock:
            if (self._ended is None and not self._seen_running
                    and time.monotonic() - self._started_s > START_BUDGET_S):
                self._running = False
                self._ended = (False, "the firmware did not start the sequence within "
                                      f"{START_BUDGET_S:g} s (its REJECTED event, if any, is in "
                                      "the driver's log)")
            ended, points, last = self._ended, self._points, dict(self._last)
        if ended is not None:
            done.set_result(ended)
            return
        if handle.is_cancel_requested and not self._abort_sent:
            self._abort_sent = True
            self.send("forc", {"beta0_cc": 0, "alpha0_cc": 0, "step_cc": 0, "hold_ms": 0})
        if points != self._reported and last:
            self._reported = points
            handle.publish_feedback(FirmwareForc.Feedback(points=points, **last))

    def publish_info(self, finished: bool) -> None:
        self.pub_info.publish(String(data=json.dumps({**self._info, "finished": finished})))
