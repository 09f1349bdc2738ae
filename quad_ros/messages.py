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

"""Conversions between the core's plain numbers and the standard ROS messages (SPEC §5).

Frames follow REP-103/105: positions and the world velocity in ``map`` (ENU),
the Odometry twist in ``base_link`` (FLU), as ``nav_msgs/Odometry`` defines it.
Fields a sensor does not measure get covariance element 0 set to −1 (REP-145).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import (AccelStamped, PoseStamped, Transform, Twist, Vector3,
                               Vector3Stamped)
from nav_msgs.msg import Odometry, Path
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus
from std_msgs.msg import Float64MultiArray, MultiArrayDimension
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from .core.frames import (body_to_world, euler_to_quaternion, quaternion_to_euler,
                          rotation_matrix, world_to_body)
from .core.sensors import UNKNOWN_COVARIANCE

MAP_FRAME = "map"
BODY_FRAME = "base_link"


# --- time ---------------------------------------------------------------------------


def stamp_from_ns(nanoseconds: int) -> Time:
    """A ``builtin_interfaces/Time`` from integer nanoseconds."""
    return Time(sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def stamp_to_ns(stamp: Time) -> int:
    """Integer nanoseconds of a stamp (exact: the lockstep compares stamps)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def seconds_to_ns(seconds: float) -> int:
    """Sim seconds rounded to whole nanoseconds."""
    return int(round(seconds * 1e9))


def clock_message(nanoseconds: int) -> Clock:
    """``/clock`` at the given sim time."""
    return Clock(clock=stamp_from_ns(nanoseconds))


# --- state --------------------------------------------------------------------------


def odometry_from_state(state: Sequence[float], stamp: Time,
                        covariance: np.ndarray | None = None) -> Odometry:
    """``nav_msgs/Odometry`` of a 12-state vector; twist in the body frame.

    ``covariance`` (12×12, state order) fills the pose covariance (x, y, z,
    roll, pitch, yaw) and the twist covariance (body velocity rotated from the
    world velocity block, body rates); ``None`` leaves them zero (ground truth).
    """
    msg = Odometry()
    msg.header.stamp = stamp
    msg.header.frame_id = MAP_FRAME
    msg.child_frame_id = BODY_FRAME
    pose = msg.pose.pose
    pose.position.x, pose.position.y, pose.position.z = (float(v) for v in state[0:3])
    q = euler_to_quaternion(state[6], state[7], state[8])
    pose.orientation.x, pose.orientation.y, pose.orientation.z, pose.orientation.w = q
    rotation = rotation_matrix(state[6], state[7], state[8])
    vb = world_to_body(rotation, state[3:6])
    twist = msg.twist.twist
    twist.linear.x, twist.linear.y, twist.linear.z = vb
    twist.angular.x, twist.angular.y, twist.angular.z = (float(v) for v in state[9:12])
    if covariance is not None:
        P = np.asarray(covariance, dtype=float)
        msg.pose.covariance = _pose_covariance(P)
        msg.twist.covariance = _twist_covariance(P, rotation)
    return msg


_POSE_INDEX = np.array([0, 1, 2, 6, 7, 8])


def _pose_covariance(P: np.ndarray) -> list[float]:
    return P[np.ix_(_POSE_INDEX, _POSE_INDEX)].ravel().tolist()


def _twist_covariance(P: np.ndarray, rotation) -> list[float]:
    # Body velocity v_b = Rᵀ v_w, so its covariance is Rᵀ Σ_w R; rates are body already.
    R = np.asarray(rotation)
    out = np.empty((6, 6))
    out[0:3, 0:3] = R.T @ P[3:6, 3:6] @ R
    out[0:3, 3:6] = R.T @ P[3:6, 9:12]
    out[3:6, 0:3] = out[0:3, 3:6].T
    out[3:6, 3:6] = P[9:12, 9:12]
    return out.ravel().tolist()


def state_from_odometry(msg: Odometry) -> list[float]:
    """The 12-state vector of an Odometry message (inverse of :func:`odometry_from_state`)."""
    pose = msg.pose.pose
    o = pose.orientation
    roll, pitch, yaw = quaternion_to_euler(o.x, o.y, o.z, o.w)
    rotation = rotation_matrix(roll, pitch, yaw)
    t = msg.twist.twist
    vw = body_to_world(rotation, (t.linear.x, t.linear.y, t.linear.z))
    return [pose.position.x, pose.position.y, pose.position.z, *vw, roll, pitch, yaw,
            t.angular.x, t.angular.y, t.angular.z]


def vector3_stamped(vector: Sequence[float], stamp: Time, frame: str = MAP_FRAME) -> Vector3Stamped:
    """A ``geometry_msgs/Vector3Stamped``."""
    msg = Vector3Stamped()
    msg.header.stamp = stamp
    msg.header.frame_id = frame
    msg.vector.x, msg.vector.y, msg.vector.z = (float(v) for v in vector)
    return msg


def accel_stamped(acceleration: Sequence[float], stamp: Time) -> AccelStamped:
    """World-frame linear acceleration ``p̈`` as ``geometry_msgs/AccelStamped``."""
    msg = AccelStamped()
    msg.header.stamp = stamp
    msg.header.frame_id = MAP_FRAME
    msg.accel.linear.x, msg.accel.linear.y, msg.accel.linear.z = (float(v) for v in acceleration)
    return msg


# --- sensors ------------------------------------------------------------------------


def navsatfix(fix, stamp: Time) -> NavSatFix:
    """``sensor_msgs/NavSatFix`` of a :class:`quad_ros.core.sensors.GpsFix` (covariance ENU, m²)."""
    msg = NavSatFix()
    msg.header.stamp = stamp
    msg.header.frame_id = BODY_FRAME
    msg.status.status = NavSatStatus.STATUS_FIX
    msg.status.service = NavSatStatus.SERVICE_GPS
    msg.latitude = float(fix.latitude_deg)
    msg.longitude = float(fix.longitude_deg)
    msg.altitude = float(fix.altitude_m)
    msg.position_covariance = [float(v) for v in fix.covariance_enu_m2]
    msg.position_covariance_type = NavSatFix.COVARIANCE_TYPE_DIAGONAL_KNOWN
    return msg


def imu_message(sample, stamp: Time) -> Imu:
    """``sensor_msgs/Imu`` of an IMU sample: orientation and specific force, no rates."""
    msg = Imu()
    msg.header.stamp = stamp
    msg.header.frame_id = BODY_FRAME
    q = sample.orientation_xyzw
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = (float(v) for v in q)
    msg.orientation_covariance = [float(v) for v in sample.orientation_covariance]
    msg.angular_velocity_covariance = list(UNKNOWN_COVARIANCE)
    a = sample.specific_force_body_mps2
    msg.linear_acceleration.x, msg.linear_acceleration.y, msg.linear_acceleration.z = (
        float(v) for v in a)
    msg.linear_acceleration_covariance = [float(v) for v in sample.specific_force_covariance]
    return msg


def gyro_message(sample, stamp: Time) -> Imu:
    """``sensor_msgs/Imu`` holding only body rates (orientation and acceleration unknown)."""
    msg = Imu()
    msg.header.stamp = stamp
    msg.header.frame_id = BODY_FRAME
    msg.orientation_covariance = list(UNKNOWN_COVARIANCE)
    w = sample.rates_body_radps
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = (float(v) for v in w)
    msg.angular_velocity_covariance = [float(v) for v in sample.covariance]
    msg.linear_acceleration_covariance = list(UNKNOWN_COVARIANCE)
    return msg


def matrix3(values: Sequence[float]) -> list[list[float]]:
    """A row-major 9-element covariance as a 3×3 nested list."""
    return [list(values[0:3]), list(values[3:6]), list(values[6:9])]


# --- reference and commands ---------------------------------------------------------


def reference_message(setpoint, stamp: Time) -> MultiDOFJointTrajectory:
    """One-point ``trajectory_msgs/MultiDOFJointTrajectory``: pose, velocity, acceleration (world)."""
    msg = MultiDOFJointTrajectory()
    msg.header.stamp = stamp
    msg.header.frame_id = MAP_FRAME
    msg.joint_names = [BODY_FRAME]
    point = MultiDOFJointTrajectoryPoint()
    transform = Transform()
    p = setpoint.position_m
    transform.translation.x, transform.translation.y, transform.translation.z = (float(v) for v in p)
    q = euler_to_quaternion(0.0, 0.0, setpoint.yaw_rad)
    transform.rotation.x, transform.rotation.y, transform.rotation.z, transform.rotation.w = q
    velocity = Twist()
    velocity.linear = Vector3(x=float(setpoint.velocity_mps[0]), y=float(setpoint.velocity_mps[1]),
                              z=float(setpoint.velocity_mps[2]))
    acceleration = Twist()
    acceleration.linear = Vector3(x=float(setpoint.acceleration_mps2[0]),
                                  y=float(setpoint.acceleration_mps2[1]),
                                  z=float(setpoint.acceleration_mps2[2]))
    point.transforms = [transform]
    point.velocities = [velocity]
    point.accelerations = [acceleration]
    msg.points = [point]
    return msg


def setpoint_from_reference(msg: MultiDOFJointTrajectory):
    """``(position, velocity, acceleration, yaw)`` of a one-point reference message."""
    point = msg.points[0]
    t = point.transforms[0]
    q = t.rotation
    yaw = math.atan2(2 * (q.w * q.z + q.x * q.y), 1 - 2 * (q.y * q.y + q.z * q.z))
    v = point.velocities[0].linear
    a = point.accelerations[0].linear
    return ((t.translation.x, t.translation.y, t.translation.z), (v.x, v.y, v.z),
            (a.x, a.y, a.z), yaw)


def path_message(points, stamp: Time) -> Path:
    """``nav_msgs/Path`` of ``[(t_s, (x, y, z)), …]``, each pose stamped with its planned time."""
    msg = Path()
    msg.header.stamp = stamp
    msg.header.frame_id = MAP_FRAME
    for t_s, position in points:
        pose = PoseStamped()
        pose.header.stamp = stamp_from_ns(seconds_to_ns(t_s))
        pose.header.frame_id = MAP_FRAME
        pose.pose.position.x, pose.pose.position.y, pose.pose.position.z = (float(v) for v in position)
        pose.pose.orientation.w = 1.0
        msg.poses.append(pose)
    return msg


def rotor_command(gamma: Sequence[float]) -> Float64MultiArray:
    """``std_msgs/Float64MultiArray`` of γ1..γ4."""
    msg = Float64MultiArray()
    msg.layout.dim = [MultiArrayDimension(label="gamma", size=4, stride=4)]
    msg.data = [float(g) for g in gamma]
    return msg


def parse_rotor_command(msg: Float64MultiArray) -> list[float]:
    """γ1..γ4 of a rotor command; ``ValueError`` (one line) for a wrong length or a non-finite value."""
    data = list(msg.data)
    if len(data) != 4:
        raise ValueError(f"rotor_cmd must hold 4 values (gamma1..gamma4), got {len(data)}")
    for index, value in enumerate(data):
        if not math.isfinite(value):
            raise ValueError(f"rotor_cmd gamma{index + 1} is {value}: not a finite number")
    return data
