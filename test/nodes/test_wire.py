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

"""The hand-written CDR of quad_ros.ros.codecs against two independent serialisers:
rclpy's (what rmw sends) and rosbags' (canonical, zero padding)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from geometry_msgs.msg import AccelStamped, Transform, Twist, Vector3Stamped
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import FluidPressure, Imu, JointState, NavSatFix
from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint

from quad_ros.ros import codecs
from quad_ros.bag.format import typestore

RNG = np.random.default_rng(20261215)
FRAMES = ["", "map", "base_link", "odom_ned_frame_é"]  # lengths that shift the alignment


def _values(n: int) -> list[float]:
    return [float(v) for v in RNG.normal(size=n) * 10.0 ** RNG.integers(-6, 6, size=n)]


def _stamp(msg, ns: int) -> None:
    msg.sec, msg.nanosec = divmod(ns, 1_000_000_000)


def _random_ns() -> int:
    return int(RNG.integers(0, 2**31 - 1)) * 1_000_000_000 + int(RNG.integers(0, 10**9))


def make_odometry(frame: str, child: str):
    msg, ns = Odometry(), _random_ns()
    _stamp(msg.header.stamp, ns)
    msg.header.frame_id, msg.child_frame_id = frame, child
    v = _values(85)
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z = v[0:3]
    o.x, o.y, o.z, o.w = v[3:7]
    msg.pose.covariance = v[7:43]
    t = msg.twist.twist
    t.linear.x, t.linear.y, t.linear.z = v[43:46]
    t.angular.x, t.angular.y, t.angular.z = v[46:49]
    msg.twist.covariance = v[49:85]
    return msg, codecs.OdometryRecord(ns, frame, child, tuple(v[0:3]), tuple(v[3:7]),
                                    tuple(v[7:43]), tuple(v[43:46]), tuple(v[46:49]),
                                    tuple(v[49:85]))


def make_accel(frame: str, _child: str):
    msg, ns, v = AccelStamped(), _random_ns(), _values(6)
    _stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    a = msg.accel
    a.linear.x, a.linear.y, a.linear.z, a.angular.x, a.angular.y, a.angular.z = v
    return msg, codecs.AccelRecord(ns, frame, tuple(v[0:3]), tuple(v[3:6]))


def make_vector3(frame: str, _child: str):
    msg, ns, v = Vector3Stamped(), _random_ns(), _values(3)
    _stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    msg.vector.x, msg.vector.y, msg.vector.z = v
    return msg, codecs.Vector3Record(ns, frame, tuple(v))


def make_imu(frame: str, _child: str):
    msg, ns, v = Imu(), _random_ns(), _values(37)
    _stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    q = msg.orientation
    q.x, q.y, q.z, q.w = v[0:4]
    msg.orientation_covariance = v[4:13]
    w = msg.angular_velocity
    w.x, w.y, w.z = v[13:16]
    msg.angular_velocity_covariance = v[16:25]
    a = msg.linear_acceleration
    a.x, a.y, a.z = v[25:28]
    msg.linear_acceleration_covariance = v[28:37]
    return msg, codecs.ImuRecord(ns, frame, tuple(v[0:4]), tuple(v[4:13]), tuple(v[13:16]),
                               tuple(v[16:25]), tuple(v[25:28]), tuple(v[28:37]))


def make_navsatfix(frame: str, _child: str):
    msg, ns, v = NavSatFix(), _random_ns(), _values(12)
    _stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    status, service, kind = int(RNG.integers(-1, 3)), int(RNG.integers(0, 9)), 2
    msg.status.status, msg.status.service = status, service
    msg.latitude, msg.longitude, msg.altitude = v[0:3]
    msg.position_covariance = v[3:12]
    msg.position_covariance_type = kind
    return msg, codecs.NavSatFixRecord(ns, frame, status, service, v[0], v[1], v[2],
                                     tuple(v[3:12]), kind)


def make_fluid_pressure(frame: str, _child: str):
    msg, ns, (pressure, variance) = FluidPressure(), _random_ns(), _values(2)
    _stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    msg.fluid_pressure, msg.variance = pressure, variance
    return msg, codecs.FluidPressureRecord(ns, frame, pressure, variance)


def make_reference(frame: str, child: str):
    msg, ns, v = MultiDOFJointTrajectory(), _random_ns(), _values(19)
    _stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    names = (child, frame) if child else ()
    msg.joint_names = list(names)
    transform, velocity, acceleration = Transform(), Twist(), Twist()
    t, r = transform.translation, transform.rotation
    t.x, t.y, t.z, r.x, r.y, r.z, r.w = v[0:7]
    for twist, values in ((velocity, v[7:13]), (acceleration, v[13:19])):
        (twist.linear.x, twist.linear.y, twist.linear.z,
         twist.angular.x, twist.angular.y, twist.angular.z) = values
    point = MultiDOFJointTrajectoryPoint(transforms=[transform], velocities=[velocity],
                                         accelerations=[acceleration])
    from_start = int(RNG.integers(0, 10**12))
    _stamp(point.time_from_start, from_start)
    msg.points = [point]
    return msg, codecs.ReferenceRecord(ns, frame, names, tuple(v[0:3]), tuple(v[3:7]),
                                     tuple(v[7:13]), tuple(v[13:19]), from_start)


def make_joint_state(frame: str, child: str):
    msg, ns = JointState(), _random_ns()
    _stamp(msg.header.stamp, ns)
    msg.header.frame_id = frame
    names = tuple(label for label in (frame, child, "rotor_1") if label)
    sizes = (len(frame) % 3, len(names), len(child) % 2)  # empty arrays too
    position, velocity, effort = (tuple(_values(n)) for n in sizes)
    msg.name, msg.position, msg.velocity, msg.effort = (
        list(names), list(position), list(velocity), list(effort))
    return msg, codecs.JointStateRecord(ns, frame, names, position, velocity, effort)


def make_clock(_frame: str, _child: str):
    msg, ns = Clock(), _random_ns()
    _stamp(msg.clock, ns)
    return msg, codecs.ClockRecord(ns)


MAKERS = {
    codecs.ODOMETRY: make_odometry, codecs.ACCEL: make_accel, codecs.VECTOR3: make_vector3,
    codecs.IMU: make_imu, codecs.NAVSATFIX: make_navsatfix,
    codecs.FLUID_PRESSURE: make_fluid_pressure, codecs.REFERENCE: make_reference,
    codecs.JOINT_STATE: make_joint_state, codecs.CLOCK: make_clock,
}
CASES = [(codec, frame, child) for codec in MAKERS for frame in FRAMES
         for child in ("", "base_link", "x" * 7)]


def _ids(case):
    codec, frame, child = case
    return f"{codec.type_name.rsplit('/', 1)[-1]}-{len(frame)}-{len(child)}"


def test_every_codec_is_covered_and_named_as_the_bag_types():
    assert set(MAKERS) == set(codecs.CODECS.values())
    store = typestore()
    for name, codec in codecs.CODECS.items():
        assert name == codec.type_name and name in store.fielddefs
        assert codec.msg_class().__name__ == name.rsplit("/", 1)[-1]


@pytest.mark.parametrize("case", CASES, ids=[_ids(c) for c in CASES])
def test_decoding_rclpy_bytes_gives_the_record(case):
    codec, frame, child = case
    msg, record = MAKERS[codec](frame, child)
    assert codec.decode(serialize_message(msg)) == record


@pytest.mark.parametrize("case", CASES, ids=[_ids(c) for c in CASES])
def test_encoded_bytes_are_rosbags_canonical_cdr_and_rclpy_reads_them(case):
    codec, frame, child = case
    msg, record = MAKERS[codec](frame, child)
    data = codec.encode(record)
    assert isinstance(data, bytes)
    store = typestore()
    rclpy_bytes = serialize_message(msg)
    if codec is codecs.JOINT_STATE:
        # rclpy pads an empty float64 sequence to 8 bytes and leaves bytes past the
        # end, which rosbags refuses; the canonical form is rosbags' own.
        canonical = bytes(store.serialize_cdr(
            store.deserialize_cdr(data, codec.type_name), codec.type_name))
    else:
        canonical = bytes(store.serialize_cdr(
            store.deserialize_cdr(rclpy_bytes, codec.type_name), codec.type_name))
    assert data == canonical
    assert deserialize_message(data, type(msg)) == msg
    assert codec.decode(data) == record


def test_encoding_is_deterministic_and_padding_is_zero():
    msg, record = make_navsatfix("base_link", "")
    first = codecs.NAVSATFIX.encode(record)
    assert first == codecs.NAVSATFIX.encode(codecs.NAVSATFIX.decode(first))
    # frame "base_link": 8 + 4 + 10 bytes of header, then status, 1 pad, service.
    payload = first[4:]
    assert payload[22] == record.status & 0xFF and payload[23] == 0


def test_non_finite_values_travel_unchanged():
    record = codecs.JointStateRecord(0, "", ("rotor_1", "rotor_2"), (), (math.nan, math.inf),
                                   (-math.inf,))
    decoded = codecs.JOINT_STATE.decode(codecs.JOINT_STATE.encode(record))
    assert math.isnan(decoded.velocity[0]) and decoded.velocity[1] == math.inf
    assert decoded.effort == (-math.inf,)


def test_an_empty_array_decodes_with_or_without_the_alignment_of_its_elements():
    msg = JointState(name=["rotor_1"], velocity=[2.0])  # position empty, then doubles
    padded = serialize_message(msg)  # rclpy aligns the empty position to 8
    record = codecs.JOINT_STATE.decode(padded)
    assert record.velocity == (2.0,) and record.position == () and record.effort == ()
    assert codecs.JOINT_STATE.decode(codecs.JOINT_STATE.encode(record)) == record


def test_the_stamp_a_message_begins_with():
    msg, record = make_odometry("map", "base_link")
    assert codecs.header_stamp_ns(codecs.ODOMETRY.encode(record)) == record.stamp_ns
    assert codecs.header_stamp_ns(codecs.CLOCK.encode(codecs.ClockRecord(12_000_000_001))) \
        == 12_000_000_001
    assert codecs.header_stamp_ns(b"\x00\x01\x00\x00\x01") is None


@pytest.mark.parametrize("codec", list(MAKERS), ids=lambda c: c.type_name.rsplit("/", 1)[-1])
def test_truncated_or_foreign_bytes_raise_one_line_value_errors(codec):
    msg, _ = MAKERS[codec]("map", "base_link")
    data = serialize_message(msg)
    for cut in (0, 3, 5, len(data) // 2, len(data) - 1):
        if codec is codecs.JOINT_STATE and cut == len(data) - 1:
            continue  # rclpy leaves bytes past the end: covered by the other cuts
        with pytest.raises(ValueError) as error:
            codec.decode(data[:cut])
        assert "\n" not in str(error.value)
    with pytest.raises(ValueError):
        codec.decode(b"\x00\x00\x00\x00" + data[4:])  # big-endian header: not ours


def test_reference_without_points_is_refused():
    msg = MultiDOFJointTrajectory()
    with pytest.raises(ValueError, match="no trajectory point"):
        codecs.REFERENCE.decode(serialize_message(msg))
