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

"""The QoS the graph offers, and the QoS a tool asks for to meet what is offered."""

from __future__ import annotations

import copy
from collections.abc import Sequence
from typing import Any, Callable

from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)

#: The graph's streams (docs/interface.md, "QoS"): reliable, and volatile, so a tool that joins
#: late sees fresh messages, never a replay of history. Lockstep keeps one
#: message per topic in flight; the depth is room for real-time bursts.
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.VOLATILE)
#: Latched: a late subscriber still gets the planned path.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: The profile of each QoS kind of the registry (:data:`quad_ros.ros.registry.QOS_KINDS`).
QOS = {"stream": STREAM_QOS, "latched": LATCHED_QOS}


def compatible_qos(publishers: Sequence[Any], depth: int = 10) -> QoSProfile:
    """Return a subscription QoS that every given publisher can serve.

    Reliable unless a publisher is best effort; transient local (so latched
    messages such as the planned ``path`` are delivered) only when every
    publisher offers it, as a transient-local reader cannot match a volatile
    writer.

    Parameters
    ----------
    publishers : sequence of rclpy.topic_endpoint_info.TopicEndpointInfo
        From ``Node.get_publishers_info_by_topic``.
    depth : int
        Keep-last history depth of the subscription.
    """
    offered = [p.qos_profile for p in publishers]
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = bool(offered) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def echo_qos(publishers: Sequence[Any],
             warn: Callable[[str], None] | None = None) -> QoSProfile:
    """Return the QoS ``ros2 topic echo`` subscribes with when given no QoS option.

    This mirrors ``EchoVerb.choose_qos`` of ``ros2topic/verb/echo.py`` in
    ros2cli (Jazzy): start from the ``sensor_data`` preset (best effort,
    volatile, keep last 5); ask for reliable when every publisher is
    reliable, and for transient local when every publisher is transient
    local. With no publisher the preset is returned unchanged. Unlike
    :func:`compatible_qos` it stays best effort with no publisher, and keeps
    only 5 messages.

    Parameters
    ----------
    publishers : sequence of rclpy.topic_endpoint_info.TopicEndpointInfo
        From ``Node.get_publishers_info_by_topic``.
    warn : callable, optional
        Called with a line of text when only some publishers offer reliable
        or transient local, as ``ros2 topic echo`` then says.

    Returns
    -------
    rclpy.qos.QoSProfile
        A new profile (the preset itself is left as it is).
    """
    profile = copy.copy(qos_profile_sensor_data)
    if not publishers:
        return profile
    offered = [p.qos_profile for p in publishers]
    for policy, wanted, fallback in (
            ("reliability", ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT),
            ("durability", DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE)):
        offering = sum(getattr(q, policy) == wanted for q in offered)
        setattr(profile, policy, wanted if offering == len(offered) else fallback)
        if 0 < offering < len(offered) and warn is not None:
            warn(f"some, but not all, publishers offer {policy} {wanted.name}: "
                 f"subscribing with {fallback.name}, which connects to all of them")
    return profile
