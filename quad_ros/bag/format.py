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

"""What a rosbag2 bag of ROS 2 Jazzy holds: its version, message types and offered QoS."""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

from rosbags.interfaces import (Qos, QosDurability, QosHistory, QosLiveliness, QosReliability,
                                QosTime)
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_typestore



#: The rosbag2 format version written (the one of ROS 2 Jazzy).
BAG_VERSION = 9

#: What ``compression=`` accepts: MCAP chunk compression, as rosbag2's
#: ``zstd_fast``/``zstd_small`` storage presets do.
COMPRESSIONS = (None, "zstd")

_INFINITE = QosTime(0x7FFFFFFF, 0xFFFFFFFF)
#: What a topic is said to have been offered when the caller does not know:
#: rclpy's default profile (reliable, volatile, keep last 10).
DEFAULT_QOS = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE,
                  _INFINITE, _INFINITE, QosLiveliness.AUTOMATIC, _INFINITE, False)

_TYPESTORE = None


def typestore():
    """Return the rosbags type store of ROS 2 Jazzy (loaded once).

    Returns
    -------
    rosbags.typesys.store.Typestore
        Message definitions, RIHS01 hashes and a CDR (de)serialiser.
    """
    global _TYPESTORE
    if _TYPESTORE is None:
        _TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
    return _TYPESTORE


def _time(duration: Any) -> QosTime:
    """Convert an rclpy ``Duration`` (or ``None``) to a rosbags ``QosTime``."""
    nanoseconds = getattr(duration, "nanoseconds", 0)
    if nanoseconds <= 0 or nanoseconds >= 0x7FFFFFFF * 10**9:
        return _INFINITE
    return QosTime(nanoseconds // 10**9, nanoseconds % 10**9)


def _enum(kind: type, value: Any) -> Any:
    """Map an rclpy QoS policy enum member onto the rosbags enum of the same name."""
    name = getattr(value, "name", str(value)).upper()
    return kind.__members__.get(name, kind.__members__["UNKNOWN"])


def to_bag_qos(profile: Any) -> Qos:
    """Convert one QoS profile to the form stored in a bag.

    Parameters
    ----------
    profile : rosbags.interfaces.Qos or rclpy.qos.QoSProfile
        An rclpy profile, e.g. ``TopicEndpointInfo.qos_profile`` of a
        publisher, is converted; a rosbags one is returned unchanged.

    Returns
    -------
    rosbags.interfaces.Qos
        The profile as rosbags writes it into ``metadata.yaml``.
    """
    if isinstance(profile, Qos):
        return profile
    return Qos(_enum(QosHistory, profile.history), int(profile.depth),
               _enum(QosReliability, profile.reliability),
               _enum(QosDurability, profile.durability),
               _time(profile.deadline), _time(profile.lifespan),
               _enum(QosLiveliness, profile.liveliness),
               _time(profile.liveliness_lease_duration),
               bool(profile.avoid_ros_namespace_conventions))


def offered_qos(qos: Any = None) -> list[Qos]:
    """Normalise the QoS profiles a topic was offered with.

    Parameters
    ----------
    qos : None, str, rclpy.qos.QoSProfile, rosbags Qos, or a list of those or of dicts
        ``None`` means :data:`DEFAULT_QOS`; a string is the YAML of
        ``offered_qos_profiles`` as in a rosbag2 ``metadata.yaml``.

    Returns
    -------
    list of rosbags.interfaces.Qos
    """
    if qos is None:
        return [DEFAULT_QOS]
    if isinstance(qos, str):
        return parse_qos(qos)
    if isinstance(qos, Qos) or hasattr(qos, "reliability"):
        return [to_bag_qos(qos)]
    profiles = list(qos)
    if profiles and isinstance(profiles[0], dict):
        return parse_qos(profiles)
    return [to_bag_qos(p) for p in profiles]


def normalise_type_name(msgtype: str) -> str:
    """Return ``pkg/msg/Name`` for ``pkg/msg/Name`` or ``pkg/Name``."""
    parts = msgtype.strip("/").split("/")
    if len(parts) == 2:
        parts.insert(1, "msg")
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"not a message type name: {msgtype!r}")
    return "/".join(parts)


def sync_folder(folder: Path) -> None:
    """Make the folder's entries (new names, renames) survive a power cut."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)
