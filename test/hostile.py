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

"""An outside publisher, as a user's script or ``ros2 topic pub`` would be one.

:class:`Outsider` is a ROS participant of its own (its own rclpy context, so its
messages reach a graph through the middleware, in one process as in many) on
the test's ROS domain. It publishes on any topic with one of the QoS profiles
the ROS tools use (:data:`PROFILES`): well-formed messages, or raw bytes that
need not decode. It never subscribes, so it changes nothing a graph waits for
but the publishers it sees on a topic.

    with Outsider("intruder") as outsider:
        outsider.wait_for_readers("/quad/rotor_cmd", JointState, "default")
        outsider.send("/quad/rotor_cmd", message, "default")
"""

from __future__ import annotations

import time
from typing import Any

#: The QoS profiles an outside publisher is made with: ``ros2 topic pub``'s
#: (``default``: reliable, volatile, keep last 10), the sensor profile
#: (best effort, keep last 5) and a latched one (reliable, transient local).
PROFILES = ("default", "sensor_data", "transient_local")


def profile(name: str) -> Any:
    """The rclpy ``QoSProfile`` named by one of :data:`PROFILES`."""
    from rclpy.qos import (DurabilityPolicy, QoSProfile, ReliabilityPolicy,  # noqa: PLC0415
                           qos_profile_sensor_data)

    if name == "default":
        return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.VOLATILE)
    if name == "sensor_data":
        return qos_profile_sensor_data
    if name == "transient_local":
        return QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)
    raise ValueError(f"unknown profile {name!r}: one of {', '.join(PROFILES)}")


class Outsider:
    """A node of its own rclpy context, publishing what a test gives it."""

    def __init__(self, name: str = "outsider") -> None:
        self.name = name
        self.context: Any = None
        self.node: Any = None
        self.publishers: dict[tuple[str, str], Any] = {}
        #: How many messages went out, by topic.
        self.sent: dict[str, int] = {}

    def __enter__(self) -> "Outsider":
        import rclpy  # noqa: PLC0415  (the core's tests run without ROS)
        from rclpy.node import Node  # noqa: PLC0415

        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node(self.name, context=self.context)
        return self

    def __exit__(self, *exc: object) -> None:
        import rclpy  # noqa: PLC0415

        if self.node is not None:
            self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)

    def publisher(self, topic: str, msg_type: Any, qos: str = "default") -> Any:
        """The publisher of ``topic`` with the profile ``qos`` (made once)."""
        key = (topic, qos)
        if key not in self.publishers:
            self.publishers[key] = self.node.create_publisher(msg_type, topic, profile(qos))
        return self.publishers[key]

    def wait_for_readers(self, topic: str, msg_type: Any, qos: str = "default",
                         readers: int = 1, timeout_s: float = 30.0) -> None:
        """Block until the publisher of ``topic`` has ``readers`` matched subscriptions:
        an event (discovery), polled, with a deadline that fails the test."""
        publisher = self.publisher(topic, msg_type, qos)
        deadline = time.monotonic() + timeout_s
        while publisher.get_subscription_count() < readers:
            assert time.monotonic() < deadline, \
                f"{self.name}: {topic} has {publisher.get_subscription_count()} of " \
                f"{readers} readers after {timeout_s} s"
            time.sleep(0.01)

    def send(self, topic: str, message: Any, qos: str = "default") -> None:
        """Publish a message (an rclpy message object) on ``topic``."""
        self.publisher(topic, type(message), qos).publish(message)
        self.sent[topic] = self.sent.get(topic, 0) + 1

    def send_raw(self, topic: str, msg_type: Any, data: bytes, qos: str = "default") -> None:
        """Publish CDR bytes as a message of ``msg_type``, whether they decode or not."""
        self.publisher(topic, msg_type, qos).publish(data)
        self.sent[topic] = self.sent.get(topic, 0) + 1

    def wait_for_acks(self, timeout_s: float = 10.0) -> None:
        """Block until the reliable publishers' messages are acknowledged."""
        from rclpy.duration import Duration  # noqa: PLC0415

        for publisher in self.publishers.values():
            publisher.wait_for_all_acked(Duration(seconds=timeout_s))
