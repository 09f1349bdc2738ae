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

"""The three sensor nodes: ``gps``, ``imu`` and ``gyro``.

Each samples the ground truth at its own rate (the shared ``<sensor>_rate_hz``)
with its own noise and its own seeded random stream, and stamps the
measurement with the sim time of the truth it measured.
"""

from __future__ import annotations

from typing import Any

from .. import messages, wire
from ..core.params import VehicleParams, get_int
from ..core.rng import make_rng
from ..core.sensors import GpsParams, GpsSensor, GyroParams, GyroSensor, ImuParams, ImuSensor
from .base import STREAM_QOS, QuadNode, run_node
from .lockstep import TickInbox


class _SensorNode(QuadNode):
    """Common part: build the core sensor with a seeded stream; keep the stream on changes."""

    PARAMS: Any = None
    SENSOR: Any = None

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        params = self.config
        self.sensor = self.SENSOR(params, make_rng(get_int(self.values, "run_seed", minimum=0),
                                                   params.seed))
        # The truth is stamped with its tick: the sim time follows it (no /clock).
        self.follow_time = self.time_from_inputs()
        self.get_logger().info(f"{params}")

    def build(self, values: dict[str, Any]) -> Any:
        get_int(values, "run_seed", minimum=0)
        return self.PARAMS.from_params(values)

    def apply(self, config: Any) -> None:
        # New noise or rate from the next sample on; the random stream carries on.
        self.config = config
        self.sensor = self.SENSOR(config, self.sensor.rng)
        self.sensor.schedule.reset(self._last_time_s + 1e-9)

    _last_time_s = 0.0

    def _due(self, stamp_ns: int) -> bool:
        """Truth of the tick at ``stamp_ns`` arrived: follow its time, and say whether
        this sensor samples it."""
        self.follow_time(stamp_ns)
        t = stamp_ns * 1e-9
        self._last_time_s = t
        return self.sensor.due(t)


class GpsNode(_SensorNode):
    """``gps/fix``: ``sensor_msgs/NavSatFix`` around the map datum (WGS84)."""

    ROLE = "gps"
    PARAMS = GpsParams
    SENSOR = GpsSensor

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.publisher = self.advertise(wire.NAVSATFIX, "gps/fix", STREAM_QOS)
        self.listen(wire.ODOMETRY, "ground_truth/odom", self._on_truth, STREAM_QOS)

    def _on_truth(self, msg: wire.OdometryRecord) -> None:
        if self._due(msg.stamp_ns):
            self.publisher.publish(messages.navsatfix(self.sensor.measure(msg.position),
                                                      msg.stamp_ns))


class ImuNode(_SensorNode):
    """``imu/data``: orientation (as an AHRS gives it) and specific force, body frame."""

    ROLE = "imu"
    PARAMS = ImuParams
    SENSOR = ImuSensor

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.gravity_mps2 = VehicleParams.from_params(self.values).gravity_mps2
        self.inbox = TickInbox(("odom", "accel"))
        self.publisher = self.advertise(wire.IMU, "imu/data", STREAM_QOS)
        self.listen(wire.ODOMETRY, "ground_truth/odom", lambda m: self._on_input("odom", m),
                    STREAM_QOS)
        self.listen(wire.ACCEL, "ground_truth/accel", lambda m: self._on_input("accel", m),
                    STREAM_QOS)

    def _on_input(self, channel: str, msg: Any) -> None:
        stamp_ns = msg.stamp_ns
        self.inbox.put(channel, stamp_ns, msg)
        # Truth and acceleration of one tick arrive in either order.
        if self.inbox.has("odom", stamp_ns) and self.inbox.has("accel", stamp_ns):
            odom = self.inbox.take("odom", stamp_ns)
            accel = self.inbox.take("accel", stamp_ns).linear
            if self._due(stamp_ns):
                sample = self.sensor.measure(messages.state_from_odometry(odom), accel,
                                             self.gravity_mps2)
                self.publisher.publish(messages.imu_message(sample, stamp_ns))


class GyroNode(_SensorNode):
    """``gyro/data``: body angular rates as ``sensor_msgs/Imu`` (other fields unknown)."""

    ROLE = "gyro"
    PARAMS = GyroParams
    SENSOR = GyroSensor

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.publisher = self.advertise(wire.IMU, "gyro/data", STREAM_QOS)
        self.listen(wire.ODOMETRY, "ground_truth/odom", self._on_truth, STREAM_QOS)

    def _on_truth(self, msg: wire.OdometryRecord) -> None:
        if self._due(msg.stamp_ns):
            state = [0.0] * 9 + list(msg.angular)
            self.publisher.publish(messages.gyro_message(self.sensor.measure(state),
                                                         msg.stamp_ns))


def gps_main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros gps``."""
    return run_node(GpsNode, GpsNode.ROLE, args)


def imu_main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros imu``."""
    return run_node(ImuNode, ImuNode.ROLE, args)


def gyro_main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros gyro``."""
    return run_node(GyroNode, GyroNode.ROLE, args)
