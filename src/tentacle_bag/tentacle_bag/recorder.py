"""
recorder: every topic of the bench graph -> a rosbag2 bag with MCAP storage.

Raw subscriptions hand the CDR bytes as they came off the wire to rosbags (rclpy's
serialize_message pads its output, which rosbags rejects). Each message is logged at
its receive time on the node's clock (sim time under use_sim_time). The bag is closed
cleanly on SIGINT/SIGTERM; until then it lives under ``<output>.partial`` and is
renamed into place when complete (its storage file too), so an interrupted recording never
looks finished and a finished one never looks interrupted. Killed (SIGKILL, power), it loses at
most FLUSH_PERIOD_S of log time: ``./tentacle bag recover <output>.partial`` makes the rest a
complete bag.

Under sim time nothing is logged before the first /clock: what arrives earlier is held and
logged at the clock's first valid time, so a bag never starts at 0 (1970).

Gaps are marked: when a sampled stream (``gap_topics``, by default the driver's sample
topics) resumes after a silence in its stamps longer than ``gap_threshold_s`` (a network
outage between two hosts, a stalled driver), the recorder publishes a WARN on /diagnostics
(``recorder: gaps``, stamped with the resuming sample) that names the topic, the last stamp
before and the first after; recording /diagnostics, the mark is in the bag at that place.
"""

from __future__ import annotations

import importlib
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.qos import QoSDurabilityPolicy, QoSHistoryPolicy, QoSProfile, QoSReliabilityPolicy
from rclpy.time import Time
from rosbags.interfaces import Qos

from tentacle_model import topics
from tentacle_model.topics import BENCH_TOPICS, KNOWN_TOPICS, TENTACLE_AXES
from tentacle_ros import node_support as ns

from .gaps import GAP_STATUS_NAME, Gap, GapDetector, header_stamp_ns
from .store import BagError, rosbags_qos
from .writer import FLUSH_PERIOD_S, BagWriter, finish_bag

REFERENCE_TOPICS = {topics.BENCH_STRAIN_REFERENCE,
                    *(topics.axis_reference_topic(a) for a in TENTACLE_AXES)}
RECORDER_SENSOR_QOS = QoSProfile(depth=500, reliability=QoSReliabilityPolicy.BEST_EFFORT,
                                 history=QoSHistoryPolicy.KEEP_LAST)
# The publishers keep one reference/command; the recorder keeps a queue of them, so that
# a burst it takes late is still recorded whole (compatible: depth is the reader's own).
# Volatile, so that a reference from any reliable publisher is recorded (a transient-local
# subscription hears no volatile one); the bag still offers it transient-local on replay.
RECORDER_REFERENCE_QOS = QoSProfile(depth=200, reliability=QoSReliabilityPolicy.RELIABLE,
                                    history=QoSHistoryPolicy.KEEP_LAST,
                                    durability=QoSDurabilityPolicy.VOLATILE)
RECORDER_COMMAND_QOS = QoSProfile(depth=200, reliability=QoSReliabilityPolicy.RELIABLE,
                                  history=QoSHistoryPolicy.KEEP_LAST)
COMMAND_TOPICS = {topics.DUTY_CYCLE, topics.BENCH_LOAD_TORQUE, topics.BENCH_LOAD_FORCE}
# The stack's latched description of a run: said once at its start, maybe before this
# subscription matched, so taken transient local (its one publisher, the reference generator,
# offers that).
RECORDER_LATCHED_QOS = QoSProfile(depth=10, reliability=QoSReliabilityPolicy.RELIABLE,
                                  history=QoSHistoryPolicy.KEEP_LAST,
                                  durability=QoSDurabilityPolicy.TRANSIENT_LOCAL)
LATCHED_TOPICS = {topics.EXPERIMENT_INFO}
DISCOVERY_PERIOD_S = 0.5  # how often the graph is looked at for the topics still to record
# Messages that arrive before the node's clock has started (sim time, no /clock yet) are held
# and logged at its first valid time, up to this many; beyond it they are counted and dropped.
EARLY_MESSAGES_MAX = 10_000


def message_class(msgtype: str):
    package, _, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def offered_qos(profile: QoSProfile) -> Qos:
    """Return an rclpy profile as the offered QoS a bag stores (rosbag2 replays with it)."""
    return rosbags_qos(reliable=profile.reliability == QoSReliabilityPolicy.RELIABLE,
                       depth=profile.depth,
                       transient_local=profile.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL)


def published_qos(topic: str) -> QoSProfile:
    """Return the profile the stack's own publishers offer on ``topic``."""
    if topic in REFERENCE_TOPICS or topic in LATCHED_TOPICS:
        return ns.REFERENCE_QOS
    if topic == topics.DUTY_CYCLE:
        return ns.DUTY_QOS
    if topic in COMMAND_TOPICS:
        return ns.COMMAND_QOS
    if topic == topics.DIAGNOSTICS:
        return QoSProfile(depth=10)
    return ns.SENSOR_QOS


def bag_name(now: float | None = None) -> str:
    """Return a new bag's default name, timestamped as ``ros2 bag record`` names them."""
    return time.strftime("tentacle_%Y_%m_%d-%H_%M_%S", time.localtime(now))


class Recorder(Node):
    def __init__(self) -> None:
        super().__init__("recorder")
        output = ns.declare(self, "output", "", "bag directory to create (must not exist; '' = "
                            "tentacle_<date>-<time> here, as ros2 bag record names them)",
                            read_only=True)
        wanted = ns.declare(self, "topics", list(BENCH_TOPICS),
                            "topics to record (default: the bench's); the "
                            "stack's own are those in this node's namespace, others resolve as "
                            "ROS names do; a "
                            "topic the stack does not publish is recorded once a publisher shows "
                            "its type",
                            read_only=True)
        self.all_topics = ns.declare(self, "all_topics", False,
                                     "record every topic on the graph, also those "
                                     "that appear later", read_only=True)
        gap_topics = ns.declare(self, "gap_topics", [topics.BENCH_STRAIN, topics.JOINT_STATES],
                                "sampled topics whose silences are marked on /diagnostics",
                                read_only=True)
        gap_threshold_s = ns.declare(self, "gap_threshold_s", 0.5,
                                     "a silence in a gap topic's stamps longer "
                                     "than this is a gap, s", read_only=True, low=0.001,
                                     high=3600.0)
        plan = {}
        self.pending: set[str] = set()  # recorded once a publisher shows its type
        for name in wanted:
            resolved, canonical = self.resolve(name)
            if canonical is None:
                self.pending.add(resolved)
                continue
            if canonical in REFERENCE_TOPICS:
                qos = RECORDER_REFERENCE_QOS
            elif canonical in COMMAND_TOPICS:
                qos = RECORDER_COMMAND_QOS
            elif canonical in LATCHED_TOPICS:
                qos = RECORDER_LATCHED_QOS
            elif canonical == topics.DIAGNOSTICS:
                qos = 10
            else:  # a deep queue: faster than real time, samples arrive in bursts
                qos = RECORDER_SENSOR_QOS
            plan[resolved] = (KNOWN_TOPICS[canonical], qos, offered_qos(published_qos(canonical)))
        self.watch_gaps = {self.resolve(name)[0] for name in gap_topics}
        self.writer = self._open_bag(output,
                                     {t: (mt, stored) for t, (mt, _, stored) in plan.items()})
        self.gaps = GapDetector(gap_threshold_s)
        self.early: list[tuple[str, bool, bytes]] = []  # received before the clock started
        self.early_dropped = 0
        self.failed: OSError | None = None  # a write that failed ends the recording
        self.unwritten = 0
        self.unrecordable: set[str] = set()
        self.pub_diagnostics = self.create_publisher(DiagnosticArray,
                                                     topics.local(topics.DIAGNOSTICS), 10)
        for topic, (msgtype, qos, _) in plan.items():
            callback = self._writer_for(topic, watch_gaps=topic in self.watch_gaps)
            self.create_subscription(message_class(msgtype), topic, callback, qos, raw=True)
        # Quiet topics too reach the disk (the writer flushes by log time as messages come).
        ns.steady_timer(self, FLUSH_PERIOD_S, self.flush)
        self._discovery = ns.steady_timer(self, DISCOVERY_PERIOD_S, self.discover) \
            if self.pending or self.all_topics else None
        self.get_logger().info(f"recording {len(plan)} topics to {self.final_path}"
                               + (f" (waiting for {', '.join(sorted(self.pending))})"
                                  if self.pending else "")
                               + (" and every other topic that appears" if self.all_topics
                                  else ""))

    def _open_bag(self, output: str, declared: dict) -> BagWriter:
        """
        Open the bag's writer under ``<name>.partial``.

        The bag's writer under ``<name>.partial``. An explicit ``output`` that exists is
        refused; the default timestamped name takes the first free ``_2``, ``_3``, ... suffix, so
        recorders started in the same second each get a bag of their own (the check and the
        creation race: the creation decides).
        """
        base = output or bag_name()
        if not Path(base).parent.is_dir():
            raise ValueError(f"recorder: {Path(base).parent}: no such folder for the bag")
        names = [base] if output else [base] + [f"{base}_{k}" for k in range(2, 100)]
        for name in names:
            final = Path(name)
            partial = final.with_name(final.name + ".partial")
            if final.exists() or partial.exists():
                continue
            try:
                writer = BagWriter(partial, declared)
            except BagError:
                continue
            self.final_path = final
            return writer
        raise ValueError(f"recorder: {base} already exists (or another recorder is writing it); a "
                         "bag is "
                         "never overwritten")

    def resolve(self, name: str) -> tuple[str, str | None]:
        """
        Resolve ``name`` as this node does, with its docs/architecture.md name if it has one.

        ``name`` as this node resolves it, and its docs/architecture.md name if it is one of the
        stack's topics (with or without the leading slash: the bench's in this node's
        namespace).
        """
        canonical = "/" + name.lstrip("/")
        if canonical in KNOWN_TOPICS:
            return self.resolve_topic_name(topics.local(canonical)), canonical
        return self.resolve_topic_name(name), None

    def discover(self) -> None:
        """
        Subscribe to newly published topics with a QoS every publisher matches.

        Subscribe to the pending (or, with all_topics, every new) topic whose type a publisher
        shows, with a QoS every publisher matches, and store their offered profiles.
        """
        for topic, types in self.get_topic_names_and_types():
            if topic in self.writer.connections or topic in self.unrecordable:
                continue
            if topic not in self.pending and not self.all_topics:
                continue
            publishers = self.get_publishers_info_by_topic(topic)
            if not publishers or len(types) != 1:
                continue
            msgtype = types[0]
            offered = [p.qos_profile
                       # discovery conveys no depth: stored as 0, as rosbag2 does
                       for p in publishers]
            try:
                self.writer.add_topic(topic, msgtype, [offered_qos(q) for q in offered])
                message = message_class(msgtype)
            except (BagError, ImportError, AttributeError, ValueError) as error:
                self.unrecordable.add(topic)
                self.get_logger().warning(f"not recording {topic}: {error}")
                continue
            # The strictest QoS every publisher matches, as rosbag2 adapts it: reliable only if all
            # offer it, transient local only if all do (a latched topic's history is then recorded
            # even though it was published before this subscription matched).
            best_effort = any(q.reliability != QoSReliabilityPolicy.RELIABLE for q in offered)
            latched = all(q.durability == QoSDurabilityPolicy.TRANSIENT_LOCAL for q in offered)
            qos = QoSProfile(depth=100, history=QoSHistoryPolicy.KEEP_LAST,
                             reliability=QoSReliabilityPolicy.BEST_EFFORT if best_effort
                             else QoSReliabilityPolicy.RELIABLE,
                             durability=QoSDurabilityPolicy.TRANSIENT_LOCAL if latched
                             else QoSDurabilityPolicy.VOLATILE)
            self.create_subscription(message, topic,
                                     self._writer_for(topic, topic in self.watch_gaps), qos,
                                     raw=True)
            self.pending.discard(topic)
            self.get_logger().info(f"recording {topic} ({msgtype}) as well")
        if not self.pending and not self.all_topics and self._discovery is not None:
            self._discovery.cancel()  # every named topic found: nothing left to look for

    def _writer_for(self, topic: str, watch_gaps: bool):
        def write(data: bytes) -> None:
            now_ns = self.get_clock().now().nanoseconds
            if now_ns == 0:  # sim time before the first /clock: held, not logged at 1970
                if len(self.early) < EARLY_MESSAGES_MAX:
                    self.early.append((topic, watch_gaps, data))
                else:
                    self.early_dropped += 1
                return
            if self.early:
                early, self.early = self.early, []
                for item in early:
                    self._record(*item, now_ns)
            self._record(topic, watch_gaps, data, now_ns)
        return write

    def _record(self, topic: str, watch_gaps: bool, data: bytes, log_time_ns: int) -> None:
        if self.failed is not None:
            self.unwritten += 1
            return
        try:
            self.writer.write(topic, log_time_ns, data)
        except OSError as error:  # disk full, a file-size limit, the disk gone
            self.stop_recording(error)
            return
        if watch_gaps:
            stamp_ns = header_stamp_ns(data)
            gap = self.gaps.observe(topic, stamp_ns)
            if gap is not None:
                self.mark_gap(gap, stamp_ns)

    def mark_gap(self, gap: Gap, resumed_ns: int) -> None:
        message = (f"no {gap.topic} for {gap.length_s:.3f} s (stamps {gap.last_s:.3f} .. "
                   f"{gap.resumed_s:.3f} s)")
        self.get_logger().warning(f"gap: {message}")
        stamp = Time(nanoseconds=resumed_ns).to_msg()
        self.pub_diagnostics.publish(ns.diagnostic_array(
            stamp, GAP_STATUS_NAME, DiagnosticStatus.WARN, message,
            {"topic": gap.topic, "last_stamp_s": f"{gap.last_s:.6f}",
             "resumed_stamp_s": f"{gap.resumed_s:.6f}",
             "gap_s": f"{gap.length_s:.6f}", "gaps": len(self.gaps.gaps)}))

    def flush(self) -> None:
        if self.failed is None:
            try:
                self.writer.flush()
            except OSError as error:
                self.stop_recording(error)

    def stop_recording(self, error: OSError) -> None:
        """Stop after a failed write: keep what is on disk and say so as an ERROR."""
        self.failed = error
        message = (f"recording stopped: {error.strerror or error}; what reached the disk is in "
                   f"{self.writer.path} (./tentacle bag recover {self.writer.path})")
        self.get_logger().error(message)
        ns.publish_diagnostics(self, self.pub_diagnostics, "recorder", DiagnosticStatus.ERROR,
                               message,
                               {"errno": error.errno, "partial": str(self.writer.path)})

    def close(self) -> None:
        """
        Finalise the bag and move it into place (called on shutdown).

        Finalise the bag and move it into place (called on shutdown); after a failed write the
        partial recording stays where it is, for ``bag recover``.
        """
        if self.failed is not None:
            self.get_logger().error(f"bag not finished ({self.unwritten} message(s) not written): "
                                    f"./tentacle bag recover {self.writer.path}")
            return
        self.writer.close()
        finish_bag(self.writer.path, self.final_path)
        counts = ", ".join(f"{t} {n}" for t, n in self.writer.counts.items())
        # the clock never started, or too many before it
        unlogged = len(self.early) + self.early_dropped
        dropped = f"; {unlogged} message(s) before the clock started, not recorded" if unlogged \
            else ""
        self.get_logger().info(f"bag closed: {self.final_path} ({counts}; {len(self.gaps.gaps)} "
                               f"gap(s){dropped})")


def main(args: list[str] | None = None) -> int:
    # Faster than real time the recorder takes thousands of messages a second: the events
    # executor halves its CPU per message, which keeps its log times close to the stamps.
    return ns.spin_node(Recorder, "recorder", args, events_executor=True)


if __name__ == "__main__":
    raise SystemExit(main())
