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

"""The estimator: a Kalman filter on GPS, IMU and gyro; velocity is never measured.

Subscribes to ``gps/fix``, ``imu/data``, ``gyro/data`` and ``rotor_cmd``;
publishes ``estimate/odom`` (``nav_msgs/Odometry`` with the pose and twist
covariance) once per tick. For tick ``t_k`` it waits for the measurements due
at ``t_k`` (it knows the shared sensor rates, which are fixed while running)
and, after tick 0, for the command stamped ``t_{k−1}``, applied since; then it
predicts, updates in a fixed order (GPS, IMU orientation, IMU specific force,
gyro) and publishes. The result depends only on the data, never on the order
of arrival. It needs no ``/clock``: the command of one tick announces the
next, so a tick that brings no measurement is estimated as soon as it comes.
"""

from __future__ import annotations

from typing import Any

from .. import messages, wire
from ..core.configs import SENSORS, EstimatorConfig, estimator_config, tick_stamp_ns
from ..core.frames import quaternion_to_euler
from ..core.sensors import RateSchedule, fix_to_enu
from .base import QuadNode, run_node
from .lockstep import MAX_PENDING, TickInbox

class EstimatorNode(QuadNode):
    """Kalman filter node (see module docstring)."""

    ROLE = "estimator"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        c = self.config
        self.filter = c.make_filter()
        self.schedules = {name: RateSchedule(rate) for name, rate in c.rates_hz.items()}
        self.inbox = TickInbox(SENSORS)
        #: γ of each command by the stamp of the tick it answers (the first one wins,
        #: as in the plant); an invalid command counts as the last valid one.
        self.commands: dict[int, list[float]] = {}
        self.last_valid_gamma = [0.0] * 4
        self.counts.update(commands_invalid=0)
        self.tick = 0  # the next tick to estimate
        self._predicted = False  # the prediction to ``tick`` is done
        self._expected = self._due_at(0)

        self.publisher = self.advertise("estimate/odom")
        for sensor, topic in (("gps", "gps/fix"), ("imu", "imu/data"), ("gyro", "gyro/data")):
            self.listen(topic, lambda m, n=sensor: self._on_input(n, m))
        self.listen("rotor_cmd", self._on_command)
        self.get_logger().info(
            f"{self.values['filter']} filter at {1.0 / c.dt_s:g} Hz, specific force "
            f"{'used' if self.filter.use_specific_force else 'not used'}")

    def build(self, values: dict[str, Any]) -> EstimatorConfig:
        return estimator_config(values)

    def apply(self, config: EstimatorConfig) -> None:
        """Run-time changes retune the filter's noise; the estimate and its covariance carry on."""
        x, P = self.filter.x.copy(), self.filter.P.copy()
        self.config = config
        self.filter = config.make_filter(x)
        self.filter.reset(x, P)

    # --- inputs ------------------------------------------------------------------

    def tick_stamp_ns(self, tick: int) -> int:
        """Sim time of tick ``tick``, ns, as the plant stamps it."""
        c = self.config
        return tick_stamp_ns(tick, c.steps_per_tick, c.physics_dt_s)

    def _due_at(self, tick: int) -> tuple[str, ...]:
        """The sensors due at ``tick`` (asked once per tick, in order)."""
        t = self.tick_stamp_ns(tick) * 1e-9
        return tuple(name for name in SENSORS if self.schedules[name].due(t))

    def _on_input(self, sensor: str, msg: Any) -> None:
        if self.new_input(self.inbox, sensor, msg, self.publisher):
            self._process()

    def _on_command(self, msg: wire.JointStateRecord) -> None:
        # The plant applies the last valid command; so does the filter's prediction.
        try:
            self.last_valid_gamma = messages.parse_rotor_command(msg)
        except ValueError:
            self.counts["commands_invalid"] += 1
        if msg.stamp_ns < self.tick_stamp_ns(self.tick - 1) or msg.stamp_ns in self.commands:
            return  # for a tick predicted already, or a second one for its tick
        self.commands[msg.stamp_ns] = self.last_valid_gamma
        if len(self.commands) > MAX_PENDING:
            del self.commands[min(self.commands)]
        self._process()

    # --- one tick ------------------------------------------------------------------

    def _process(self) -> None:
        while True:
            stamp_ns = self.tick_stamp_ns(self.tick)
            if stamp_ns > self.config.final_stamp_ns:
                return  # the scenario is over: the command of its final tick moves nothing
            gamma = None
            if self.tick > 0:
                # The prediction needs only the command applied since the last tick,
                # so it runs as soon as that arrives, while the plant integrates and
                # the sensors sample: off the lockstep round's critical path.
                gamma = self.commands.get(self.tick_stamp_ns(self.tick - 1))
                if gamma is None:
                    return
                if not self._predicted:
                    self.filter.predict(gamma)
                    self._predicted = True
            if not all(self.inbox.has(name, stamp_ns) for name in self._expected):
                return
            self.follow_stamp(stamp_ns)
            record = self._update(stamp_ns, self._expected, gamma)
            self.inbox.finish(stamp_ns, record)
            self.commands.pop(self.tick_stamp_ns(self.tick - 1), None)
            self.tick += 1
            self._predicted = False
            self._expected = self._due_at(self.tick)
            self.publisher.publish(record)

    def _update(self, stamp_ns: int, expected: tuple[str, ...],
                gamma: list[float] | None) -> wire.OdometryRecord:
        f = self.filter
        if "gps" in expected:
            fix = self.inbox.take("gps", stamp_ns)
            enu = fix_to_enu(fix.latitude, fix.longitude, fix.altitude, self.config.datum)
            f.update_position(enu, fix.position_covariance)
        if "imu" in expected:
            imu = self.inbox.take("imu", stamp_ns)
            f.update_attitude(quaternion_to_euler(*imu.orientation), imu.orientation_covariance)
            if f.use_specific_force and gamma is not None:
                f.update_specific_force(imu.linear_acceleration, gamma,
                                        imu.linear_acceleration_covariance)
        if "gyro" in expected:
            gyro = self.inbox.take("gyro", stamp_ns)
            f.update_rates(gyro.angular_velocity, gyro.angular_velocity_covariance)
        return messages.odometry_from_state(f.x.tolist(), stamp_ns, f.P)


def main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros estimator``."""
    return run_node(EstimatorNode, EstimatorNode.ROLE, args)


if __name__ == "__main__":
    raise SystemExit(main())
