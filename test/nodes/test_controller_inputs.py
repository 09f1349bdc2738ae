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

"""Bad estimates and references sent to a running controller from outside (docs/faults.md).

An outside participant (:class:`hostile.Outsider`) feeds a controller node the
``estimate/odom`` and ``reference`` of three ticks, the second one spoiled: a
NaN, a zero quaternion, 1e300 m, a velocity or an acceleration no vehicle
has. The controller refuses it with its reason, counts it, warns once, and
answers that tick from the last valid input: the command is exactly the one the
core's law computes on the first tick's inputs again. Before the checks the
NaN stalled the tick (the law raised) and 1e300 m drove the rotors to their
limits.
"""

from __future__ import annotations

import math
import time

import pytest
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

from quad_ros.core.control.config import controller_config
from quad_ros.core.params.files import load_profile
from quad_ros.core.trajectory import Setpoint
from quad_ros.core.vehicle.model import rotor_speeds_radps
from quad_ros.nodes.controller import ControllerNode
from quad_ros.ros import codecs, conversions, registry

from helpers import log_records, stamp_ns
from hostile import Outsider

pytestmark = pytest.mark.nodes

TICK_NS = 10_000_000  # the default profile's control period
QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: Hovering 10 cm below a setpoint at 5 m, rolled 0.01 rad: a command off the hover one.
STATE = [0.0, 0.0, 4.9, 0.0, 0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0, 0.0]
SETPOINT = Setpoint((0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), 0.0)


def estimate(stamp: int, **fields) -> codecs.OdometryRecord:
    return conversions.odometry_from_state(STATE, stamp)._replace(**fields)


def reference(stamp: int, **fields) -> codecs.ReferenceRecord:
    return conversions.reference_message(SETPOINT, stamp)._replace(**fields)


#: Case: (the input spoiled, its fields, the reason it is refused for).
SPOILED = {
    "nan position": ("estimate", {"position": (math.nan, 0.0, 4.9)}, "nonfinite"),
    "zero quaternion": ("estimate", {"orientation": (0.0, 0.0, 0.0, 0.0)}, "quaternion"),
    "1e300 m": ("estimate", {"position": (1e300, 0.0, 4.9)}, "out_of_range"),
    "1 km/s": ("estimate", {"linear": (1000.0, 0.0, 0.0)}, "out_of_range"),
    "reference nan": ("reference", {"translation": (0.0, math.nan, 5.0)}, "nonfinite"),
    "reference 1e300 m": ("reference", {"translation": (0.0, 1e300, 5.0)}, "out_of_range"),
    "reference zero quaternion": ("reference", {"rotation": (0.0,) * 4}, "quaternion"),
    "reference 1000 m/s2": ("reference", {"acceleration": (1000.0,) + (0.0,) * 5},
                            "out_of_range"),
}


class Rig:
    """A controller on the default profile, and a node keeping the commands it sends."""

    def __init__(self, context) -> None:
        self.controller = ControllerNode(context=context)
        self.node = Node("listener", namespace="quad", context=context)
        self.commands: dict[int, tuple[float, ...]] = {}
        self.node.create_subscription(
            JointState, "rotor_cmd",
            lambda m: self.commands.setdefault(stamp_ns(m), tuple(m.velocity)), QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.controller)
        self.executor.add_node(self.node)

    def spin_until(self, condition, what: str, timeout_s: float = 20.0) -> None:
        deadline = time.monotonic() + timeout_s
        while not condition():
            assert time.monotonic() < deadline, f"no {what} after {timeout_s} s"
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.controller.destroy_node()


@pytest.fixture
def rig(context):
    r = Rig(context)
    yield r
    r.close()


#: Where each record goes, and how it is written on the wire.
WIRE = {codecs.OdometryRecord: ("/quad/estimate/odom", codecs.CODECS[registry.ODOMETRY]),
        codecs.ReferenceRecord: ("/quad/reference",
                                 codecs.CODECS["trajectory_msgs/msg/MultiDOFJointTrajectory"])}


def send(outsider: Outsider, record) -> None:
    """Publish a record as the outsider's own message (its CDR bytes)."""
    topic, codec = WIRE[type(record)]
    outsider.send_raw(topic, codec.msg_class(), codec.encode(record))


@pytest.mark.parametrize("case", list(SPOILED))
def test_a_bad_estimate_or_reference_is_refused_and_the_tick_answered_from_the_last_valid(
        rig, capfd, case):
    spoiled, fields, reason = SPOILED[case]
    law = controller_config(load_profile("default", "controller")).law
    with Outsider("intruder") as outsider:
        for topic, msg_type in (("/quad/estimate/odom", Odometry),
                                ("/quad/reference", MultiDOFJointTrajectory)):
            outsider.wait_for_readers(topic, msg_type)
        expected = []
        for tick in range(3):
            stamp = tick * TICK_NS
            bad = tick == 1
            send(outsider, reference(stamp, **(fields if bad and spoiled == "reference" else {})))
            send(outsider, estimate(stamp, **(fields if bad and spoiled == "estimate" else {})))
            rig.spin_until(lambda: stamp in rig.commands, f"command for tick {tick}")
            # The core's law on the valid inputs: the spoiled tick has the first tick's.
            state = conversions.state_from_odometry(estimate(stamp))
            setpoint = conversions.setpoint_from_reference(reference(stamp))
            expected.append(tuple(rotor_speeds_radps(law.track(state, setpoint)[0])))
    assert [rig.commands[k * TICK_NS] for k in range(3)] == expected
    assert all(math.isfinite(v) for speeds in expected for v in speeds)
    counts = rig.controller.counts
    assert counts[f"{spoiled}_rejected"] == counts[f"{spoiled}_rejected_{reason}"] == 1
    other = "estimate" if spoiled == "reference" else "reference"
    assert counts[f"{other}_rejected"] == 0 and counts["callback_errors"] == 0
    lines = log_records(capfd.readouterr().err, "WARN", "refused")
    assert len(lines) == 1 and reason in lines[0][1] and "1 so far" in lines[0][1], lines
