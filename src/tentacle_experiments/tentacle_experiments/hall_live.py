"""
The Hall calibration, live and from a bag (thesis §4.2.2, fig. 4.4).

The thesis sets each axis to a few known angles by hand and reads its Hall sensor there.
``calibrate-hall --live`` does that with the driver running: it asks the operator to set an axis
to an angle and hold it, averages that axis's filtered Hall output (/tentacle/hall_voltage, the
firmware's 500-sample running average) over a stated time of sample stamps, refuses a reading
whose average still drifts (the section is still moving, or the filter still fills), and asks
again. Each hold it takes goes out on /tentacle/hall_calibration/hold and, with ``--record``,
into a bag with every Hall message of the session, so ``calibrate-hall --bag`` fits the same
points again (another degree, another stillness limit) without touching the tentacle.
"""

from __future__ import annotations

import json
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from tentacle_bag import BagWriter, finish_bag, read_bag, rosbags_qos
from tentacle_model import topics
from tentacle_model.hall import JOINT_NAMES

Points = dict[str, tuple[np.ndarray, np.ndarray]]  # axis -> (volts, angles rad)
NO_SAMPLES_S = 5.0  # wall time without a Hall message before the driver is called missing


class HallCalibrationError(ValueError):
    """A calibration that cannot go on: no samples, no operator, a bag without holds."""


@dataclass(frozen=True)
class Hold:
    """One calibration point: ``axis`` held at ``angle_deg`` from ``start_ns`` to ``end_ns``."""

    axis: str
    angle_deg: float
    start_ns: int
    end_ns: int


@dataclass(frozen=True)
class Reading:
    """An axis's mean Hall output over a hold, its drift over the window, and the sample count."""

    volts: float
    drift_v: float
    samples: int


def reading(stamps_ns: np.ndarray, volts: np.ndarray, hold: Hold) -> Reading:
    """
    Average ``hold.axis`` over the hold's window; the drift is the fitted line's rise over it.

    ``volts`` is (samples, six axes in JOINT_NAMES order), ``stamps_ns`` the samples' stamps.
    """
    inside = (stamps_ns >= hold.start_ns) & (stamps_ns <= hold.end_ns)
    column = volts[inside, JOINT_NAMES.index(hold.axis)]
    if column.size < 3:
        raise HallCalibrationError(f"{hold.axis} at {hold.angle_deg:g} deg: {column.size} "
                                   "Hall sample(s) in the hold")
    t_s = (stamps_ns[inside] - hold.start_ns) * 1e-9
    slope = np.polyfit(t_s, column, 1)[0] if np.ptp(t_s) > 0.0 else 0.0
    return Reading(float(np.mean(column)), float(abs(slope) * np.ptp(t_s)), int(column.size))


def points_of(holds: list[Hold], readings: list[Reading]) -> Points:
    points: Points = {}
    for hold, read in zip(holds, readings):
        volts, angles = points.get(hold.axis, (np.empty(0), np.empty(0)))
        points[hold.axis] = (np.append(volts, read.volts),
                             np.append(angles, np.radians(hold.angle_deg)))
    return points


def hall_columns(messages) -> tuple[np.ndarray, np.ndarray]:
    """Return the stamps (ns) and the (samples, 6) volts of HallVoltages messages."""
    stamps = np.array([m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
                       for m in messages], dtype=np.int64)
    volts = np.array([[float(v) for v in m.voltage] for m in messages], float).reshape(-1, 6)
    if messages and list(messages[0].axis) != list(JOINT_NAMES):
        raise HallCalibrationError(f"the Hall messages name axes {list(messages[0].axis)}, not "
                                   f"{list(JOINT_NAMES)}")
    return stamps, volts


def points_from_bag(path: str | Path, still_v: float) -> tuple[Points, list[str]]:
    """
    Fit points from a bag of a live calibration (its holds and Hall messages).

    Every hold is read again and judged against ``still_v``; a moving one is left out and said
    so in the returned lines.
    """
    series = read_bag(path, [topics.TENTACLE_HALL_VOLTAGE, topics.TENTACLE_HALL_HOLD],
                      required=[topics.TENTACLE_HALL_VOLTAGE, topics.TENTACLE_HALL_HOLD])
    stamps, volts = hall_columns(list(series[topics.TENTACLE_HALL_VOLTAGE].messages))
    holds = []
    for message in series[topics.TENTACLE_HALL_HOLD].messages:
        try:
            holds.append(Hold(**json.loads(message.data)))
        except (TypeError, ValueError) as error:
            raise HallCalibrationError(f"{path}: a hold that is not a calibration hold "
                                       f"({error}): {message.data[:80]!r}") from None
    kept, readings, lines = [], [], []
    for hold in holds:
        read = reading(stamps, volts, hold)
        if read.drift_v > still_v:
            lines.append(f"{hold.axis} at {hold.angle_deg:g} deg left out: drifts "
                         f"{read.drift_v * 1e3:.2f} mV over its hold (limit {still_v * 1e3:g})")
            continue
        kept.append(hold)
        readings.append(read)
    return points_of(kept, readings), lines


class HallListener:
    """The live session's rclpy node: the Hall messages (kept, and recorded) and the holds."""

    def __init__(self, record: Path | None):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from std_msgs.msg import String
        from tentacle_msgs.msg import HallVoltages

        from tentacle_ros import node_support as ns

        from rclpy.serialization import serialize_message

        self._rclpy = rclpy
        self._string = String
        self._serialize = serialize_message
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = rclpy.create_node("calibrate_hall", context=self.context)
        self._lock = threading.Lock()
        self.messages: list = []
        self.last_stamp_ns = -1  # the newest Hall message's stamp
        self.last_wall_s = time.monotonic()
        self.node.create_subscription(HallVoltages, topics.TENTACLE_HALL_VOLTAGE, self._on_hall,
                                      ns.SENSOR_QOS)
        self.pub_hold = self.node.create_publisher(String, topics.TENTACLE_HALL_HOLD,
                                                   ns.REFERENCE_QOS)
        self.record = record
        self.writer = None
        if record is not None:
            self.partial = record.with_name(record.name + ".partial")
            self.writer = BagWriter(self.partial, {
                topics.TENTACLE_HALL_VOLTAGE: (topics.KNOWN_TOPICS[topics.TENTACLE_HALL_VOLTAGE],
                                               rosbags_qos(reliable=False, depth=5)),
                topics.TENTACLE_HALL_HOLD: (topics.KNOWN_TOPICS[topics.TENTACLE_HALL_HOLD],
                                            rosbags_qos(reliable=True, depth=1,
                                                        transient_local=True))})
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self._thread = threading.Thread(target=self._spin, daemon=True)
        self._thread.start()

    def _spin(self) -> None:
        while self._rclpy.ok(context=self.context):
            try:
                self.executor.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 - the context went down under the executor
                return

    def _write(self, topic: str, stamp_ns: int, message) -> None:
        if self.writer is not None:
            self.writer.write(topic, stamp_ns, self._serialize(message))

    def _on_hall(self, message) -> None:
        stamp_ns = message.header.stamp.sec * 1_000_000_000 + message.header.stamp.nanosec
        with self._lock:
            self.messages.append(message)
            self.last_stamp_ns = stamp_ns
            self.last_wall_s = time.monotonic()
            self._write(topics.TENTACLE_HALL_VOLTAGE, stamp_ns, message)

    def columns(self) -> tuple[np.ndarray, np.ndarray]:
        with self._lock:
            return hall_columns(list(self.messages))

    def wait_until(self, stamp_ns: int) -> None:
        """Wait for a Hall message stamped at or after ``stamp_ns``; refuse a silent driver."""
        while True:
            if self.last_stamp_ns >= stamp_ns:
                return
            if time.monotonic() - self.last_wall_s > NO_SAMPLES_S:
                raise HallCalibrationError(
                    f"no {topics.TENTACLE_HALL_VOLTAGE} for {NO_SAMPLES_S:g} s: is the tentacle's "
                    "driver running (mock_driver or serial_driver, profile tentacle)?")
            time.sleep(0.02)

    def publish_hold(self, hold: Hold) -> None:
        message = self._string(data=json.dumps(asdict(hold)))
        self.pub_hold.publish(message)
        with self._lock:
            self._write(topics.TENTACLE_HALL_HOLD, hold.end_ns, message)

    def close(self, finished: bool) -> Path | None:
        """Stop; a finished session's bag takes its name, an unfinished one stays ``.partial``."""
        self._rclpy.try_shutdown(context=self.context)
        self._thread.join(2.0)
        self.node.destroy_node()
        if self.writer is None:
            return None
        self.writer.close()
        return finish_bag(self.partial, self.record) if finished else self.partial


def run_live(angles_deg: list[float], axes: list[str], average_s: float, still_v: float,
             record: Path | None, ask: Callable[[str], str],
             say: Callable[[str], None] = lambda line: print(line, file=sys.stderr)) -> Points:
    """
    Walk the operator through every axis and angle; return the points taken.

    ``ask(prompt)`` returns the operator's answer ('' = Enter: it is held still; 'q' quits);
    EOF (an exhausted script) ends the session as a quit.
    """
    listener = HallListener(record)
    holds: list[Hold] = []
    readings: list[Reading] = []
    finished = False
    try:
        listener.wait_until(0)
        for axis in axes:
            for angle in angles_deg:
                while True:
                    try:
                        answer = ask(f"set {axis} to {angle:+g} deg and hold it still, then "
                                     "Enter (q to quit): ")
                    except EOFError:
                        answer = "q"
                    if answer.strip().lower() == "q":
                        raise HallCalibrationError(
                            f"stopped by the operator after {len(holds)} point(s); nothing "
                            "written")
                    start_ns = max(listener.last_stamp_ns, 0)
                    hold = Hold(axis, float(angle), start_ns, start_ns + int(average_s * 1e9))
                    listener.wait_until(hold.end_ns)
                    stamps, volts = listener.columns()
                    read = reading(stamps, volts, hold)
                    if read.drift_v > still_v:
                        say(f"{axis} at {angle:+g} deg: still moving ({read.drift_v * 1e3:.2f} "
                            f"mV over {average_s:g} s, limit {still_v * 1e3:g} mV): hold it "
                            "still and press Enter again")
                        continue
                    say(f"{axis} at {angle:+g} deg: {read.volts:.4f} V ({read.samples} "
                        f"samples, drift {read.drift_v * 1e3:.2f} mV)")
                    listener.publish_hold(hold)
                    holds.append(hold)
                    readings.append(read)
                    break
        finished = True
    finally:
        kept = listener.close(finished)
        if kept is not None:
            say(f"the session's Hall messages and holds: {kept}"
                + ("" if finished else " (unfinished)"))
    return points_of(holds, readings)
