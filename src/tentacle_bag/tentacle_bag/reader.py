"""
Reading bags back: a rosbag2 directory or a bare .mcap, every topic as a ``Series``.

Bags are rosbag2 directories (metadata.yaml + one .mcap) written with rosbags, so that
``ros2 bag``, Foxglove and rosbags all read them; a bare .mcap recorded elsewhere reads too.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import json
import math

import numpy as np
from rosbags.highlevel import AnyReader
from rosbags.typesys.store import Typestore

from tentacle_model.topics import EXPERIMENT_INFO, KNOWN_TOPICS

from .cdr import FixedLayout, field_value
from .store import BagError, typestore


class LazyMessages(Sequence):
    """
    A topic's messages, deserialised on first use.

    A topic's messages, deserialised by rosbags on first use (a fixed layout's columns
    usually make that unnecessary).
    """

    def __init__(self, payloads: list[bytes], deserialize: Callable[[bytes], object]):
        self._payloads = payloads
        self._deserialize = deserialize
        self._messages: list | None = None

    def _all(self) -> list:
        if self._messages is None:
            self._messages = [self._deserialize(p) for p in self._payloads]
        return self._messages

    def __len__(self) -> int:
        return len(self._payloads)

    def __getitem__(self, index):
        if self._messages is None and isinstance(index, int):
            return self._deserialize(self._payloads[index])
        return self._all()[index]

    def __iter__(self):
        return iter(self._all())


@dataclass
class Series:
    """
    One topic's messages, stamps and numeric columns.

    One topic's messages: log times (s), header stamps (s, NaN without header), the time of
    each (its stamp, else its log time) in integer ns, messages, and, for a topic of one fixed
    layout, its numbers as columns by field path.
    """

    log_time_s: np.ndarray
    stamp_s: np.ndarray
    time_ns: np.ndarray  # header stamps, else log times, as int64 ns: what time_s rounds
    messages: Sequence
    columns: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def time_s(self) -> np.ndarray:
        """Header stamps where the type has them, else log times."""
        return np.where(np.isfinite(self.stamp_s), self.stamp_s, self.log_time_s)

    def time_since_s(self, origin_ns: int) -> np.ndarray:
        """
        Return ``time_s`` as seconds after ``origin_ns``, from the integer nanoseconds.

        Seconds since the epoch in float64 are rounded to 2.4e-7 s, differently for every start
        time, so the numerics on them (interpolation weights, steps) came out different for the
        same recording made on another day; after its own origin a recording gives the same numbers
        whenever it was made.
        """
        return (self.time_ns - origin_ns) * 1e-9

    def values(self, path: str) -> np.ndarray:
        """Field ``path`` (``strain``, ``header.stamp.sec``, ``duty``) of every message."""
        if path in self.columns:
            return self.columns[path]
        return np.array([field_value(m, path) for m in self.messages])


def first_duty(series: Series, empty: float) -> np.ndarray:
    """Channel 0's duty in every message of a DutyCycle series; ``empty`` where one has none."""
    if "duty" in series.columns:
        duty = series.columns["duty"]
        return duty[:, 0].astype(float) if duty.shape[1] else np.full(len(duty), empty)
    return np.array([m.duty[0] if len(m.duty) else empty for m in series.messages], dtype=float)


def bag_timeline(path: str | Path) -> tuple[float, float]:
    """Return a bag's start (s since the epoch) and duration (s), first to last log time."""
    try:
        with AnyReader([Path(path)], default_typestore=typestore()) as reader:
            return reader.start_time * 1e-9, (reader.end_time - reader.start_time) * 1e-9
    except Exception as error:
        raise BagError(f"{path}: not a readable rosbag2/MCAP bag ({error})") from None


# a bag that starts before this was logged on a clock that had not started
YEAR_2020_S = 1_577_836_800.0


def timeline_check(path: str | Path, expected_s: float | None, tolerance: float = 0.01) -> dict:
    """
    Check a bag's timeline against its experiment's span ``expected_s``.

    A bag's timeline against its experiment's span ``expected_s`` (None: only the start is
    checked): ``problem`` says what is wrong, a start before 2020 (logged on a clock that had
    not started) or a duration more than ``tolerance`` off, or is None.
    """
    start_s, duration_s = bag_timeline(path)
    problem = None
    if start_s < YEAR_2020_S:
        problem = (f"{path}: starts at {start_s:.1f} s since the epoch (a clock that had not "
                   "started)")
    elif expected_s is not None and abs(duration_s - expected_s) > tolerance * expected_s:
        problem = (f"{path}: lasts {duration_s:.2f} s against the experiment's {expected_s:.2f} s "
                   f"({100 * (duration_s / expected_s - 1):+.1f} %)")
    return {"bag": str(path), "start_s": round(start_s, 3), "duration_s": round(duration_s, 3),
            "expected_s": expected_s, "problem": problem}


def bag_namespace(topics: Iterable[str]) -> str:
    """
    Return the namespace a bag's stack topics were recorded in ('' for none).

    The namespace a bag's stack topics were recorded in ('' for none): the prefix before every
    docs/architecture.md name in it. A bag of two benches (two namespaces) is refused.
    """
    found = set()
    for topic in topics:
        for known in KNOWN_TOPICS:
            if topic == known:
                found.add("")
            elif topic.endswith(known) and topic[:-len(known)].startswith("/"):
                found.add(topic[:-len(known)])
    if len(found) > 1:
        raise BagError(f"the bag holds the stack's topics in {len(found)} namespaces "
                       f"({', '.join(repr(n or '/') for n in sorted(found))}): read one with "
                       "namespace=")
    return found.pop() if found else ""


def bag_topics(path: str | Path) -> set[str]:
    """Return the topics a bag holds, by their docs/architecture.md names (``read_bag``'s keys)."""
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    try:
        with AnyReader([path], default_typestore=typestore()) as reader:
            names = [c.topic for c in reader.connections]
    except Exception as error:
        raise BagError(f"{path}: not a readable rosbag2/MCAP bag ({error})") from None
    try:
        namespace = bag_namespace(names).rstrip("/")
    except BagError as error:
        raise BagError(f"{path}: {error}") from None
    return {_without_namespace(name, namespace) for name in names}


def _without_namespace(topic: str, namespace: str) -> str:
    return topic[len(namespace):] if namespace and topic.startswith(namespace + "/") else topic


def read_bag(path: str | Path, topics: list[str] | None = None, *, required: list[str] = (),
             namespace: str | None = None) -> dict[str, Series]:
    """
    Read a bag directory or a bare .mcap; every topic in ``required`` must be present.

    Topics are keyed by their docs/architecture.md names: a bench recorded in a namespace
    (/lab1/bench/strain) reads as one without (/bench/strain). ``namespace`` picks one when the
    bag holds several; by default the bag's only one (``bag_namespace``).
    """
    path = Path(path)
    if not path.exists():
        raise BagError(f"{path}: no such bag")
    store = typestore()
    try:
        reader = AnyReader([path], default_typestore=store)
        reader.open()
    except Exception as error:
        raise BagError(f"{path}: not a readable rosbag2/MCAP bag ({error})") from None
    try:
        if namespace is None:
            try:
                namespace = bag_namespace(c.topic for c in reader.connections)
            except BagError as error:
                raise BagError(f"{path}: {error}") from None
        namespace = namespace.rstrip("/")

        def key(topic: str) -> str:
            return _without_namespace(topic, namespace)

        available = {key(c.topic) for c in reader.connections}
        missing = [t for t in required if t not in available]
        if missing:
            raise BagError(f"{path}: missing topic(s) {', '.join(missing)} (has "
                           f"{', '.join(sorted(available))})")
        wanted = [c for c in reader.connections if topics is None or key(c.topic) in topics]
        raw: dict[str, tuple[str, list, list]] = {}
        try:
            for connection, timestamp, data in reader.messages(connections=wanted):
                msgtype, logs, payloads = raw.setdefault(key(connection.topic),
                                                         (connection.msgtype, [], []))
                logs.append(timestamp)
                payloads.append(bytes(data))
        # rosbags' ReaderError, or a struct/overflow error on a damaged length
        except Exception as error:
            last = f" after {sum(len(v[1]) for v in raw.values())} message(s)"
            raise BagError(f"{path}: damaged{last} ({type(error).__name__}: {error}); "
                           "`tentacle bag recover` keeps the chunks that hold") from None
        for connection in wanted:  # a damaged index can hide whole chunks from the reader
            read = len(raw.get(key(connection.topic), ("", [], []))[1])
            if connection.msgcount and read != connection.msgcount:
                raise BagError(f"{path}: damaged: topic {connection.topic} lists "
                               f"{connection.msgcount} message(s) "
                               f"and {read} read; `tentacle bag recover` keeps the chunks that "
                               "hold")
    finally:
        reader.close()
    return {topic: _series(path, topic, store, msgtype, np.array(logs, dtype=np.int64), payloads)
            for topic, (msgtype, logs, payloads) in raw.items()}


def _series(path: Path, topic: str, store: Typestore, msgtype: str, log_time_ns: np.ndarray,
            payloads: list[bytes]) -> Series:
    """
    Read one topic's Series, as columns where the messages share a fixed layout.

    One topic's Series: numpy columns where the messages share a fixed layout (every stamp
    from them), else every message deserialised now, so a bad one is named at once.
    """

    def deserialize(data: bytes) -> object:
        try:
            return store.deserialize_cdr(data, msgtype)
        except Exception as error:
            raise BagError(f"{path}: topic {topic}: a message does not decode ({error})") from None

    try:
        columns = FixedLayout(store, msgtype, payloads[0]).decode(payloads)
    # any reason for no fixed layout (a first message that does not decode, too): rosbags reads it
    except Exception:
        columns = None
    if columns is not None:
        messages: Sequence = LazyMessages(payloads, deserialize)
    else:
        messages = [deserialize(p) for p in payloads]
        columns = {}
    if "header.stamp.sec" in columns:
        sec, nanosec = (columns["header.stamp.sec"].astype(np.int64),
                        columns["header.stamp.nanosec"].astype(np.int64))
        stamped = np.ones(sec.size, dtype=bool)
    else:
        headers = [(m.header.stamp.sec,
                    m.header.stamp.nanosec) if hasattr(m, "header") else None for m in messages]
        stamped = np.array([h is not None for h in headers], dtype=bool)
        sec, nanosec = (np.array([h[i] if h is not None else 0 for h in headers],
                                 dtype=np.int64) for i in (0, 1))
    stamp_ns = sec * 1_000_000_000 + nanosec
    stamp_s = np.where(stamped, sec + nanosec * 1e-9, np.nan)
    return Series(log_time_ns * 1e-9, stamp_s, np.where(stamped, stamp_ns, log_time_ns), messages,
                  columns)


# /experiment/info's fields that the stack reads as numbers (N, degC).
INFO_NUMBERS = ("load_n", "load", "ambient_c")


def experiment_info(series: dict[str, Series], path: str | Path) -> dict:
    """
    Return the bag's /experiment/info (its last message) as a JSON object.

    The bag's /experiment/info (its last message) as a JSON object, {} without one. A message
    that is not a JSON object, or a load or ambient that is not a finite number, is a BagError
    naming the bag and the topic: the identification would read the wrong load from it.
    """
    info = series.get(EXPERIMENT_INFO)
    if info is None or not info.messages:
        return {}
    where = f"{path}: topic {EXPERIMENT_INFO}"
    try:
        data = json.loads(info.messages[-1].data, parse_constant=lambda name: math.nan)
    except (ValueError, RecursionError) as error:
        raise BagError(f"{where}: not JSON ({error})") from None
    if not isinstance(data, dict):
        raise BagError(f"{where}: a JSON {type(data).__name__}, not an object of fields")
    for name in INFO_NUMBERS:
        value = data.get(name)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))
                                  or not math.isfinite(value)):
            raise BagError(f"{where}: field '{name}' is {value!r}, not a finite number")
    return data


def run_finished(path: str | Path) -> bool | None:
    """
    Return whether the run recorded in a bag played to its end, from its /experiment/info.

    True or False as the reference generator (or an in-process run) last said it; None for a bag
    without it (one recorded before the generator said so, or without the topic).
    """
    info = experiment_info(read_bag(path, [EXPERIMENT_INFO]), path)
    finished = info.get("finished")
    return finished if isinstance(finished, bool) else None
