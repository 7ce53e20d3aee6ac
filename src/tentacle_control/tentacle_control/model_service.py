"""
The bench controller's ffb law on the graph, its T_ff from preisach_server.

The bench controller's ffb law on the graph: the feedforward-feedback cascade of thesis
fig. 3.13 (§3.5) with its T_ff from preisach_server.

T_ff comes from preisach_server's InverseHysteresis service (``call_async``, one query in
flight, never waited for); T_fb from a PID on the strain error; a PI on the temperature
error gives the duty. The temperature is the thermal observer's estimate by default
(the thermocouple lags the wire by seconds, which the thesis blamed for the cascade's
slow settling), or the thermocouple itself. ``tentacle_control.cascade`` has the rules.

Bad input is handled visibly: a reference out of the model's reach is clamped by the
server and warned about; a service that is missing or does not answer within
``service_timeout_s`` drops the cascade to the plain strain PID (the controller's PID gains)
until it answers again. All of it is counted on /diagnostics.
"""

from __future__ import annotations

import math
from collections import OrderedDict
from typing import Any

from diagnostic_msgs.msg import DiagnosticStatus
from rclpy.node import Node
from tentacle_msgs.msg import Strain
from tentacle_msgs.srv import InverseHysteresis

from tentacle_model import topics
from tentacle_ros import node_support as ns

from .bench_settings import ffb_law

STRAIN_MODEL = topics.BENCH_STRAIN_MODEL
INVERSE_SERVICE = topics.INVERSE_HYSTERESIS
# logged once; a runner waits for the line before the samples flow
SERVICE_FOUND_MESSAGE = "model service found"


class ModelServiceFeedforward:
    """
    The ffb law on a node, with its T_ff queries to preisach_server.

    The ffb law on ``node`` (a bench controller: its ``loop``, ``pid``, ``pub_diagnostics``),
    with its T_ff queries to preisach_server; ``settings``: ``bench_settings.FFB``'s values.
    """

    def __init__(self, node: Node, settings: dict[str, Any]) -> None:
        self.node = node
        self.load_n, self.service_timeout_s = settings["load_n"], settings["service_timeout_s"]
        self.query_period_s = 1.0 / settings["feedforward_rate_hz"]
        node.loop.law = ffb_law(node.pid, settings)
        self.cascade = node.loop.law.cascade
        self.client = node.create_client(InverseHysteresis, topics.local(INVERSE_SERVICE))
        self._pending = None
        self._pending_since_s = 0.0
        self._pending_reference = math.nan
        self._last_query_s = -math.inf
        self._last_answer_s: float | None = None
        self._last_model_stamp_s: float | None = None
        self.queries = self.timeouts = self.clamped = self.failures = 0
        self.service_found = False
        self.fallback_reason = "waiting for the model service"
        # Measured strain by sample stamp, so that the model's output error pairs the two
        # strains of one sample however late the server's answer comes.
        self._measured_by_stamp: OrderedDict[int, float] = OrderedDict()
        node.create_subscription(Strain, topics.local(STRAIN_MODEL), self.on_model_strain,
                                 ns.SENSOR_QOS)
        ns.steady_timer(node, 0.05, self.check_service)

    # --- inputs -------------------------------------------------------------------------
    MEASURED_KEPT = 400  # samples of measured strain kept for the pairing: 10 s at 40 Hz

    def observe_measured(self, msg: Strain) -> None:
        """Keep a measured strain sample by stamp, for the pairing with the model's."""
        self._measured_by_stamp[ns.stamp_ns(msg.header.stamp)] = msg.strain
        while len(self._measured_by_stamp) > self.MEASURED_KEPT:
            self._measured_by_stamp.popitem(last=False)

    def on_model_strain(self, msg: Strain) -> None:
        stamp_s = ns.stamp_seconds(msg.header.stamp)
        measured = self._measured_by_stamp.get(ns.stamp_ns(msg.header.stamp))
        # a model sample with no measured one (dropped, or too old) is skipped
        if measured is not None:
            dt = 0.0 if self._last_model_stamp_s is None else stamp_s - self._last_model_stamp_s
            self._last_model_stamp_s = stamp_s
            self.cascade.observe_model_strain(msg.strain, measured, dt)
        self.query()

    # --- the service --------------------------------------------------------------------
    def query(self) -> None:
        """Ask for T_ff of the current target: at most feedforward_rate_hz, one query in flight."""
        target = self.cascade.model_target()
        now_s = self.node.get_clock().now().nanoseconds * 1e-9
        if target is None or self._pending is not None or now_s - self._last_query_s \
                < self.query_period_s - 1e-9:
            return
        if not self.client.service_is_ready():
            self._fall_back(f"service {INVERSE_SERVICE} is not available")
            return
        request = InverseHysteresis.Request(strain_reference=float(target),
                                            load_n=float(self.load_n))
        self._pending = self.client.call_async(request)
        self._pending_since_s = self._last_query_s = now_s
        self._pending_reference = self.node.loop.reference
        self._pending.add_done_callback(self.on_answer)
        self.queries += 1

    def on_answer(self, future) -> None:
        """Take an answer: a failed one is counted; a lasting silence drops the feedforward."""
        if future is not self._pending:
            return  # an answer that timed out earlier
        self._pending = None
        try:
            response = future.result()
        except Exception as error:  # noqa: BLE001 - rclpy raises whatever the middleware gives
            response, reason = None, f"service call failed: {error}"
        else:
            reason = "no response" if response is None else response.message
        if response is None or not response.success:
            self.failures += 1
            self.node.get_logger().warning(f"model query failed ({reason})",
                                           throttle_duration_sec=10.0)
            return
        self._last_answer_s = self.node.get_clock().now().nanoseconds * 1e-9
        if response.clamped:
            self.clamped += 1
            self.node.get_logger().warning(
                "strain target outside the model's reach "
                f"{response.reachable_min:.3f}..{response.reachable_max:.3f}"
                f" from its state: T_ff clamped to {response.temperature_c:.1f} degC",
                throttle_duration_sec=10.0)
        if self.cascade.feedforward_c is None and self.fallback_reason:
            self.node.get_logger().info("feedforward available (T_ff "
                                        f"{response.temperature_c:.1f} degC)")
            self.fallback_reason = ""
        strain = self.node.loop.last_strain if self.node.loop.last_strain is not None \
            else self._pending_reference
        self.cascade.offer_feedforward(response.temperature_c, self._pending_reference, strain)

    def check_service(self) -> None:
        """
        Cancel an overdue query; without a good answer for service_timeout_s, feedback only.

        Cancel a query that is overdue; without a good answer for service_timeout_s, feedback
        only. Also queries on its own, so that a missing server (no model strain) is noticed.
        """
        if not self.service_found and self.client.service_is_ready():
            self.service_found = True
            self.node.get_logger().info(f"{SERVICE_FOUND_MESSAGE}: {self.client.srv_name}")
        self.query()
        now_s = self.node.get_clock().now().nanoseconds * 1e-9
        if self._pending is not None and now_s - self._pending_since_s > self.service_timeout_s:
            self._pending.cancel()
            self.client.remove_pending_request(self._pending)
            self._pending = None
            self.timeouts += 1
        silent = (self._last_answer_s is not None
                  and now_s - self._last_answer_s > self.service_timeout_s)
        if silent and self.cascade.feedforward_c is not None:
            self._fall_back(f"no answer from {INVERSE_SERVICE} for {self.service_timeout_s:g} s")

    def _fall_back(self, reason: str) -> None:
        if self.cascade.feedforward_c is not None or reason != self.fallback_reason:
            self.node.get_logger().warning(f"{reason}: strain PID only",
                                           throttle_duration_sec=10.0)
        if self.cascade.feedforward_c is not None:
            self.cascade.drop_feedforward()
        self.fallback_reason = reason

    # --- health -------------------------------------------------------------------------
    def publish_diagnostics(self) -> None:
        c = self.cascade
        if c.feedforward_c is None:
            level, message = DiagnosticStatus.WARN, f"feedback only: {self.fallback_reason}"
        else:
            level, message = DiagnosticStatus.OK, "ok"
        values = {"feedforward_c": c.feedforward_c, "feedback_c": round(c.feedback_c, 3),
                  "setpoint_c": round(c.setpoint_c, 3), "feedback_active": c.feedback_active,
                  "bias": round(c.bias, 4), "queries": self.queries, "timeouts": self.timeouts,
                  "failures": self.failures, "clamped": self.clamped,
                  "rejected_updates": c.rejected_updates,
                  "temperature_source": self.node.loop.law.temperature_source}
        ns.publish_diagnostics(self.node, self.node.pub_diagnostics,
                               f"{self.node.get_name()}: cascade", level,
                               message, values)
