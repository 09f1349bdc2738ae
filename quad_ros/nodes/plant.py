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

"""The plant: the simulated vehicle, the wind, and the sim-time authority.

Publishes ``/clock``, ``ground_truth/odom``, ``ground_truth/accel`` (world
acceleration, what the IMU model needs) and ``wind`` at every control tick;
subscribes to ``rotor_cmd``.

Lockstep (``lockstep: true``, the default): after publishing tick ``t_k`` the
plant waits for one ``rotor_cmd`` and only then integrates to ``t_{k+1}``, so a
run goes as fast as the graph answers and is deterministic. Real time
(``lockstep: false``): a wall-clock timer steps the plant at
``control_rate_hz × realtime_factor`` with the latest command.

A command with NaN, an infinity or the wrong length is refused with one
rate-limited error line; the plant keeps its last valid command (and, in
lockstep, still counts the tick as answered so the graph goes on).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Any, Callable

from rclpy.clock import Clock, ClockType
from std_msgs.msg import Empty

from .. import messages, wire
from ..core.linearize import hover_trim, linear_dynamics
from ..core.model import Quadcopter
from ..core.params import VehicleParams, get_bool, get_float, get_int, get_str, get_vector
from ..core.rng import make_rng
from ..core.simulation import control_ratio, tick_stamp_ns
from ..core.wind import WindModel, WindParams
from .base import (COMMAND_QOS, STREAM_QOS, QuadNode, drop_clock_subscription, run_node,
                   sim_time_setter)


@dataclass
class PlantConfig:
    """What the plant node runs with, built from its parameters."""

    vehicle: VehicleParams
    physics_dt_s: float
    steps_per_tick: int
    model: str
    initial_state: tuple[float, ...]
    wind: WindParams
    seed: int
    lockstep: bool
    realtime_factor: float
    duration_s: float
    autostart: bool
    start_delay_s: float
    own_clock: bool


class PlantNode(QuadNode):
    """The vehicle and its environment (see module docstring)."""

    ROLE = "plant"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        c = self.config
        self.plant = self._make_plant(c)
        self.wind = WindModel(c.wind, make_rng(c.seed, c.wind.seed))
        self.gamma = [0.0] * 4  # rotors off until the first command
        self.commands_received = 0
        self._published_tick = -1
        self.tick_wall_s: list[float] = []  # when each tick went out (the bench reads it)
        self._shared_clock_ns = -1
        self.tick = 0
        self.started = False
        self.finished = False
        self.on_finished: Callable[[], None] | None = None
        self.rejected_commands = 0

        self.clock_pub = self.advertise(wire.CLOCK, "/clock", STREAM_QOS)
        self.odom_pub = self.advertise(wire.ODOMETRY, "ground_truth/odom", STREAM_QOS)
        self.accel_pub = self.advertise(wire.ACCEL, "ground_truth/accel", STREAM_QOS)
        self.wind_pub = self.advertise(wire.VECTOR3, "wind", STREAM_QOS)
        self.command_sub = self.listen(wire.FLOAT64_ARRAY, "rotor_cmd", self._on_command,
                                       COMMAND_QOS)
        self.create_subscription(Empty, "~/start", lambda _msg: self.start(), STREAM_QOS)
        self._set_time = None
        if not c.own_clock:
            # Several vehicles: a shared clock node publishes /clock once every
            # vehicle has answered; this plant publishes its tick when it comes.
            self.listen_clock(self._on_shared_clock)
        elif self.bus is None:
            # The sim-time authority sets its own time rather than hearing its
            # /clock back through the middleware.
            drop_clock_subscription(self)
            self._set_time = sim_time_setter(self)

        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = None
        self._start_retry = None
        if c.autostart:
            self._start_timer = self.create_timer(c.start_delay_s, self._autostart, clock=self._wall)
        self.get_logger().info(
            f"{c.model} model, {'lockstep' if c.lockstep else f'real time x{c.realtime_factor:g}'}, "
            f"physics {1.0 / c.physics_dt_s:g} Hz, {c.steps_per_tick} steps per tick, "
            f"wind {'on' if c.wind.enabled else 'off'}")

    # --- parameters ------------------------------------------------------------

    def build(self, values: dict[str, Any]) -> PlantConfig:
        """Validate the plant's parameters into a :class:`PlantConfig`."""
        physics_rate = get_float(values, "physics_rate_hz", minimum=0.0, exclusive_minimum=True)
        control_rate = get_float(values, "control_rate_hz", minimum=0.0, exclusive_minimum=True)
        return PlantConfig(
            vehicle=VehicleParams.from_params(values),
            physics_dt_s=1.0 / physics_rate,
            steps_per_tick=control_ratio(physics_rate, control_rate),
            model=get_str(values, "model", choices=("nonlinear", "linear")),
            initial_state=get_vector(values, "initial_state", 12),
            wind=WindParams.from_params(values),
            seed=get_int(values, "run_seed", minimum=0),
            lockstep=get_bool(values, "lockstep"),
            realtime_factor=get_float(values, "realtime_factor", minimum=0.0,
                                      exclusive_minimum=True),
            duration_s=get_float(values, "scenario.duration_s", minimum=0.0),
            autostart=get_bool(values, "autostart"),
            start_delay_s=get_float(values, "start_delay_s", minimum=0.0),
            own_clock=get_str(values, "clock", choices=("own", "follow")) == "own",
        )

    def apply(self, config: PlantConfig) -> None:
        """Run-time changes: the wind and the pacing take effect at the next tick;
        the vehicle constants too (the state carries on)."""
        old = self.config
        self.config = config
        self.plant.params = config.vehicle
        if config.wind != old.wind:
            self.wind = WindModel(config.wind, make_rng(config.seed, config.wind.seed))
        if self._timer is not None and config.realtime_factor != old.realtime_factor:
            self._restart_realtime_timer()

    @staticmethod
    def _make_plant(c: PlantConfig) -> Quadcopter:
        dynamics = None
        if c.model == "linear":
            x0, u0 = hover_trim(c.vehicle, c.initial_state[0:3])
            dynamics = linear_dynamics(c.vehicle, x0, u0)
        return Quadcopter(c.vehicle, c.initial_state, dynamics)

    # --- running ---------------------------------------------------------------

    def _autostart(self) -> None:
        self.destroy_timer(self._start_timer)
        self.start()

    def start(self) -> None:
        """Publish tick 0 (lockstep) or start the wall-clock timer (real time).

        In lockstep over the middleware, tick 0 waits until a ``rotor_cmd``
        publisher is matched: the command that answers it must not be lost.
        """
        if self.started:
            return
        if (self.config.lockstep and self.command_sub is not None
                and self.command_sub.get_publisher_count() == 0):
            if self._start_retry is None:
                self._start_retry = self.create_timer(0.01, self._retry_start, clock=self._wall)
            return
        if self._start_retry is not None:
            self.destroy_timer(self._start_retry)
            self._start_retry = None
        self.started = True
        if self.config.own_clock:
            self._publish_tick()
        else:
            self._publish_if_ticked()
        if not self.config.lockstep:
            self._restart_realtime_timer()

    def _retry_start(self) -> None:
        if self.command_sub.get_publisher_count() > 0:
            self.start()

    def _restart_realtime_timer(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        period = self.config.physics_dt_s * self.config.steps_per_tick / self.config.realtime_factor
        self._timer = self.create_timer(period, self._advance, clock=self._wall)

    def time_ns(self) -> int:
        """Sim time of the current tick, integer nanoseconds."""
        c = self.config
        return tick_stamp_ns(self.tick, c.steps_per_tick, c.physics_dt_s)

    def _on_shared_clock(self, msg: wire.ClockRecord) -> None:
        # The shared tick and this plant's own step may arrive in either order.
        self._shared_clock_ns = msg.stamp_ns
        self._publish_if_ticked()

    def _publish_if_ticked(self) -> None:
        if (self.started and self._shared_clock_ns == self.time_ns()
                and self._published_tick < self.tick):
            self._publish_tick()

    def _publish_tick(self) -> None:
        self._published_tick = self.tick
        self.tick_wall_s.append(time.perf_counter())
        stamp = self.time_ns()
        t = self.plant.time_s
        # The truth first: the sensors, and after them the estimator and the
        # controller, are the lockstep round's critical path; the /clock tick's
        # readers (reference, the nodes' sim time, the recorder) can come after.
        self.odom_pub.publish(messages.odometry_from_state(self.plant.state, stamp))
        self.accel_pub.publish(messages.accel_stamped(self.plant.acceleration_mps2, stamp))
        if self.config.own_clock:
            if self._set_time is not None:
                self._set_time(stamp)
            self.clock_pub.publish(messages.clock_message(stamp))
        self.wind_pub.publish(messages.vector3_stamped(self._wind_at(t) or (0.0, 0.0, 0.0), stamp))

    def _wind_at(self, t_s: float):
        # Without wind the plant has no air model (the course template, Q1–Q3).
        return self.wind.velocity(t_s) if self.config.wind.enabled else None

    def _on_command(self, msg: wire.ArrayRecord) -> None:
        self.commands_received += 1
        try:
            self.gamma = messages.parse_rotor_command(msg)
        except ValueError as error:
            self.rejected_commands += 1
            self.get_logger().error(f"{error}; keeping the last valid command",
                                    throttle_duration_sec=1.0)
        if self.config.lockstep and self.started and not self.finished:
            self._advance()

    def _advance(self) -> None:
        """Integrate one control period with the current command, then publish the tick."""
        if self.finished:
            return
        c = self.config
        self.plant.advance(self.gamma, c.physics_dt_s, c.steps_per_tick,
                           self.wind.velocity if c.wind.enabled else None)
        self.tick += 1
        if c.own_clock:
            self._publish_tick()
        else:
            self._publish_if_ticked()
        if c.duration_s > 0.0 and self.plant.time_s >= c.duration_s - 0.5 * c.physics_dt_s:
            self.finished = True
            if self._timer is not None:
                self.destroy_timer(self._timer)
                self._timer = None
            self.get_logger().info(f"scenario complete at t = {self.plant.time_s:.3f} s")
            if self.on_finished is not None:
                self.on_finished()


def main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros plant``."""
    return run_node(PlantNode, PlantNode.ROLE, args)


if __name__ == "__main__":
    raise SystemExit(main())
