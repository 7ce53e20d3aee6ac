"""
``~/reset_overheat`` (std_srvs/Trigger), on both drivers.

``~/reset_overheat`` (std_srvs/Trigger): the one way a latched overheat cut ends, on both
drivers.

The driver's guard releases only below its release temperature; the firmware is then sent
CLEAR_FAULT and releases by its own rule (PROTOCOL.md, Failsafes), answering EVENT
FAULT_CLEARED. Every call is logged with what it found, so a bag's /rosout says who released
a cut and when.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable

from rclpy.node import Node
from std_srvs.srv import Trigger

from .duty_guard import DutyGuard


def create_overheat_reset(node: Node, guard: DutyGuard, clear_firmware: Callable[[], None],
                          lock: threading.Lock | None = None) -> None:
    """
    Create the reset_overheat service on ``node``.

    The service on ``node``: ``guard.reset_overheat``, then ``clear_firmware()`` (send
    CLEAR_FAULT) when the guard released or held nothing; ``lock`` guards the guard where a reader
    thread feeds it.
    """

    def reset(request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        with lock if lock is not None else contextlib.nullcontext():
            response.success, response.message = guard.reset_overheat()
        if response.success:
            clear_firmware()
            response.message += ("; CLEAR_FAULT sent: the firmware releases by its own raw "
                                 "reading and "
                                 "answers in the log ('firmware: CLEAR_FAULT accepted' or "
                                 "'refused')")
        (node.get_logger().warning if response.success else node.get_logger().error)(
            f"reset_overheat: {response.message}")
        return response

    node.create_service(Trigger, "~/reset_overheat", reset)
