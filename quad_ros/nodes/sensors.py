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
measurement with the sim time of the truth it measured. It acts on each tick
once; the truth of a tick offered again gets the same measurement again
(:mod:`quad_ros.nodes.lockstep`). The faults of its ``faults.*`` parameters
(:mod:`quad_ros.core.faults`) act on what it sends; in an outage it still
answers each tick it is due at, with a message flagged invalid.
"""

from __future__ import annotations

from typing import Any

from quad_ros.ros import conversions, codecs
from quad_ros.core.configs import SENSOR_MODELS, SensorConfig, sensor_config
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.params.getters import get_int
from quad_ros.nodes.base import QuadNode, run_node
from quad_ros.nodes.lockstep import TickInbox


class _SensorNode(QuadNode):
    """Common part: a core sensor with a seeded stream behind its faults, fed by
    the truth of each tick.

    Subclasses set ``TOPIC`` (what they publish), ``INPUTS`` (the truth topics a
    sample needs, by channel name) and implement ``sample(inputs, stamp_ns)``,
    returning the message record.
    """

    TOPIC = ""
    INPUTS: dict[str, str] = {"odom": "ground_truth/odom"}

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.sensor = self.config.make_sensor(get_int(self.values, "run_seed", minimum=0))
        self.inbox = TickInbox(self.INPUTS)
        self.publisher = self.advertise(self.TOPIC)
        for channel, topic in self.INPUTS.items():
            self.listen(topic, lambda m, c=channel: self._on_input(c, m))
        self.get_logger().info(f"{self.config.params}; {self.config.faults.describe()}")

    def build(self, values: dict[str, Any]) -> SensorConfig:
        get_int(values, "run_seed", minimum=0)
        return sensor_config(self.ROLE, values)

    def apply(self, config: SensorConfig) -> None:
        # New noise, rate or faults from the next sample on; the random streams
        # carry on, and so does the sample a stuck sensor holds.
        self.config = config
        model = SENSOR_MODELS[self.ROLE][1]
        self.sensor = self.sensor.reconfigured(model(config.params, self.sensor.rng),
                                               config.faults)
        self.sensor.schedule.reset(self.inbox.done_ns * 1e-9 + 1e-9)
        self.get_logger().info(config.faults.describe())

    def _on_input(self, channel: str, msg: Any) -> None:
        stamp_ns = msg.stamp_ns
        if not (self.new_input(self.inbox, channel, msg, self.publisher)
                and all(self.inbox.has(c, stamp_ns) for c in self.INPUTS)):
            return
        self.follow_stamp(stamp_ns)
        inputs = {c: self.inbox.take(c, stamp_ns) for c in self.INPUTS}
        record = self.sample(inputs, stamp_ns) if self.sensor.due(stamp_ns * 1e-9) else None
        self.inbox.finish(stamp_ns, record)
        if record is not None:
            self.publisher.publish(record)

    def sample(self, inputs: dict[str, Any], stamp_ns: int) -> Any:
        """The measurement of this tick's truth (the sensor is due)."""
        raise NotImplementedError


class GpsNode(_SensorNode):
    """``gps/fix``: ``sensor_msgs/NavSatFix`` around the map datum (WGS84)."""

    ROLE = "gps"
    TOPIC = "gps/fix"

    def sample(self, inputs: dict[str, Any], stamp_ns: int) -> codecs.NavSatFixRecord:
        return conversions.navsatfix(self.sensor.measure(inputs["odom"].position), stamp_ns)


class ImuNode(_SensorNode):
    """``imu/data``: orientation (as an AHRS gives it) and specific force, body frame."""

    ROLE = "imu"
    TOPIC = "imu/data"
    # Truth and acceleration of one tick arrive in either order.
    INPUTS = {"odom": "ground_truth/odom", "accel": "ground_truth/accel"}

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.gravity_mps2 = VehicleParams.from_params(self.values).gravity_mps2

    def sample(self, inputs: dict[str, Any], stamp_ns: int) -> codecs.ImuRecord:
        state = conversions.state_from_odometry(inputs["odom"])
        sample = self.sensor.measure(state, inputs["accel"].linear, self.gravity_mps2)
        return conversions.imu_message(sample, stamp_ns)


class GyroNode(_SensorNode):
    """``gyro/data``: body angular rates as ``sensor_msgs/Imu`` (other fields unknown)."""

    ROLE = "gyro"
    TOPIC = "gyro/data"

    def sample(self, inputs: dict[str, Any], stamp_ns: int) -> codecs.ImuRecord:
        state = [0.0] * 9 + list(inputs["odom"].angular)
        return conversions.gyro_message(self.sensor.measure(state), stamp_ns)


def gps_main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros gps``."""
    return run_node(GpsNode, GpsNode.ROLE, args)


def imu_main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros imu``."""
    return run_node(ImuNode, ImuNode.ROLE, args)


def gyro_main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros gyro``."""
    return run_node(GyroNode, GyroNode.ROLE, args)
