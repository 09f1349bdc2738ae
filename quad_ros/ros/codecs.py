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

"""The graph's messages as plain records, and their CDR bytes.

A node of this graph handles a stream message as a small named tuple holding
exactly the fields of the ROS message (docs/interface.md), and the bytes on the wire are
the standard CDR encoding of that ROS type (little endian, XCDR1, as rmw
Fast DDS and rclpy's ``serialize_message`` write it). So any ROS tool reads
them as ``nav_msgs/Odometry``, ``sensor_msgs/Imu``, …, and the nodes never
build rclpy message objects, whose field setters and conversions cost
15–40 µs a message against about 2 µs for :mod:`struct` here.

Alignment padding is written as zeros, so the bytes are canonical: the same
data always gives the same bytes (rclpy leaves padding uninitialised).

Each :class:`Codec` names its ROS type, encodes a record to bytes and decodes
bytes (from any publisher, e.g. ``ros2 topic pub``) back to a record; a
malformed message raises ``ValueError`` with one line.
"""

from __future__ import annotations

import struct
from functools import lru_cache
from typing import Any, Callable, NamedTuple

#: CDR, little endian: the encapsulation header before every payload.
ENCAPSULATION = b"\x00\x01\x00\x00"
_HEADER_SIZE = len(ENCAPSULATION)

_U32 = struct.Struct("<I")
_TIME = struct.Struct("<iI")
_NS_PER_S = 1_000_000_000


# --- records ----------------------------------------------------------------------


class ClockRecord(NamedTuple):
    """``rosgraph_msgs/Clock``."""

    stamp_ns: int


class OdometryRecord(NamedTuple):
    """``nav_msgs/Odometry``: pose in ``frame_id``, twist in ``child_frame_id``."""

    stamp_ns: int
    frame_id: str
    child_frame_id: str
    position: tuple  # x, y, z, m
    orientation: tuple  # quaternion x, y, z, w
    pose_covariance: tuple  # 36, row-major (x, y, z, roll, pitch, yaw)
    linear: tuple  # m/s
    angular: tuple  # rad/s
    twist_covariance: tuple  # 36, row-major


class AccelRecord(NamedTuple):
    """``geometry_msgs/AccelStamped``."""

    stamp_ns: int
    frame_id: str
    linear: tuple  # m/s²
    angular: tuple  # rad/s²


class Vector3Record(NamedTuple):
    """``geometry_msgs/Vector3Stamped``."""

    stamp_ns: int
    frame_id: str
    vector: tuple


class NavSatFixRecord(NamedTuple):
    """``sensor_msgs/NavSatFix``."""

    stamp_ns: int
    frame_id: str
    status: int  # NavSatStatus.status (int8)
    service: int  # NavSatStatus.service (uint16)
    latitude: float  # deg
    longitude: float  # deg
    altitude: float  # m
    position_covariance: tuple  # 9, ENU, m²
    position_covariance_type: int


class ImuRecord(NamedTuple):
    """``sensor_msgs/Imu``."""

    stamp_ns: int
    frame_id: str
    orientation: tuple  # quaternion x, y, z, w
    orientation_covariance: tuple  # 9
    angular_velocity: tuple  # rad/s
    angular_velocity_covariance: tuple  # 9
    linear_acceleration: tuple  # m/s²
    linear_acceleration_covariance: tuple  # 9


class FluidPressureRecord(NamedTuple):
    """``sensor_msgs/FluidPressure``."""

    stamp_ns: int
    frame_id: str
    fluid_pressure: float  # Pa
    variance: float  # Pa²; 0: unknown, as the message defines it


class ReferenceRecord(NamedTuple):
    """The first point of a ``trajectory_msgs/MultiDOFJointTrajectory`` (world frame)."""

    stamp_ns: int
    frame_id: str
    joint_names: tuple
    translation: tuple  # m
    rotation: tuple  # quaternion x, y, z, w
    velocity: tuple  # linear x, y, z then angular x, y, z
    acceleration: tuple  # linear x, y, z then angular x, y, z
    time_from_start_ns: int


class JointStateRecord(NamedTuple):
    """``sensor_msgs/JointState``: one entry per joint name in each non-empty array."""

    stamp_ns: int
    frame_id: str
    name: tuple
    position: tuple
    velocity: tuple
    effort: tuple


# --- writing ----------------------------------------------------------------------


class _Layout:
    """Builds a :class:`struct.Struct` for one message shape, with CDR alignment.

    Offsets count from the start of the payload (after the encapsulation
    header), as CDR aligns them; padding bytes are ``x`` (written as zeros).
    """

    def __init__(self) -> None:
        self.codes = ["<"]
        self.offset = 0

    def _put(self, code: str, size: int, count: int = 1) -> None:
        pad = -self.offset % size
        if pad:
            self.codes.append(f"{pad}x")
        self.codes.append(f"{count}{code}" if count != 1 else code)
        self.offset += pad + size * count

    def time(self) -> None:
        self._put("i", 4)
        self._put("I", 4)

    def u32(self, count: int = 1) -> None:
        self._put("I", 4, count)

    def string(self, text: str) -> None:
        """A string: uint32 length (with the NUL), then the bytes and the NUL."""
        self._put("I", 4)
        size = len(text.encode()) + 1
        self.codes.append(f"{size}s")
        self.offset += size

    def doubles(self, count: int) -> None:
        self._put("d", 8, count)

    def scalar(self, code: str, size: int) -> None:
        self._put(code, size)

    def build(self) -> struct.Struct:
        return struct.Struct("".join(self.codes))


def _string_args(text: str) -> tuple[int, bytes]:
    data = text.encode() + b"\0"
    return len(data), data


def _split_ns(stamp_ns: int) -> tuple[int, int]:
    return stamp_ns // _NS_PER_S, stamp_ns % _NS_PER_S


@lru_cache(maxsize=64)
def _stamped_layout(kind: str, *texts: str) -> struct.Struct:
    """The struct of a fixed-size message kind, for these header strings."""
    layout = _Layout()
    if kind == "clock":
        layout.time()
        return layout.build()
    layout.time()
    for text in texts:
        layout.string(text)
    if kind == "odometry":
        layout.doubles(3 + 4 + 36 + 3 + 3 + 36)
    elif kind in ("accel", "vector3"):
        layout.doubles(6 if kind == "accel" else 3)
    elif kind == "imu":
        layout.doubles(4 + 9 + 3 + 9 + 3 + 9)
    elif kind == "fluidpressure":
        layout.doubles(2)
    elif kind == "navsatfix":
        layout.scalar("b", 1)
        layout.scalar("H", 2)
        layout.doubles(3 + 9)
        layout.scalar("B", 1)
    else:  # pragma: no cover - a programming error
        raise KeyError(kind)
    return layout.build()


# --- reading ----------------------------------------------------------------------


class _Reader:
    """Reads CDR fields in order from a payload, with alignment; ``ValueError`` on
    a short or malformed message."""

    __slots__ = ("data", "offset")

    def __init__(self, data: bytes) -> None:
        if len(data) < _HEADER_SIZE or data[1] != 1:
            raise ValueError("not a little-endian CDR message")
        self.data = memoryview(data)[_HEADER_SIZE:]
        self.offset = 0

    def _unpack(self, fmt: struct.Struct, size: int) -> tuple:
        self.offset += -self.offset % size
        try:
            values = fmt.unpack_from(self.data, self.offset)
        except struct.error:
            raise ValueError("message is shorter than its type") from None
        self.offset += fmt.size
        return values

    def u32(self) -> int:
        return self._unpack(_U32, 4)[0]

    def time_ns(self) -> int:
        sec, nanosec = self._unpack(_TIME, 4)
        return sec * _NS_PER_S + nanosec

    def string(self) -> str:
        size = self.u32()
        end = self.offset + size
        if size == 0 or end > len(self.data):
            raise ValueError("malformed string")
        text = bytes(self.data[self.offset:end - 1]).decode("utf-8", errors="replace")
        self.offset = end
        return text

    def doubles(self, count: int) -> tuple:
        # Fast CDR aligns even an empty sequence's elements; other writers may not.
        return self._unpack(_doubles(count), 8) if count else ()

    def scalar(self, code: str, size: int) -> Any:
        return self._unpack(_scalar(code), size)[0]

    def count(self, element_size: int) -> int:
        """A sequence length, checked against the bytes left."""
        n = self.u32()
        if n * element_size > len(self.data) - self.offset:
            raise ValueError("sequence longer than the message")
        return n


@lru_cache(maxsize=None)
def _doubles(count: int) -> struct.Struct:
    return struct.Struct(f"<{count}d")


@lru_cache(maxsize=None)
def _scalar(code: str) -> struct.Struct:
    return struct.Struct(f"<{code}")


# --- codecs -----------------------------------------------------------------------


class Codec(NamedTuple):
    """How one ROS message type travels: its name, record, and the two directions."""

    type_name: str  # e.g. "nav_msgs/msg/Odometry"
    record: type
    encode: Callable[[Any], bytes]
    decode: Callable[[bytes], Any]

    def msg_class(self) -> Any:
        """The rclpy message class (for creating publishers and subscriptions)."""
        package, _, name = self.type_name.split("/")
        return getattr(__import__(f"{package}.msg", fromlist=[name]), name)


def _encode_clock(r: ClockRecord) -> bytes:
    return ENCAPSULATION + _stamped_layout("clock").pack(*_split_ns(r.stamp_ns))


def _decode_clock(data: bytes) -> ClockRecord:
    return ClockRecord(_Reader(data).time_ns())


def _encode_odometry(r: OdometryRecord) -> bytes:
    fmt = _stamped_layout("odometry", r.frame_id, r.child_frame_id)
    return ENCAPSULATION + fmt.pack(
        *_split_ns(r.stamp_ns), *_string_args(r.frame_id), *_string_args(r.child_frame_id),
        *r.position, *r.orientation, *r.pose_covariance, *r.linear, *r.angular,
        *r.twist_covariance)


def _decode_odometry(data: bytes) -> OdometryRecord:
    reader = _Reader(data)
    stamp, frame, child = reader.time_ns(), reader.string(), reader.string()
    v = reader.doubles(85)
    return OdometryRecord(stamp, frame, child, v[0:3], v[3:7], v[7:43], v[43:46], v[46:49],
                          v[49:85])


def _encode_accel(r: AccelRecord) -> bytes:
    return ENCAPSULATION + _stamped_layout("accel", r.frame_id).pack(
        *_split_ns(r.stamp_ns), *_string_args(r.frame_id), *r.linear, *r.angular)


def _decode_accel(data: bytes) -> AccelRecord:
    reader = _Reader(data)
    stamp, frame = reader.time_ns(), reader.string()
    v = reader.doubles(6)
    return AccelRecord(stamp, frame, v[0:3], v[3:6])


def _encode_vector3(r: Vector3Record) -> bytes:
    return ENCAPSULATION + _stamped_layout("vector3", r.frame_id).pack(
        *_split_ns(r.stamp_ns), *_string_args(r.frame_id), *r.vector)


def _decode_vector3(data: bytes) -> Vector3Record:
    reader = _Reader(data)
    stamp, frame = reader.time_ns(), reader.string()
    return Vector3Record(stamp, frame, reader.doubles(3))


def _encode_imu(r: ImuRecord) -> bytes:
    return ENCAPSULATION + _stamped_layout("imu", r.frame_id).pack(
        *_split_ns(r.stamp_ns), *_string_args(r.frame_id), *r.orientation,
        *r.orientation_covariance, *r.angular_velocity, *r.angular_velocity_covariance,
        *r.linear_acceleration, *r.linear_acceleration_covariance)


def _decode_imu(data: bytes) -> ImuRecord:
    reader = _Reader(data)
    stamp, frame = reader.time_ns(), reader.string()
    v = reader.doubles(37)
    return ImuRecord(stamp, frame, v[0:4], v[4:13], v[13:16], v[16:25], v[25:28], v[28:37])


def _encode_navsatfix(r: NavSatFixRecord) -> bytes:
    return ENCAPSULATION + _stamped_layout("navsatfix", r.frame_id).pack(
        *_split_ns(r.stamp_ns), *_string_args(r.frame_id), r.status, r.service,
        r.latitude, r.longitude, r.altitude, *r.position_covariance, r.position_covariance_type)


def _decode_navsatfix(data: bytes) -> NavSatFixRecord:
    reader = _Reader(data)
    stamp, frame = reader.time_ns(), reader.string()
    status, service = reader.scalar("b", 1), reader.scalar("H", 2)
    v = reader.doubles(12)
    return NavSatFixRecord(stamp, frame, status, service, v[0], v[1], v[2], v[3:12],
                           reader.scalar("B", 1))


def _encode_fluid_pressure(r: FluidPressureRecord) -> bytes:
    return ENCAPSULATION + _stamped_layout("fluidpressure", r.frame_id).pack(
        *_split_ns(r.stamp_ns), *_string_args(r.frame_id), r.fluid_pressure, r.variance)


def _decode_fluid_pressure(data: bytes) -> FluidPressureRecord:
    reader = _Reader(data)
    stamp, frame = reader.time_ns(), reader.string()
    pressure, variance = reader.doubles(2)
    return FluidPressureRecord(stamp, frame, pressure, variance)


@lru_cache(maxsize=16)
def _reference_layout(frame_id: str, joint_names: tuple) -> struct.Struct:
    layout = _Layout()
    layout.time()
    layout.string(frame_id)
    layout.u32()  # joint_names
    for name in joint_names:
        layout.string(name)
    layout.u32()  # points: one
    layout.u32()  # transforms: one
    layout.doubles(7)
    layout.u32()  # velocities: one
    layout.doubles(6)
    layout.u32()  # accelerations: one
    layout.doubles(6)
    layout.time()  # time_from_start
    return layout.build()


def _encode_reference(r: ReferenceRecord) -> bytes:
    names = [arg for name in r.joint_names for arg in _string_args(name)]
    return ENCAPSULATION + _reference_layout(r.frame_id, tuple(r.joint_names)).pack(
        *_split_ns(r.stamp_ns), *_string_args(r.frame_id), len(r.joint_names), *names,
        1, 1, *r.translation, *r.rotation, 1, *r.velocity, 1, *r.acceleration,
        *_split_ns(r.time_from_start_ns))


def _decode_reference(data: bytes) -> ReferenceRecord:
    reader = _Reader(data)
    stamp, frame = reader.time_ns(), reader.string()
    names = tuple(reader.string() for _ in range(reader.count(5)))
    if reader.count(4 * 4) < 1:
        raise ValueError("reference has no trajectory point")
    transforms = [reader.doubles(7) for _ in range(reader.count(56))]
    velocities = [reader.doubles(6) for _ in range(reader.count(48))]
    accelerations = [reader.doubles(6) for _ in range(reader.count(48))]
    time_from_start = reader.time_ns()
    if not transforms:
        raise ValueError("reference point has no transform")
    zero = (0.0,) * 6
    t = transforms[0]
    return ReferenceRecord(stamp, frame, names, t[0:3], t[3:7],
                           velocities[0] if velocities else zero,
                           accelerations[0] if accelerations else zero, time_from_start)


@lru_cache(maxsize=16)
def _joint_state_layout(frame_id: str, names: tuple, sizes: tuple) -> struct.Struct:
    layout = _Layout()
    layout.time()
    layout.string(frame_id)
    layout.u32()  # name
    for name in names:
        layout.string(name)
    for size in sizes:  # position, velocity, effort
        layout.u32()
        if size:
            layout.doubles(size)
    return layout.build()


def _encode_joint_state(r: JointStateRecord) -> bytes:
    names = [arg for name in r.name for arg in _string_args(name)]
    sizes = (len(r.position), len(r.velocity), len(r.effort))
    fmt = _joint_state_layout(r.frame_id, tuple(r.name), sizes)
    return ENCAPSULATION + fmt.pack(
        *_split_ns(r.stamp_ns), *_string_args(r.frame_id), len(r.name), *names,
        sizes[0], *r.position, sizes[1], *r.velocity, sizes[2], *r.effort)


def _decode_joint_state(data: bytes) -> JointStateRecord:
    reader = _Reader(data)
    stamp, frame = reader.time_ns(), reader.string()
    names = tuple(reader.string() for _ in range(reader.count(5)))
    position = reader.doubles(reader.count(8))
    velocity = reader.doubles(reader.count(8))
    effort = reader.doubles(reader.count(8))
    return JointStateRecord(stamp, frame, names, position, velocity, effort)


CLOCK = Codec("rosgraph_msgs/msg/Clock", ClockRecord, _encode_clock, _decode_clock)
ODOMETRY = Codec("nav_msgs/msg/Odometry", OdometryRecord, _encode_odometry, _decode_odometry)
ACCEL = Codec("geometry_msgs/msg/AccelStamped", AccelRecord, _encode_accel, _decode_accel)
VECTOR3 = Codec("geometry_msgs/msg/Vector3Stamped", Vector3Record, _encode_vector3,
                _decode_vector3)
IMU = Codec("sensor_msgs/msg/Imu", ImuRecord, _encode_imu, _decode_imu)
NAVSATFIX = Codec("sensor_msgs/msg/NavSatFix", NavSatFixRecord, _encode_navsatfix,
                  _decode_navsatfix)
FLUID_PRESSURE = Codec("sensor_msgs/msg/FluidPressure", FluidPressureRecord,
                       _encode_fluid_pressure, _decode_fluid_pressure)
REFERENCE = Codec("trajectory_msgs/msg/MultiDOFJointTrajectory", ReferenceRecord,
                  _encode_reference, _decode_reference)
JOINT_STATE = Codec("sensor_msgs/msg/JointState", JointStateRecord, _encode_joint_state,
                    _decode_joint_state)

#: Codec by ROS type name.
CODECS = {codec.type_name: codec for codec in (
    CLOCK, ODOMETRY, ACCEL, VECTOR3, IMU, NAVSATFIX, FLUID_PRESSURE, REFERENCE, JOINT_STATE)}


def header_stamp_ns(data: bytes) -> int | None:
    """The stamp a message's bytes begin with, ns: the ``header.stamp`` of a type whose
    first field is a ``std_msgs/Header``, or the time of a ``rosgraph_msgs/Clock``
    (both start with a ``builtin_interfaces/Time``); ``None`` if too short."""
    if len(data) < _HEADER_SIZE + _TIME.size or data[1] != 1:
        return None
    sec, nanosec = _TIME.unpack_from(data, _HEADER_SIZE)
    return sec * _NS_PER_S + nanosec
