"""
Who may raise a duty: owners configured per channel, checked against the DDS graph.

A DutyCycle's ``sender`` is a string any node can copy, and rclpy does not say which publisher
sent a message. What the middleware does report is every publisher of the command topic, by
node. So a raise is trusted only while each node publishing the driver's command topic is one
of the configured owners and the sender's own node is among them: a node that copies an
owner's name, or claims a channel before its controller starts, is itself a publisher outside
the owners, and while it publishes no raise is taken from anyone (lowering still is: any node
may turn a heater down). What this cannot tell apart is a node that takes an owner's node name
as well; DDS-Security (SROS2 enclaves with access control on the command topic) closes that,
README "Safety" says how.
"""

from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.subscription import Subscription

from tentacle_model.topics import TENTACLE_AXES

ANYONE = "*"
# The owners a driver starts with: the bench's channel to whichever bench controller runs (or the
# identification programs' player), each
# tentacle channel pair (2i, 2i+1) to its axis's controller, as the shipped graphs name them.
DEFAULT_OWNERS = {"bench": ["bench_pid|bench_gs|bench_ffb|bench_controller|program_player"],
                  "tentacle": [f"{TENTACLE_AXES[channel // 2]}_controller"
                               for channel in range(2 * len(TENTACLE_AXES))]}
REFRESH_S = 0.5  # the graph is asked again this often, and at once for a sender it has not shown


def parse_owners(entries: list[str], channels: int) -> dict[int, frozenset[str]]:
    """
    Parse ``owners`` as the drivers declare it.

    ``owners`` as the drivers declare it: one entry for every channel, or one per channel, each
    a ``|``-separated list of node names (``*``: any named sender).
    """
    if len(entries) not in (1, channels):
        raise ValueError(f"owners needs 1 or {channels} entries (one per channel), got "
                         f"{len(entries)}")
    parsed = [frozenset(name.strip() for name in entry.split("|") if name.strip())
              for entry in entries]
    if any(not names for names in parsed):
        raise ValueError("an owners entry names no node ('*' lets any named sender raise that "
                         "channel)")
    if len(parsed) == 1:
        parsed *= channels
    return dict(enumerate(parsed))


class CommandPublishers:
    """
    The nodes publishing a subscription's topic, checked against ``owners``.

    The nodes publishing ``subscription``'s topic, as the DDS graph shows them, against
    ``owners``.
    """

    def __init__(self, node: Node, subscription: Subscription, owners: dict[int, frozenset[str]]):
        self.node = node
        self.subscription = subscription
        self.open = any(ANYONE in names for names in owners.values())
        self.owner_names = frozenset().union(*owners.values()) - {ANYONE}
        self.publishers: frozenset[str] = frozenset()
        self.strangers: list[str] = []
        self._asked_s = -float("inf")
        self._matched = -1

    def refresh(self) -> None:
        self._matched = self.subscription.get_publisher_count()
        infos = self.node.get_publishers_info_by_topic(self.subscription.topic_name)
        self.publishers = frozenset(info.node_name for info in infos)
        self.strangers = [] if self.open else sorted(self.publishers - self.owner_names)
        self._asked_s = time.monotonic()

    def trusted(self, sender: str) -> bool:
        """
        Tell whether a raise from ``sender`` may be taken.

        Whether a raise from ``sender`` (a node name, or its fully qualified name) may be taken.
        The graph is asked again whenever the subscription's matched publishers change (a new
        publisher matches before its first message arrives), and every REFRESH_S.
        """
        name = sender.rsplit("/", 1)[-1]
        if self.subscription.get_publisher_count() != self._matched or time.monotonic() \
                - self._asked_s > REFRESH_S:
            self.refresh()
        return name in self.publishers and not self.strangers
