"""The type store, QoS and error of every tentacle bag: Jazzy's types plus tentacle_msgs."""

from __future__ import annotations

from pathlib import Path

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

MSG_DIR_IN_SOURCE = Path(__file__).resolve().parents[2] / "tentacle_msgs" / "msg"


class BagError(ValueError):
    """A bag that cannot be read as asked; the message names the bag and the topic."""


def _msg_dir() -> Path:
    try:
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory("tentacle_msgs")) / "msg"
    except Exception:  # no ROS environment: the source tree's definitions
        return MSG_DIR_IN_SOURCE


def typestore() -> Typestore:
    """Jazzy's types plus tentacle_msgs."""
    store = get_typestore(Stores.ROS2_JAZZY)
    types = {}
    for path in sorted(_msg_dir().glob("*.msg")):
        types.update(get_types_from_msg(path.read_text(encoding="utf-8"),
                                        f"tentacle_msgs/msg/{path.stem}"))
    store.register(types)
    return store


def rosbags_qos(*, reliable: bool, depth: int, transient_local: bool = False) -> Qos:
    """Return the offered QoS a recorder stores for a topic (rosbag2 replays with it)."""
    never = QosTime(sec=2147483647, nsec=4294967295)
    return Qos(history=QosHistory.KEEP_LAST, depth=depth,
               reliability=QosReliability.RELIABLE if reliable else QosReliability.BEST_EFFORT,
               durability=QosDurability.TRANSIENT_LOCAL if transient_local
               else QosDurability.VOLATILE,
               deadline=never, lifespan=never, liveliness=QosLiveliness.AUTOMATIC,
               liveliness_lease_duration=never, avoid_ros_namespace_conventions=False)
