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

Nodes started by hand hold no claim; :func:`foreign_plants` finds those, and
graphs on other hosts, through the ROS graph once discovery has seen them.
"""

from __future__ import annotations

import os
import socket
import struct
from typing import Any


class DomainBusy(RuntimeError):
    """Another quad_ros graph runs on this ROS domain."""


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
            raise DomainBusy(
                f"another quad_ros graph{by} runs on ROS domain {self.domain}: their topics "
                f"and /clock would mix; run on another domain, for instance "
                f"ROS_DOMAIN_ID={(self.domain + 1) % 233} quad-ros run ...") from error
        self._socket.listen(1)

    def _holder(self) -> int | None:
        """The process id of the claim's holder, from the kernel (``SO_PEERCRED``)."""
        probe = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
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
