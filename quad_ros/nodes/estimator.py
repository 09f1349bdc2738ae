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

Subscribes to ``gps/fix``, ``imu/data``, ``gyro/data`` and ``rotor_cmd`` (and
``/clock`` when some tick can come without a measurement); publishes
``estimate/odom`` (``nav_msgs/Odometry`` with the pose and twist covariance)
once per tick. For tick ``t_k`` it waits for the
measurements due at ``t_k`` (it knows the shared sensor rates) and, after tick
0, for the command applied since ``t_{k−1}``; then it predicts, updates in a
fixed order (GPS, IMU orientation, IMU specific force, gyro) and publishes.
The result depends only on the data, never on the order of arrival.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .. import messages, wire
from ..core.estimation import estimator_from_params
from ..core.frames import quaternion_to_euler
from ..core.params import VehicleParams, get_float, get_positive, get_vector
from ..core.sensors import GeodeticDatum, RateSchedule, every_tick_measured, fix_to_enu
from ..core.simulation import control_ratio, tick_stamp_ns
from .base import STREAM_QOS, QuadNode, run_node
from .lockstep import TickInbox

SENSORS = ("gps", "imu", "gyro")


@dataclass
class EstimatorConfig:
    """Everything the estimator node needs, from its parameters."""

    vehicle: VehicleParams
    dt_s: float
    steps_per_tick: int
    physics_dt_s: float
    values: dict
    initial_state: tuple[float, ...]
    rates_hz: dict
    datum: GeodeticDatum


class EstimatorNode(QuadNode):
    """Kalman filter node (see module docstring)."""

    ROLE = "estimator"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        c = self.config
        self.filter = estimator_from_params(c.vehicle, c.values, c.dt_s, c.initial_state)
        self.schedules = {name: RateSchedule(rate) for name, rate in c.rates_hz.items()}
        self.inbox = TickInbox(SENSORS)
        self.commands: list[list[float]] = []
        self.last_valid_gamma = [0.0] * 4
        self.ticks_done = 0
        self._predicted = False  # the prediction to tick ``ticks_done`` is done
        self.expected: dict[int, tuple[str, ...]] = {}
        self._ticks_known = 0  # ticks 0 … _ticks_known − 1 are in the inbox or done

        self.publisher = self.advertise(wire.ODOMETRY, "estimate/odom", STREAM_QOS)
        if every_tick_measured(c.rates_hz.values(), 1.0 / c.dt_s):
            # Some sensor is due at every tick: the measurements show the ticks,
            # and /clock would be one more delivery a tick.
            self.follow_time = self.time_from_inputs()
        else:
            self.follow_time = lambda _stamp_ns: None
            self.listen_clock(self._on_clock)
        self.listen(wire.NAVSATFIX, "gps/fix", lambda m: self._on_input("gps", m), STREAM_QOS)
        self.listen(wire.IMU, "imu/data", lambda m: self._on_input("imu", m), STREAM_QOS)
        self.listen(wire.IMU, "gyro/data", lambda m: self._on_input("gyro", m), STREAM_QOS)
        self.listen(wire.FLOAT64_ARRAY, "rotor_cmd", self._on_command, STREAM_QOS)
        self.get_logger().info(
            f"{self.values['filter']} filter at {1.0 / c.dt_s:g} Hz, specific force "
            f"{'used' if self.filter.use_specific_force else 'not used'}")

    def build(self, values: dict[str, Any]) -> EstimatorConfig:
        vehicle = VehicleParams.from_params(values)
        physics_rate = get_positive(values, "physics_rate_hz")
        control_rate = get_positive(values, "control_rate_hz")
        steps = control_ratio(physics_rate, control_rate)
        dt = steps / physics_rate
        initial_state = get_vector(values, "initial_state", 12)
        estimator_from_params(vehicle, values, dt, initial_state)  # validates the filter keys
        return EstimatorConfig(
            vehicle=vehicle, dt_s=dt, steps_per_tick=steps, physics_dt_s=1.0 / physics_rate,
            values=dict(values), initial_state=initial_state,
            rates_hz={name: get_positive(values, f"{name}_rate_hz") for name in SENSORS},
            datum=GeodeticDatum(
                latitude_deg=get_float(values, "map_datum.latitude_deg", minimum=-90, maximum=90),
                longitude_deg=get_float(values, "map_datum.longitude_deg", minimum=-180,
                                        maximum=180),
                altitude_m=get_float(values, "map_datum.altitude_m")))

    def apply(self, config: EstimatorConfig) -> None:
        """Run-time changes retune the filter's noise; the estimate and its covariance carry on."""
        x, P = self.filter.x.copy(), self.filter.P.copy()
        self.config = config
        self.filter = estimator_from_params(config.vehicle, config.values, config.dt_s, x)
        self.filter.reset(x, P)

    # --- inputs ------------------------------------------------------------------

    def tick_stamp_ns(self, tick: int) -> int:
        """Sim time of tick ``tick``, ns, as the plant stamps it."""
        c = self.config
        return tick_stamp_ns(tick, c.steps_per_tick, c.physics_dt_s)

    def _discover(self, stamp_ns: int) -> None:
        """Every tick up to ``stamp_ns`` exists: wait for what each one brings."""
        c = self.config
        tick = round(stamp_ns * 1e-9 / (c.steps_per_tick * c.physics_dt_s))
        if self.tick_stamp_ns(tick) != stamp_ns or tick - self._ticks_known > 100_000:
            return  # not a tick of this graph
        while self._ticks_known <= tick:
            t_ns = self.tick_stamp_ns(self._ticks_known)
            t = t_ns * 1e-9
            self.expected[t_ns] = tuple(n for n in SENSORS if self.schedules[n].due(t))
            self.inbox.add_tick(t_ns)
            self._ticks_known += 1

    def _on_clock(self, msg: wire.ClockRecord) -> None:
        self._discover(msg.stamp_ns)
        self._process()

    def _on_input(self, sensor: str, msg: Any) -> None:
        self.follow_time(msg.stamp_ns)
        self._discover(msg.stamp_ns)
        self.inbox.put(sensor, msg.stamp_ns, msg)
        self._process()

    def _on_command(self, msg: wire.ArrayRecord) -> None:
        # The plant applies the last valid command; so does the filter's prediction.
        try:
            self.last_valid_gamma = messages.parse_rotor_command(msg)
        except ValueError:
            pass
        self.commands.append(self.last_valid_gamma)
        self._process()

    # --- one tick ------------------------------------------------------------------

    def _process(self) -> None:
        while True:
            self._predict_early()
            stamp_ns = self.inbox.head()
            if stamp_ns is None:
                return
            expected = self.expected[stamp_ns]
            if not all(self.inbox.has(name, stamp_ns) for name in expected):
                return
            if self.ticks_done > 0 and not self._predicted:
                return
            gamma = self.commands[self.ticks_done - 1] if self.ticks_done > 0 else None
            self._update(stamp_ns, expected, gamma)
            self.inbox.finish_head()
            del self.expected[stamp_ns]
            self.ticks_done += 1
            self._predicted = False

    def _predict_early(self) -> None:
        # The prediction to the next tick needs only the command applied since this
        # one, so it runs as soon as that arrives, while the plant integrates and the
        # sensors sample: off the lockstep round's critical path. Same operations in
        # the same order as predicting when the measurements come.
        if (not self._predicted and self.ticks_done > 0
                and len(self.commands) >= self.ticks_done):
            self.filter.predict(self.commands[self.ticks_done - 1])
            self._predicted = True

    def _update(self, stamp_ns: int, expected: tuple[str, ...], gamma: list[float] | None) -> None:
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
        self.publisher.publish(messages.odometry_from_state(f.x.tolist(), stamp_ns, f.P))


def main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros estimator``."""
    return run_node(EstimatorNode, EstimatorNode.ROLE, args)


if __name__ == "__main__":
    raise SystemExit(main())
