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

"""The node registry: every node of the graph, its executable and its topics.

One entry per role says which class implements it, which executable runs it
(``ros2 run quad_ros <role>``) and what it publishes and subscribes to, with
the type and the QoS of each. The nodes create their publishers and
subscriptions from their entry, and everything else is derived from it: the
bringup's list of nodes and topics, its readiness check and the name of a node
that does not answer, ``setup.py``'s console scripts, the README's table test.

The sensors' entries, and the estimator's subscriptions to them, are derived
from the sensors' specifications (:mod:`quad_ros.core.sensors`): adding a
sensor adds nothing here. Those are built when ``NODES`` (every role's entry,
in start order) is first read; the role lists and :func:`console_scripts` need
the sensors' names only, and this module imports nothing of ROS nor of numpy
(``setup.py`` reads it before anything is installed; ``--help`` lists the roles).
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass, replace
from functools import cache, partial
from typing import Any, Callable, Mapping

from quad_ros.core import sensors

#: QoS kinds (the profiles themselves are in :mod:`quad_ros.ros.qos`):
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
    #: Keyword arguments of ``cls`` for this role (one class serves every sensor).
    arguments: tuple[tuple[str, Any], ...] = ()

    @property
    def executable(self) -> str:
        """``ros2 run quad_ros <executable>``: the role's name."""
        return self.role

    @property
    def entry_point(self) -> str:
        """The console script target, ``module:function``."""
        return f"{self.module}:{self.function}"

    def main_source(self) -> str:
        """Python source that runs the node's executable as its console script does
        (``import sys`` first): ``from <module> import main; sys.exit(main())``."""
        name = self.function.split(".")[0]  # a sensor's is mains.<sensor>
        return f"from {self.module} import {name}; sys.exit({self.function}())"

    def node_factory(self) -> Callable[..., Any]:
        """What makes this role's node in a process: its class, with the role's own
        arguments (imported here, when a graph is built: nothing of ROS before)."""
        cls = getattr(importlib.import_module(self.module), self.cls)
        return partial(cls, **dict(self.arguments)) if self.arguments else cls

    def publications(self, values: Mapping[str, Any]) -> list[Endpoint]:
        """The publications the node has with these parameter values."""
        return [e for e in self.publishes if e.active(values)]

    def subscriptions(self, values: Mapping[str, Any]) -> list[Endpoint]:
        """The subscriptions the node has with these parameter values."""
        return [e for e in self.subscribes if e.active(values)]


ODOMETRY = "nav_msgs/msg/Odometry"
CLOCK = "rosgraph_msgs/msg/Clock"
JOINT_STATE = "sensor_msgs/msg/JointState"
ACCEL = "geometry_msgs/msg/AccelStamped"

#: The truth a sensor's specification asks for (its ``inputs``): topic and type.
TRUTH_INPUTS = {"odom": ("ground_truth/odom", ODOMETRY), "accel": ("ground_truth/accel", ACCEL)}

_FEEDBACK_ESTIMATE = ("feedback", ("estimate",))
_FEEDBACK_TRUTH = ("feedback", ("ground_truth",))
_OPEN_LOOP = ("feedback", ("open_loop",))
_OWN_CLOCK = ("clock", ("own",))
_SHARED_CLOCK = ("clock", ("follow",))

#: The plant, the roles after the sensors, and the nodes outside a vehicle, in
#: start order; the estimator's sensor subscriptions are added in :func:`_nodes`.
_PLANT = NodeEntry(
    "plant", "quad_ros.nodes.plant", "PlantNode", "main",
    "the vehicle, the wind and the sim clock; steps when the tick's command comes",
    publishes=(
        Endpoint("/clock", CLOCK, when=_OWN_CLOCK, per_tick=True),
        Endpoint("ground_truth/odom", ODOMETRY, per_tick=True),
        Endpoint("ground_truth/accel", ACCEL, per_tick=True),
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
    ))
_AFTER_SENSORS = (
    NodeEntry(
        "estimator", "quad_ros.nodes.estimator", "EstimatorNode", "main",
        "Kalman filter on the sensors; velocity comes out of the filter", estimation=True,
        publishes=(Endpoint("estimate/odom", ODOMETRY, per_tick=True),),
        subscribes=(Endpoint("rotor_cmd", JOINT_STATE),)),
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
)

#: Where every sensor's node lives: one class, one executable per sensor.
SENSOR_MODULE, SENSOR_CLASS = "quad_ros.nodes.sensor", "SensorNode"


def _sensor_light(name: str, **fields: Any) -> NodeEntry:
    return NodeEntry(name, SENSOR_MODULE, SENSOR_CLASS, f"mains.{name}", estimation=True,
                     arguments=(("sensor", name),), **fields)


def sensor_entry(spec: Any) -> NodeEntry:
    """A sensor's node from its specification: it publishes its topic and reads the
    truth it needs."""
    return _sensor_light(spec.name, summary=spec.summary,
                         publishes=(Endpoint(spec.topic, spec.message),),
                         subscribes=tuple(Endpoint(*TRUTH_INPUTS[i]) for i in spec.inputs))


def fused_when(spec: Any) -> tuple[str, tuple[Any, ...]] | None:
    """When the estimator subscribes to a sensor: always when one of its channels is
    always fused, else when the boolean that switches its channels on is true."""
    keys = {channel.enabled_by for channel in spec.channels}
    if None in keys:
        return None
    (key,) = keys  # one switch per sensor
    return key, (True,)


@cache
def _nodes() -> dict[str, NodeEntry]:
    specs = sensors.specs()
    estimator, *rest = _AFTER_SENSORS
    estimator = replace(estimator, subscribes=(
        *(Endpoint(spec.topic, spec.message, when=fused_when(spec)) for spec in specs),
        *estimator.subscribes))
    return {entry.role: entry for entry in (
        _PLANT, *(sensor_entry(spec) for spec in specs), estimator, *rest)}


def __getattr__(name: str) -> Any:
    # NODES, built from the sensors' specifications on first use.
    if name == "NODES":
        return _nodes()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: The roles a vehicle's graph is made of, in start order (from the sensors' names).
VEHICLE_ROLES = ("plant", *sensors.NAMES, *(e.role for e in _AFTER_SENSORS if e.per_vehicle))
#: The roles a user's own node can take the place of (``quad-ros run --without``).
REPLACEABLE_ROLES = VEHICLE_ROLES[1:]


def console_scripts() -> list[str]:
    """``setup.py``'s console scripts: the bringup and one executable per node (from
    the sensors' names: nothing of their models is imported)."""
    entries = [_PLANT, *(_sensor_light(name, summary="") for name in sensors.NAMES),
               *_AFTER_SENSORS]
    return ["quad-ros = quad_ros.cli:main"] + [
        f"{entry.executable} = {entry.entry_point}" for entry in entries]


def publisher_of(topic: str, roles: list[str], values_of: Any,
                 namespace: str = "/quad") -> str | None:
    """The role among ``roles`` that publishes ``topic`` (absolute), or ``None``.

    ``values_of(role)`` gives that node's parameters (for ``when`` conditions).
    """
    nodes = _nodes()
    for role in roles:
        for endpoint in nodes[role].publications(values_of(role)):
            if endpoint.resolve(namespace) == topic:
                return role
    return None
