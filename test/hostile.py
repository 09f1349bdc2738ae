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

:class:`OutsiderProcess` is one in a process of its own, told line by line
what to send (messages of :data:`RECIPES`, stamped as the test says), so that
a test flying a graph in its own process can stamp them relative to the tick
the graph is at.
"""

from __future__ import annotations

import subprocess
import sys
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



# --- messages an outsider sends, by name (what a test asks an outsider process for) --------


def _stamped(msg: Any, stamp_ns: int) -> Any:
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


def clock_at(stamp_ns: int) -> Any:
    """A ``/clock`` tick."""
    from rosgraph_msgs.msg import Clock  # noqa: PLC0415

    msg = Clock()
    msg.clock.sec, msg.clock.nanosec = divmod(stamp_ns, 1_000_000_000)
    return msg


def odometry_at(stamp_ns: int, z_m: float = 9.0) -> Any:
    """A well-formed ``nav_msgs/Odometry`` at rest ``z_m`` up (a ground truth, an estimate)."""
    from nav_msgs.msg import Odometry  # noqa: PLC0415

    msg = _stamped(Odometry(), stamp_ns)
    msg.header.frame_id, msg.child_frame_id = "map", "base_link"
    msg.pose.pose.position.z = z_m
    msg.pose.pose.orientation.w = 1.0
    return msg


def reference_at(stamp_ns: int) -> Any:
    """A well-formed setpoint, far from the mission's."""
    from geometry_msgs.msg import Transform, Twist  # noqa: PLC0415
    from trajectory_msgs.msg import (MultiDOFJointTrajectory,  # noqa: PLC0415
                                     MultiDOFJointTrajectoryPoint)

    msg = _stamped(MultiDOFJointTrajectory(), stamp_ns)
    msg.header.frame_id = "map"
    transform = Transform()
    transform.translation.x, transform.translation.z = 5.0, 8.0
    transform.rotation.w = 1.0
    msg.points = [MultiDOFJointTrajectoryPoint(transforms=[transform], velocities=[Twist()],
                                               accelerations=[Twist()])]
    return msg


def command_at(stamp_ns: int) -> Any:
    """A well-formed command, rotors off: taken for the graph's, it drops the vehicle."""
    from sensor_msgs.msg import JointState  # noqa: PLC0415

    return _stamped(JointState(name=[f"rotor_{i}" for i in range(1, 5)], velocity=[0.0] * 4),
                    stamp_ns)


#: What begins a line an :class:`OutsiderProcess` answers with.
ANSWER = "outsider: "
#: The messages an :class:`OutsiderProcess` sends, by name.
RECIPES = {"clock": clock_at, "odometry": odometry_at, "reference": reference_at,
           "command": command_at}


class OutsiderProcess:
    """An :class:`Outsider` in a process of its own (``python hostile.py``), as a user's
    script would be, told what to do on its standard input, one line each:
    ``join`` (it makes its participant and node; it has loaded rclpy before),
    ``advertise <topic> <recipe> <qos> 0`` (it makes the publisher),
    ``wait <topic> <recipe> <qos> <readers>`` (it answers ``ready`` once its
    publisher has that many readers) and ``send <topic> <recipe> <qos> <stamp_ns>
    [<times>]``. ``close()`` ends it and returns how many messages it sent."""

    def __init__(self, env: dict[str, str]) -> None:
        self.joined = False
        self.child = subprocess.Popen([sys.executable, __file__], env=env, text=True,
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE)

    def join(self) -> None:
        """Have it join the ROS graph (make its participant and node)."""
        self.joined = True
        self._tell("join")

    def advertise(self, topic: str, recipe: str, qos: str) -> None:
        """Have it make its publisher of ``topic`` (a recorder discovers it)."""
        self._tell(f"advertise {topic} {recipe} {qos} 0")

    def wait_for_readers(self, topic: str, recipe: str, qos: str, readers: int) -> None:
        """Block until the outsider's publisher of ``topic`` has ``readers`` readers."""
        self._tell(f"wait {topic} {recipe} {qos} {readers}")
        assert self._answer().startswith("ready")

    def send(self, topic: str, recipe: str, qos: str, stamp_ns: int, times: int = 1) -> None:
        """Have it send ``times`` messages of ``recipe`` stamped ``stamp_ns``."""
        self._tell(f"send {topic} {recipe} {qos} {stamp_ns} {times}")

    def _tell(self, line: str) -> None:
        self.child.stdin.write(line + "\n")
        self.child.stdin.flush()

    def close(self) -> int:
        """End the process once it has sent everything; the number of messages sent."""
        if not self.joined:
            self.join()
        self._tell("done")
        self.child.stdin.close()
        sent = int(self._answer().split()[1])
        self.child.wait(timeout=60)
        return sent

    def _answer(self) -> str:
        """Its next answer: a line of its own (Fast DDS writes its errors on the same
        standard output)."""
        while True:
            line = self.child.stdout.readline()
            assert line, f"the outsider ended with {self.child.wait(timeout=60)}"
            if line.startswith(ANSWER):
                return line[len(ANSWER):].strip()


def _serve() -> None:
    """The outsider process: what :class:`OutsiderProcess` tells it, line by line."""
    import rclpy  # noqa: F401, PLC0415 (loaded before it is told to join)

    if sys.stdin.readline().strip() != "join":
        return
    with Outsider("intruder") as outsider:
        for line in sys.stdin:
            verb, *words = line.split()
            if verb == "done":
                break
            topic, recipe, qos, number, *times = words
            msg_type = type(RECIPES[recipe](0))
            if verb == "advertise":
                outsider.publisher(topic, msg_type, qos)
            elif verb == "wait":
                outsider.wait_for_readers(topic, msg_type, qos, readers=int(number))
                print(f"{ANSWER}ready", flush=True)
            else:
                for _ in range(int(times[0]) if times else 1):
                    outsider.send(topic, RECIPES[recipe](int(number)), qos)
        outsider.wait_for_acks(timeout_s=5.0)
        print(f"{ANSWER}sent {sum(outsider.sent.values())}", flush=True)


if __name__ == "__main__":
    _serve()
