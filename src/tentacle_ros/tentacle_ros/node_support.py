"""
ROS adapter helpers shared by every tentacle node.

ROS adapter helpers shared by every tentacle node: QoS profiles, the reference subscription,
parameter declaration, diagnostics, stamps, timers and ``spin_node``.

The topic names are plain strings in ``tentacle_model.topics``; this package is the ROS side
the driver, control and bringup nodes share (the model package stays free of rclpy).
"""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import QoSRequestedIncompatibleQoSInfo, SubscriptionEventCallbacks
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.qos import (QoSDurabilityPolicy, QoSHistoryPolicy, QoSPolicyKind, QoSProfile,
                       QoSReliabilityPolicy,
                       qos_policy_name_from_kind, qos_profile_sensor_data)
from rclpy.qos_overriding_options import QoSOverridingOptions
from std_msgs.msg import Float64
from tentacle_model.topics import local

SENSOR_QOS = qos_profile_sensor_data
# Sensor-data QoS for a subscriber whose state depends on every sample (preisach_server's
# hysteresis state: a dropped sample near a reversal loses an extremum): a queue deep
# enough to ride out a scheduling hiccup of a faster-than-real-time run.
EVERY_SAMPLE_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=100,
                              reliability=QoSReliabilityPolicy.BEST_EFFORT,
                              durability=QoSDurabilityPolicy.VOLATILE)
COMMAND_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1,
                         reliability=QoSReliabilityPolicy.RELIABLE,
                         durability=QoSDurabilityPolicy.VOLATILE)
# /duty_cycle has a writer per controller (six on the tentacle) and one reader queue for all
# of them: at depth 1 a command that arrived while the driver was busy was overwritten by
# the next controller's (a quarter of them at 1x). Deep enough for two rounds of twelve.
DUTY_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=24,
                      reliability=QoSReliabilityPolicy.RELIABLE,
                      durability=QoSDurabilityPolicy.VOLATILE)
# References are commands too, but a late joiner that asks for it should still get the current one.
REFERENCE_QOS = QoSProfile(history=QoSHistoryPolicy.KEEP_LAST, depth=1,
                           reliability=QoSReliabilityPolicy.RELIABLE,
                           durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
# The policies of a controller's reference subscription a user may override at start-up.
REFERENCE_OVERRIDABLE = (QoSPolicyKind.RELIABILITY, QoSPolicyKind.DURABILITY)


def subscribe_reference(node: Node, topic: str, callback: Callable[[Float64], None]):
    """
    Subscribe to the controller's reference.

    The controller's reference subscription: REFERENCE_QOS by default, so that a reference
    published before the controller started still arrives. Its reliability and durability take
    ROS's QoS overrides (``qos_overrides.<topic>.subscription.durability:=volatile`` hears a
    volatile publisher: rclpy's default, `ros2 topic pub`'s, foxglove_bridge's). A publisher it
    cannot match is logged with both remedies instead of a silence. One subscription, not one per
    durability: the events executor gives no message info to order two copies of a message, and
    an older copy arriving late moves the reference backwards.
    """
    resolved = node.resolve_topic_name(local(topic))

    def incompatible(event: QoSRequestedIncompatibleQoSInfo) -> None:
        policy = qos_policy_name_from_kind(event.last_policy_kind)
        node.get_logger().error(
            f"a publisher on {resolved} is incompatible with this controller's reference "
            "subscription "
            f"(policy {policy}; {event.total_count} so far): publish it reliable and transient "
            "local "
            "(`ros2 topic pub --qos-reliability reliable --qos-durability transient_local`), or "
            "start the "
            f"controller with `-p qos_overrides.{resolved}.subscription.durability:=volatile`")
    events = SubscriptionEventCallbacks(incompatible_qos=incompatible)
    overrides = QoSOverridingOptions(REFERENCE_OVERRIDABLE)
    return node.create_subscription(Float64, local(topic), callback, REFERENCE_QOS,
                                    event_callbacks=events, qos_overriding_options=overrides)


def declare(node: Node, name: str, default: Any, description: str, *, read_only: bool = False,
            low: float | None = None, high: float | None = None) -> Any:
    """Declare a parameter with a descriptor (range for numbers) and return its value."""
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if low is not None or high is not None:
        if isinstance(default, int) and not isinstance(default, bool):
            descriptor.integer_range = [IntegerRange(from_value=int(low if low is not None else
                                                                    -2**31),
                                                     to_value=int(high if high is not None
                                                                  else 2**31 - 1), step=0)]
        else:
            descriptor.floating_point_range = [FloatingPointRange(
                from_value=float(low if low is not None else -sys.float_info.max),
                to_value=float(high if high is not None else sys.float_info.max), step=0.0)]
    return node.declare_parameter(name, default, descriptor).value


def diagnostic_array(stamp: Any, name: str, level: bytes, message: str, values: dict[str, Any],
                     hardware_id: str = "") -> DiagnosticArray:
    """One DiagnosticStatus (values as strings) in a DiagnosticArray stamped ``stamp``."""
    status = DiagnosticStatus(name=name, level=level, message=message, hardware_id=hardware_id)
    status.values = [KeyValue(key=k, value=str(v)) for k, v in values.items()]
    array = DiagnosticArray()
    array.header.stamp = stamp
    array.status = [status]
    return array


def publish_diagnostics(node: Node, publisher: Any, name: str, level: bytes, message: str,
                        values: dict[str, Any], hardware_id: str = "") -> bool:
    """
    Publish ``diagnostic_array`` stamped now on ``node``'s clock.

    ``diagnostic_array`` stamped now on ``node``'s clock, published; nothing (False) while that
    clock has not started (sim time before the first /clock): a status stamped 0 would start a
    bag in 1970.
    """
    now = node.get_clock().now()
    if now.nanoseconds == 0:
        return False
    publisher.publish(diagnostic_array(now.to_msg(), name, level, message, values, hardware_id))
    return True


def stamp_seconds(stamp: Any) -> float:
    """builtin_interfaces/Time -> float seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def stamp_ns(stamp: Any) -> int:
    """builtin_interfaces/Time -> integer nanoseconds (exact: a key for matching samples)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def steady_timer(node: Node, period_s: float, callback: Callable[[], None]):
    """
    Create a timer in wall time on the steady clock.

    A timer in wall time on the steady clock: for health and safety checks, and the only
    kind the EventsExecutor (``spin_node(..., events_executor=True)``) runs.
    """
    return node.create_timer(period_s, callback, clock=Clock(clock_type=ClockType.STEADY_TIME))


def fix_clock_source(node: Node) -> None:
    """
    Refuse a change of ``use_sim_time`` once ``node`` runs.

    Refuse a change of ``use_sim_time`` once ``node`` runs: its stamps, integrators, timeouts
    and the samples it is answering would jump from one clock to the other mid-run. The node
    starts on the clock its parameters give (``-p use_sim_time:=true``).
    """
    started_with = node.get_parameter("use_sim_time").value

    def check(parameters: list) -> SetParametersResult:
        for parameter in parameters:
            if parameter.name == "use_sim_time" and parameter.value != started_with:
                return SetParametersResult(successful=False, reason=(
                    f"use_sim_time is fixed while {node.get_name()} runs (it started with "
                    f"{started_with}); "
                    "restart the node with -p use_sim_time:=" + str(parameter.value).lower()))
        return SetParametersResult(successful=True)

    # rclpy calls the newest callback first, so this refusal comes before TimeSource's own one
    # switches the clock.
    node.add_on_set_parameters_callback(check)


def end_goal(node: Node, handle: Any, finished: bool, message: str) -> None:
    """
    End an action goal by its outcome, and log it.

    Succeeded when ``finished``, else canceled if a cancel was asked for, else aborted; the
    message as info or, when not finished, as a warning.
    """
    if finished:
        handle.succeed()
    elif handle.is_cancel_requested:
        handle.canceled()
    else:
        handle.abort()
    (node.get_logger().info if finished else node.get_logger().warning)(message)


def spin_node(node_factory: Callable[[], Node], name: str, args: list[str] | None = None, *,
              events_executor: bool = False) -> int:
    """
    Run a node: init, spin, clean exit on Ctrl-C, SIGTERM or a bad parameter.

    main() of every node: init, spin, clean exit on Ctrl-C, SIGTERM or a bad parameter
    (a node's own check, or rclpy's: wrong type, out of its range), which exits 2 with one line.

    ``events_executor``: rclpy's experimental EventsExecutor, about half the CPU per
    message, for a node that takes thousands of messages per second and has no timers
    (it has no sim-time timers). It does not return from ``spin`` on SIGINT, so this
    loop handles the signals itself.
    """
    if events_executor:
        return spin_nodes([node_factory], name, args)
    rclpy.init(args=args)
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    node = None
    try:
        node = node_factory()
        fix_clock_source(node)
        rclpy.spin(node)
    except (KeyboardInterrupt, rclpy.executors.ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as error:
        print(f"[{name}] error: {error}", file=sys.stderr)
        return 2
    finally:
        _close(node)
        rclpy.try_shutdown()
    return 0


def _close(node: Node | None) -> None:
    if node is not None:
        shutdown = getattr(node, "close", None)
        if shutdown is not None:
            shutdown()
        node.destroy_node()


def spin_nodes(node_factories: list[Callable[[], Node]], name: str,
               args: list[str] | None = None) -> int:
    """
    Run a process of several nodes on one EventsExecutor.

    main() of a process of several nodes on one EventsExecutor (ROS composition's layout: each
    node keeps its own name and parameters, and a message between them or from outside is taken
    by one executor instead of waking one process per node). Errors and signals as
    ``spin_node``.
    """
    from rclpy.experimental import EventsExecutor
    from rclpy.signals import SignalHandlerOptions

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = []
    for signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(signum, lambda *_: stop.append(True))
    nodes: list[Node] = []
    executor = None
    try:
        for factory in node_factories:
            nodes.append(factory())
            fix_clock_source(nodes[-1])
        executor = EventsExecutor()
        for node in nodes:
            executor.add_node(node)
        while not stop:
            executor.spin_once(timeout_sec=0.1)
    except (ValueError, ParameterException) as error:
        print(f"[{name}] error: {error}", file=sys.stderr)
        return 2
    finally:
        for node in reversed(nodes):
            if executor is not None:
                executor.remove_node(node)
            _close(node)
        if executor is not None:
            executor.shutdown()
        rclpy.try_shutdown()
    return 0
