# Copyright 2026 The quad_ros authors
#
# Licensed under the Apache License, Version 2.0 (the "License");
# you may not use this file except in compliance with the License.
# You may obtain a copy of the License at
#
#     http://www.apache.org/licenses/LICENSE-2.0
#
# Unless required by applicable law or agreed to in writing, software
# distributed under the License is distributed on an "AS IS" BASIS,
# WITHOUT WARRANTIES OR CONDITIONS OF ANY KIND, either express or implied.
# See the License for the specific language governing permissions and
# limitations under the License.

"""One graph per ROS domain: a run claims its domain for as long as it lives.

Two bringups on one domain would mix: both plants publish ``/clock`` and the
vehicle's topics, and each recorder would record the other's messages. A run
therefore holds a claim on its ``ROS_DOMAIN_ID``: a listening Unix socket in
the abstract namespace, named after the domain. The kernel releases it when
the process ends, whatever ends it (SIGKILL included), so a dead run never
blocks the next one, and no file is left behind. The abstract namespace
belongs to the network namespace, as DDS's localhost discovery does: graphs
in two network namespaces ("hosts") never see each other's claim.

Nodes started by hand hold no claim. A plant started by hand looks for one
(:func:`graph_on_domain`) and refuses to start where a graph runs: it would be a
second sim clock there. The node processes a bringup starts are told apart by
:data:`BRINGUP_VARIABLE`. :func:`foreign_plants` finds plants started before
a run, and graphs on other hosts, through the ROS graph once discovery has
seen them.
"""

from __future__ import annotations

import os
import socket
import struct
from typing import Any


#: Set by a bringup in the environment of the node processes it starts: its
#: process id, the parent of each (the holder of the domain's claim).
BRINGUP_VARIABLE = "QUAD_ROS_BRINGUP_PID"

#: Wall seconds a look for the claim's holder may take: the claim's socket
#: never accepts, so its backlog may be full, and then there is no answer.
HOLDER_TIMEOUT_S = 0.2


class DomainBusy(RuntimeError):
    """Another quad_ros graph runs on this ROS domain."""

    #: The process holding the domain's claim, when known.
    holder: int | None = None


def domain_id() -> int:
    """The ROS domain of this process (``ROS_DOMAIN_ID``, 0 when unset or empty)."""
    value = os.environ.get("ROS_DOMAIN_ID", "").strip()
    return int(value) if value.isdigit() else 0


class DomainClaim:
    """Hold ROS domain ``domain`` for this process until :meth:`release`.

    Raises :class:`DomainBusy`, naming the process that holds it, when another
    run holds it already.
    """

    def __init__(self, domain: int | None = None) -> None:
        self.domain = domain_id() if domain is None else domain
        self._address = f"\0quad_ros/ros_domain/{self.domain}"
        self._socket = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        try:
            self._socket.bind(self._address)
        except OSError as error:
            self._socket.close()
            holder = self._holder()
            by = f" (process {holder})" if holder else ""
            busy = DomainBusy(
                f"another quad_ros graph{by} runs on ROS domain {self.domain}: their topics "
                f"and /clock would mix; run on another domain, for instance "
                f"ROS_DOMAIN_ID={(self.domain + 1) % 233} quad-ros run ...")
            busy.holder = holder
            raise busy from error
        self._socket.listen(1)

    def _holder(self) -> int | None:
        """The process id of the claim's holder, from the kernel (``SO_PEERCRED``)."""
        probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        probe.settimeout(HOLDER_TIMEOUT_S)
        try:
            probe.connect(self._address)
            credentials = probe.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED,
                                           struct.calcsize("3i"))
            return struct.unpack("3i", credentials)[0]
        except OSError:
            return None
        finally:
            probe.close()

    def release(self) -> None:
        """Give the domain back (also done by the kernel when the process ends)."""
        self._socket.close()

    def __enter__(self) -> "DomainClaim":
        return self

    def __exit__(self, *exc: Any) -> None:
        self.release()


def foreign_plants(node: Any, namespaces: list[str], own: int = 1) -> list[str]:
    """Plants of other graphs in these namespaces that ``node`` has discovered:
    more than ``own`` node named ``plant`` in a namespace."""
    seen: dict[str, int] = {}
    for name, namespace in node.get_node_names_and_namespaces():
        if name == "plant" and namespace in namespaces:
            seen[namespace] = seen.get(namespace, 0) + 1
    return [f"{namespace}/plant" for namespace, count in seen.items() if count > own]


def graph_on_domain(domain: int | None = None) -> str | None:
    """Why a plant started by hand must not start: a quad_ros graph runs on its ROS
    domain (it holds the claim), and this process is none of that graph's own
    node processes. ``None`` when the domain is free, or ours."""
    if os.environ.get(BRINGUP_VARIABLE) == str(os.getppid()):
        return None  # started by the run that holds the claim
    try:
        DomainClaim(domain).release()
    except DomainBusy as busy:
        by = f" (process {busy.holder})" if busy.holder else ""
        return (f"a quad_ros graph{by} runs on ROS domain "
                f"{domain_id() if domain is None else domain}: a second plant would mix "
                f"its /clock and topics with that run's; stop it, or start this node on "
                f"another domain (ROS_DOMAIN_ID)")
    return None
