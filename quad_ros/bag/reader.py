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

"""Reading a bag back: its messages and what its metadata says."""

from __future__ import annotations

from collections.abc import Iterable
from pathlib import Path
from typing import Any, NamedTuple

import yaml
from rosbags.rosbag2 import Reader

from quad_ros.bag.format import typestore


class BagMessage(NamedTuple):
    """One message read back from a bag."""

    topic: str
    msgtype: str
    timestamp_ns: int
    message: Any


def read_bag(path: str | Path, topics: Iterable[str] | None = None) -> list[BagMessage]:
    """Read every message of a bag, in log-time order.

    Messages are deserialised with the rosbags type store, not rclpy: the
    check is independent of the library that wrote the bytes, and it works
    where rclpy is not installed. Field names are the ROS ones
    (``msg.header.stamp.sec``); fixed and numeric arrays come back as numpy
    arrays.

    Parameters
    ----------
    path : str or pathlib.Path
        The bag folder (with ``metadata.yaml``).
    topics : iterable of str, optional
        Only these topics; all by default.

    Returns
    -------
    list of BagMessage
        ``(topic, msgtype, timestamp_ns, message)`` tuples.
    """
    store = typestore()
    wanted = None if topics is None else set(topics)
    out = []
    with Reader(path) as reader:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for connection, timestamp, data in reader.messages(connections=connections):
            message = store.deserialize_cdr(data, connection.msgtype)
            out.append(BagMessage(connection.topic, connection.msgtype, timestamp, message))
    return out


def bag_info(path: str | Path) -> dict[str, Any]:
    """Summarise a bag from its ``metadata.yaml``, as ``ros2 bag info`` does.

    Returns
    -------
    dict
        ``version``, ``storage``, ``message_count``, ``duration_ns`` and
        ``topics``: topic name to ``(msgtype, message_count)``.
    """
    text = (Path(path) / "metadata.yaml").read_text()
    info = yaml.safe_load(text)["rosbag2_bagfile_information"]
    return {
        "version": info["version"],
        "storage": info["storage_identifier"],
        "message_count": info["message_count"],
        "duration_ns": info["duration"]["nanoseconds"],
        "topics": {t["topic_metadata"]["name"]: (t["topic_metadata"]["type"], t["message_count"])
                   for t in info["topics_with_message_count"]},
    }
