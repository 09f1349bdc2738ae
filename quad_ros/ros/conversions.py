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

"""Conversions between the core's plain numbers and the graph's messages (docs/interface.md).

The messages are the records of :mod:`quad_ros.ros.codecs`: the fields of the
standard ROS types, encoded as their CDR on the codecs. Frames follow
REP-103/105: positions and the world velocity in ``map`` (ENU), the Odometry
twist in ``base_link`` (FLU), as ``nav_msgs/Odometry`` defines it. Fields a
sensor does not measure get covariance element 0 set to −1 (REP-145). Stamps
are integer nanoseconds of sim time.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Path

from quad_ros.core.sensors.spec import UNKNOWN_COVARIANCE, SensorSpec
from quad_ros.core.trajectory import Setpoint
from quad_ros.core.vehicle.frames import (body_to_world, euler_to_quaternion, quaternion_to_euler,
                                          rotation_matrix, world_to_body)
from quad_ros.core.vehicle.model import gamma_from_rotor_speeds, rotor_speeds_radps
from quad_ros.ros import codecs

MAP_FRAME = "map"
BODY_FRAME = "base_link"

#: sensor_msgs/NavSatStatus service: the fix is from GPS.
SERVICE_GPS = 1

_ZERO3 = (0.0, 0.0, 0.0)
_ZERO36 = (0.0,) * 36
_IDENTITY_QUATERNION = (0.0, 0.0, 0.0, 1.0)


# --- time ---------------------------------------------------------------------------


def stamp_from_ns(nanoseconds: int):
    """A ``builtin_interfaces/Time`` from integer nanoseconds (for rclpy messages)."""
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def seconds_to_ns(seconds: float) -> int:
    """Sim seconds rounded to whole nanoseconds."""
    return int(round(seconds * 1e9))


def clock_message(nanoseconds: int) -> codecs.ClockRecord:
    """``/clock`` at the given sim time."""
    return codecs.ClockRecord(nanoseconds)


# --- state --------------------------------------------------------------------------


def odometry_from_state(state: Sequence[float], stamp_ns: int,
                        covariance: np.ndarray | None = None) -> codecs.OdometryRecord:
    """``nav_msgs/Odometry`` of a 12-state vector; twist in the body frame.

    ``covariance`` (12×12, state order) fills the pose covariance (x, y, z,
    roll, pitch, yaw) and the twist covariance (body velocity rotated from the
    world velocity block, body rates); ``None`` leaves them zero (ground truth).
    """
    roll, pitch, yaw = float(state[6]), float(state[7]), float(state[8])
    rotation = rotation_matrix(roll, pitch, yaw)
    vb = world_to_body(rotation, state[3:6])
    pose_covariance = twist_covariance = _ZERO36
    if covariance is not None:
        P = np.asarray(covariance, dtype=float)
        pose_covariance = _pose_covariance(P)
        twist_covariance = _twist_covariance(P, rotation)
    return codecs.OdometryRecord(
        stamp_ns, MAP_FRAME, BODY_FRAME,
        (float(state[0]), float(state[1]), float(state[2])),
        tuple(euler_to_quaternion(roll, pitch, yaw)), pose_covariance,
        tuple(float(v) for v in vb), (float(state[9]), float(state[10]), float(state[11])),
        twist_covariance)


_POSE_INDEX = (0, 1, 2, 6, 7, 8)
#: Flat indices of the pose block in a 12×12 row-major P (``take`` is faster than ``ix_``).
_POSE_FLAT = np.array([12 * i + j for i in _POSE_INDEX for j in _POSE_INDEX])


def _pose_covariance(P: np.ndarray) -> tuple:
    return tuple(P.take(_POSE_FLAT).tolist())


_TWIST_INDEX = (3, 4, 5, 9, 10, 11)
_TWIST_FLAT = np.array([12 * i + j for i in _TWIST_INDEX for j in _TWIST_INDEX])


def _twist_covariance(P: np.ndarray, rotation) -> tuple:
    # Body velocity v_b = Rᵀ v_w and body rates ω: the twist is T·(v_w, ω) with
    # T = diag(Rᵀ, I), so its covariance is T Σ Tᵀ (one 6×6 product, not four 3×3).
    T = np.eye(6)
    T[0:3, 0:3] = np.asarray(rotation).T
    S = P.take(_TWIST_FLAT).reshape(6, 6)
    return tuple((T @ S @ T.T).ravel().tolist())


def state_from_odometry(msg: codecs.OdometryRecord) -> list[float]:
    """The 12-state vector of an Odometry record (inverse of :func:`odometry_from_state`)."""
    roll, pitch, yaw = quaternion_to_euler(*msg.orientation)
    vw = body_to_world(rotation_matrix(roll, pitch, yaw), msg.linear)
    return [*msg.position, *vw, roll, pitch, yaw, *msg.angular]


def vector3_stamped(vector: Sequence[float], stamp_ns: int,
                    frame: str = MAP_FRAME) -> codecs.Vector3Record:
    """A ``geometry_msgs/Vector3Stamped``."""
    return codecs.Vector3Record(stamp_ns, frame, tuple(float(v) for v in vector))


def accel_stamped(acceleration: Sequence[float], stamp_ns: int) -> codecs.AccelRecord:
    """World-frame linear acceleration ``p̈`` as ``geometry_msgs/AccelStamped``."""
    return codecs.AccelRecord(stamp_ns, MAP_FRAME, tuple(float(v) for v in acceleration), _ZERO3)


# --- sensors ------------------------------------------------------------------------

#: What a sensor message's fields hold when the sensor does not fill them: a
#: covariance marked not provided (REP-145), zero vectors, the identity
#: orientation; a NavSatFix says its fix is from GPS.
UNMEASURED: dict[str, dict[str, Any]] = {
    "sensor_msgs/msg/Imu": {
        "orientation": _IDENTITY_QUATERNION, "orientation_covariance": UNKNOWN_COVARIANCE,
        "angular_velocity": _ZERO3, "angular_velocity_covariance": UNKNOWN_COVARIANCE,
        "linear_acceleration": _ZERO3, "linear_acceleration_covariance": UNKNOWN_COVARIANCE},
    "sensor_msgs/msg/NavSatFix": {
        "status": 0, "service": SERVICE_GPS, "latitude": 0.0, "longitude": 0.0, "altitude": 0.0,
        "position_covariance": (0.0,) * 9, "position_covariance_type": 0},
}


def sensor_message(spec: SensorSpec, sample: Any, stamp_ns: int) -> Any:
    """The message a sensor sends for ``sample`` (its spec's ``fields``), stamped with
    the tick of the truth it measured, in the sensor's frame (``base_link``)."""
    record = codecs.CODECS[spec.message].record
    fields = dict(UNMEASURED.get(spec.message, {}))
    fields.update((name, getattr(sample, attribute)) for name, attribute in spec.fields.items())
    return record(stamp_ns=stamp_ns, frame_id=BODY_FRAME, **fields)


def sensor_sample(spec: SensorSpec, msg: Any) -> Any:
    """The sample a sensor's message carries, whatever its fields hold (the fusion
    checks them): the inverse of :func:`sensor_message`."""
    return spec.sample(**{attribute: getattr(msg, name) for name, attribute in spec.fields.items()})


# --- reference and commands ---------------------------------------------------------


def reference_message(setpoint, stamp_ns: int) -> codecs.ReferenceRecord:
    """One-point ``trajectory_msgs/MultiDOFJointTrajectory``: pose, velocity, acceleration."""
    return codecs.ReferenceRecord(
        stamp_ns, MAP_FRAME, (BODY_FRAME,), tuple(float(v) for v in setpoint.position_m),
        tuple(euler_to_quaternion(0.0, 0.0, setpoint.yaw_rad)),
        (*(float(v) for v in setpoint.velocity_mps), 0.0, 0.0, 0.0),
        (*(float(v) for v in setpoint.acceleration_mps2), 0.0, 0.0, 0.0), 0)


def setpoint_from_reference(msg: codecs.ReferenceRecord) -> Setpoint:
    """The setpoint (position, velocity, acceleration, yaw) of a one-point reference record."""
    x, y, z, w = msg.rotation
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return Setpoint(msg.translation, msg.velocity[0:3], msg.acceleration[0:3], yaw)


def path_message(points, stamp_ns: int):
    """``nav_msgs/Path`` (an rclpy message: published once, latched) of
    ``[(t_s, (x, y, z)), …]``, each pose stamped with its planned time."""
    msg = Path()
    msg.header.stamp = stamp_from_ns(stamp_ns)
    msg.header.frame_id = MAP_FRAME
    for t_s, position in points:
        pose = PoseStamped()
        pose.header.stamp = stamp_from_ns(seconds_to_ns(t_s))
        pose.header.frame_id = MAP_FRAME
        point = pose.pose.position
        point.x, point.y, point.z = (float(v) for v in position)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


#: ``rotor_cmd``'s joint names, rotor i first (docs/interface.md).
ROTOR_NAMES = ("rotor_1", "rotor_2", "rotor_3", "rotor_4")


def rotor_command(gamma: Sequence[float], stamp_ns: int) -> codecs.JointStateRecord:
    """``sensor_msgs/JointState`` answering the tick at ``stamp_ns``: rotor speeds
    ω_i = √γ_i in ``velocity``, rad/s."""
    return codecs.JointStateRecord(stamp_ns, BODY_FRAME, ROTOR_NAMES, (),
                                 tuple(rotor_speeds_radps(gamma)), ())


def parse_rotor_command(msg: codecs.JointStateRecord) -> list[float]:
    """γ1..γ4 (ω_i²) of a rotor command; ``ValueError`` (one line) for names other
    than ``rotor_1``..``rotor_4`` in that order, another number of speeds, or a
    speed that is not a finite number ≥ 0 with a finite square."""
    try:
        names, speeds = tuple(msg.name), tuple(msg.velocity)
    except TypeError:
        raise ValueError("rotor_cmd must hold joint names and speeds") from None
    if names != ROTOR_NAMES:
        raise ValueError(f"rotor_cmd must name {', '.join(ROTOR_NAMES)} in that order, "
                         f"got {list(names)}")
    if len(speeds) != 4:
        raise ValueError(f"rotor_cmd must hold 4 rotor speeds in velocity, got {len(speeds)}")
    for name, value in zip(ROTOR_NAMES, speeds):
        if not (isinstance(value, (int, float)) and math.isfinite(value) and value >= 0.0):
            raise ValueError(f"rotor_cmd {name} speed is {value}: not a finite number >= 0")
    gamma = gamma_from_rotor_speeds(speeds)
    for name, value, g in zip(ROTOR_NAMES, speeds, gamma):
        if not math.isfinite(g):
            raise ValueError(f"rotor_cmd {name} speed is {value}: its square overflows")
    return gamma
