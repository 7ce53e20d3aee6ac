"""
Two computers and the cable between them, on one machine: network namespaces and a veth pair.

A lab splits the graph across two hosts: the driver on a small computer beside the bench
(the Teensy's USB port), the controllers, the reference and the recorder on a workstation,
talking DDS over the lab's network. ``VirtualHosts`` stands in for that so the split can be
tested and measured here: each host is a network namespace with its own loopback and one end
of a veth pair on a private /30, plus a multicast route on it so that DDS discovery works in
either of the ways a lab configures it:

- ``static-peers``: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` and ``ROS_STATIC_PEERS`` = the
  other host's address (no multicast leaves the host; the recommended lab setting);
- ``multicast``: ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (ROS's own default: every host on the
  subnet that shares the domain id);
- ``localhost``: ``LOCALHOST`` without peers, the project's default, under which the two hosts
  must not see each other.

Creating namespaces needs root and iproute2; ``unavailable_reason()`` says what is missing.
Namespaces and the veth pair are removed on ``close()`` (deleting a namespace deletes its end
of the pair, and with it the other end).
"""

from __future__ import annotations

import itertools
import os
import shutil
import subprocess
from dataclasses import dataclass, field

DISCOVERY_MODES = ("static-peers", "multicast", "localhost")
MULTICAST_ROUTE = "224.0.0.0/4"  # DDS discovery (239.255.0.1) leaves through the veth
_counter = itertools.count()


class VirtualHostsError(RuntimeError):
    """A namespace or link could not be set up; the message has the command and its output."""


def discovery_environment(mode: str, peer_address: str) -> dict[str, str]:
    """Return the ROS discovery variables a node on one host gets, for ``mode``."""
    if mode == "static-peers":
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": peer_address}
    if mode == "multicast":
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "ROS_STATIC_PEERS": ""}
    if mode == "localhost":
        return {"ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST", "ROS_STATIC_PEERS": ""}
    raise ValueError(f"discovery mode '{mode}' is not one of {', '.join(DISCOVERY_MODES)}")


def unavailable_reason() -> str | None:
    """Why namespaces cannot be made here (None when they can)."""
    if shutil.which("ip") is None:
        return "iproute2's 'ip' is not installed (apt-get install iproute2)"
    if os.geteuid() != 0:
        return "creating network namespaces needs root"
    return None


@dataclass(frozen=True)
class Host:
    """One virtual computer: its namespace, its address on the link, its discovery variables."""

    role: str
    netns: str
    address: str
    environment: dict[str, str] = field(default_factory=dict)

    def wrap(self, command: list[str]) -> list[str]:
        """Wrap ``command`` to run inside this host (``ip netns exec``: same pid, signals)."""
        return ["ip", "netns", "exec", self.netns, *command]


def _ip(*args: str) -> None:
    result = subprocess.run(["ip", *args], capture_output=True, text=True)
    if result.returncode != 0:
        raise VirtualHostsError(f"ip {' '.join(args)}: "
                                f"{result.stderr.strip() or result.stdout.strip()}")


class VirtualHosts:
    """The ``bench`` and ``workstation`` hosts joined by one veth link; a context manager."""

    SUBNET = "10.212.0.{}/30"  # private, and only inside the two namespaces made here

    def __init__(self, discovery: str = "static-peers") -> None:
        if discovery not in DISCOVERY_MODES:
            raise ValueError(f"discovery mode '{discovery}' is not one of "
                             f"{', '.join(DISCOVERY_MODES)}")
        reason = unavailable_reason()
        if reason is not None:
            raise VirtualHostsError(f"two virtual hosts cannot be made here: {reason}")
        tag = f"{os.getpid() % 100000}{next(_counter)}"
        self.discovery = discovery
        self._links = {"bench": f"ttb{tag}",
                       "workstation": f"ttw{tag}"}  # veth names (<= 15 chars)
        addresses = {"bench": self.SUBNET.format(1), "workstation": self.SUBNET.format(2)}
        peer = {"bench": "workstation", "workstation": "bench"}
        self.hosts = {role: Host(role, f"tentacle-{role}-{tag}", addresses[role].split("/")[0],
                                 discovery_environment(discovery,
                                                       addresses[peer[role]].split("/")[0]))
                      for role in self._links}
        self._made: list[str] = []
        try:
            for host in self.hosts.values():
                _ip("netns", "add", host.netns)
                self._made.append(host.netns)
            _ip("link", "add", self._links["bench"], "type", "veth", "peer", "name",
                self._links["workstation"])
            for role, host in self.hosts.items():
                _ip("link", "set", self._links[role], "netns", host.netns)
                _ip("-n", host.netns, "addr", "add", addresses[role], "dev", self._links[role])
                _ip("-n", host.netns, "link", "set", "lo", "up")
            self.link_up()
        except Exception:
            self.close()
            raise

    @property
    def bench(self) -> Host:
        return self.hosts["bench"]

    @property
    def workstation(self) -> Host:
        return self.hosts["workstation"]

    def link_down(self) -> None:
        """Pull the cable: the bench's end of the link goes down (the other loses its carrier)."""
        _ip("-n", self.bench.netns, "link", "set", self._links["bench"], "down")

    def link_up(self) -> None:
        """Plug it back; the multicast routes, which a link going down removes, are restored."""
        for role, host in self.hosts.items():
            _ip("-n", host.netns, "link", "set", self._links[role], "up")
            _ip("-n", host.netns, "route", "replace", MULTICAST_ROUTE, "dev", self._links[role])

    def close(self) -> None:
        """Remove both namespaces (and the link with them); processes left inside are killed."""
        for netns in reversed(self._made):
            pids = subprocess.run(["ip", "netns", "pids", netns], capture_output=True,
                                  text=True).stdout.split()
            for pid in pids:
                try:
                    os.kill(int(pid), 9)
                except (ProcessLookupError, ValueError):
                    pass
            subprocess.run(["ip", "netns", "del", netns], capture_output=True)
        self._made.clear()

    def __enter__(self) -> VirtualHosts:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
