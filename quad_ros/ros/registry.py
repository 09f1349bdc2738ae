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

"""The node registry: every node of the graph, its executable and its topics (SPEC §5).

One entry per role says which class implements it, which executable runs it
(``ros2 run quad_ros <role>``) and what it publishes and subscribes to, with
the type and the QoS of each. The nodes create their publishers and
subscriptions from their entry, and everything else is derived from it: the
bringup's list of nodes and topics, its readiness check and the name of a node
that does not answer, ``setup.py``'s console scripts, the README's table test.
Adding a sensor is one node file, one entry here and its YAML section.

This module imports nothing of ROS (``setup.py`` reads it before anything is
installed).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

#: QoS kinds (the profiles themselves are in ``quad_ros.nodes.base``):
#: ``stream`` reliable and volatile: a late joiner sees fresh messages, never history;
#: ``latched`` reliable and transient local, depth 1: the planned path.
QOS_KINDS = ("stream", "latched")

#: The ``/diagnostics`` status message of a node's last report, sent when its part
#: of the scenario is over (the plant's, the estimator's): the bringup waits for it.
FINAL_REPORT = "scenario complete"
#: The ``/diagnostics`` key saying whether every publisher of a node has the
#: readers the default graph has of it (``yes``/``no``): the bringup of
#: ``--processes`` starts the plant once every node says ``yes``.
MATCHED_KEY = "publishers_matched"


@dataclass(frozen=True)
class Endpoint:
    """One publication or subscription of a node.

    ``topic`` is relative to the vehicle namespace (``gps/fix``) or absolute
    (``/clock``). ``when`` makes it depend on a parameter of the node:
    ``("feedback", ("estimate",))`` exists only when ``feedback`` is
    ``estimate``. ``per_tick`` marks a publication sent once at every
    lockstep tick (the bringup knows a run has ended when each has reached
    the final tick).
    """

    topic: str
    type_name: str
    qos: str = "stream"
    when: tuple[str, tuple[Any, ...]] | None = None
    per_tick: bool = False

    def active(self, values: Mapping[str, Any]) -> bool:
        """Whether the node has this endpoint with these parameter values."""
        if self.when is None:
            return True
        key, choices = self.when
        return values.get(key) in choices

    def resolve(self, namespace: str) -> str:
        """The absolute topic name in a vehicle namespace (``/quad``)."""
        if self.topic.startswith("/"):
            return self.topic
        return f"{namespace.rstrip('/')}/{self.topic}"


@dataclass(frozen=True)
class NodeEntry:
    """A role of the graph: its implementation, executable and topics."""

    role: str
    module: str
    cls: str
    function: str
    summary: str
    publishes: tuple[Endpoint, ...] = ()
    subscribes: tuple[Endpoint, ...] = ()
    #: Part of a vehicle's graph (the clock node serves several vehicles).
    per_vehicle: bool = True
    #: Present only when the scenario flies with the estimator and its sensors.
    estimation: bool = False

    @property
    def executable(self) -> str:
        """``ros2 run quad_ros <executable>``: the role's name."""
        return self.role

    @property
    def entry_point(self) -> str:
        """The console script target, ``module:function``."""
        return f"{self.module}:{self.function}"

    def publications(self, values: Mapping[str, Any]) -> list[Endpoint]:
        """The publications the node has with these parameter values."""
        return [e for e in self.publishes if e.active(values)]

    def subscriptions(self, values: Mapping[str, Any]) -> list[Endpoint]:
        """The subscriptions the node has with these parameter values."""
        return [e for e in self.subscribes if e.active(values)]


ODOMETRY = "nav_msgs/msg/Odometry"
IMU = "sensor_msgs/msg/Imu"
CLOCK = "rosgraph_msgs/msg/Clock"
JOINT_STATE = "sensor_msgs/msg/JointState"

_FEEDBACK_ESTIMATE = ("feedback", ("estimate",))
_FEEDBACK_TRUTH = ("feedback", ("ground_truth",))
_OPEN_LOOP = ("feedback", ("open_loop",))
_OWN_CLOCK = ("clock", ("own",))
_SHARED_CLOCK = ("clock", ("follow",))

NODES: dict[str, NodeEntry] = {entry.role: entry for entry in (
    NodeEntry(
        "plant", "quad_ros.nodes.plant", "PlantNode", "main",
        "the vehicle, the wind and the sim clock; steps when the tick's command comes",
        publishes=(
            Endpoint("/clock", CLOCK, when=_OWN_CLOCK, per_tick=True),
            Endpoint("ground_truth/odom", ODOMETRY, per_tick=True),
            Endpoint("ground_truth/accel", "geometry_msgs/msg/AccelStamped", per_tick=True),
            Endpoint("wind", "geometry_msgs/msg/Vector3Stamped", per_tick=True),
            # Each contact with the ground: the velocity at impact, stamped with its instant.
            Endpoint("ground_truth/touchdown", "geometry_msgs/msg/Vector3Stamped"),
        ),
        subscribes=(
            Endpoint("rotor_cmd", JOINT_STATE),
            Endpoint("/clock", CLOCK, when=_SHARED_CLOCK),
            # With no duration set (started by hand), the run ends with the planned path.
            Endpoint("path", "nav_msgs/msg/Path", qos="latched",
                     when=("scenario.duration_s", (0, 0.0))),
        )),
    NodeEntry(
        "gps", "quad_ros.nodes.sensors", "GpsNode", "gps_main",
        "position fixes around a WGS84 datum", estimation=True,
        publishes=(Endpoint("gps/fix", "sensor_msgs/msg/NavSatFix"),),
        subscribes=(Endpoint("ground_truth/odom", ODOMETRY),)),
    NodeEntry(
        "imu", "quad_ros.nodes.sensors", "ImuNode", "imu_main",
        "orientation and specific force, body frame", estimation=True,
        publishes=(Endpoint("imu/data", IMU),),
        subscribes=(Endpoint("ground_truth/odom", ODOMETRY),
                    Endpoint("ground_truth/accel", "geometry_msgs/msg/AccelStamped"))),
    NodeEntry(
        "gyro", "quad_ros.nodes.sensors", "GyroNode", "gyro_main",
        "body angular rates", estimation=True,
        publishes=(Endpoint("gyro/data", IMU),),
        subscribes=(Endpoint("ground_truth/odom", ODOMETRY),)),
    NodeEntry(
        "estimator", "quad_ros.nodes.estimator", "EstimatorNode", "main",
        "Kalman filter on GPS, IMU and gyro; velocity comes out of the filter",
        estimation=True,
        publishes=(Endpoint("estimate/odom", ODOMETRY, per_tick=True),),
        subscribes=(Endpoint("gps/fix", "sensor_msgs/msg/NavSatFix"),
                    Endpoint("imu/data", IMU), Endpoint("gyro/data", IMU),
                    Endpoint("rotor_cmd", JOINT_STATE))),
    NodeEntry(
        "controller", "quad_ros.nodes.controller", "ControllerNode", "main",
        "LQR on the estimate or the ground truth, or fixed inputs open loop",
        publishes=(Endpoint("rotor_cmd", JOINT_STATE, per_tick=True),),
        subscribes=(Endpoint("reference", "trajectory_msgs/msg/MultiDOFJointTrajectory",
                             when=("feedback", ("estimate", "ground_truth"))),
                    Endpoint("estimate/odom", ODOMETRY, when=_FEEDBACK_ESTIMATE),
                    Endpoint("ground_truth/odom", ODOMETRY, when=_FEEDBACK_TRUTH),
                    Endpoint("/clock", CLOCK, when=_OPEN_LOOP))),
    NodeEntry(
        "reference", "quad_ros.nodes.reference", "ReferenceNode", "main",
        "the setpoint of each tick and the whole planned path",
        publishes=(Endpoint("reference", "trajectory_msgs/msg/MultiDOFJointTrajectory",
                            per_tick=True),
                   Endpoint("path", "nav_msgs/msg/Path", qos="latched")),
        subscribes=(Endpoint("/clock", CLOCK),)),
    NodeEntry(
        "clock", "quad_ros.nodes.clock", "ClockNode", "main",
        "the shared sim clock of several vehicles", per_vehicle=False,
        publishes=(Endpoint("/clock", CLOCK, per_tick=True),),
        subscribes=()),  # one rotor_cmd subscription per vehicle, named by its parameter
    NodeEntry(
        "recorder", "quad_ros.nodes.recorder", "Recorder", "main",
        "records topics into a rosbag2 bag (MCAP), like ros2 bag record",
        per_vehicle=False),
)}

#: The roles a vehicle's graph is made of, in start order.
VEHICLE_ROLES = tuple(role for role, entry in NODES.items() if entry.per_vehicle)
#: The roles a user's own node can take the place of (``quad-ros run --without``).
REPLACEABLE_ROLES = tuple(role for role in VEHICLE_ROLES if role != "plant")


def console_scripts() -> list[str]:
    """``setup.py``'s console scripts: the bringup and one executable per node."""
    return ["quad-ros = quad_ros.cli:main"] + [
        f"{entry.executable} = {entry.entry_point}" for entry in NODES.values()]


def publisher_of(topic: str, roles: list[str], values_of: Any,
                 namespace: str = "/quad") -> str | None:
    """The role among ``roles`` that publishes ``topic`` (absolute), or ``None``.

    ``values_of(role)`` gives that node's parameters (for ``when`` conditions).
    """
    for role in roles:
        for endpoint in NODES[role].publications(values_of(role)):
            if endpoint.resolve(namespace) == topic:
                return role
    return None
