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
acceleration, what the IMU model needs, under the wind ``wind`` shows) and
``wind`` at every control tick, and ``ground_truth/touchdown`` with the tick
that follows each contact with the ground (the world velocity at impact,
stamped with the instant of contact, found within the physics step:
:func:`quad_ros.core.vehicle.model.contact_in_step`); subscribes to ``rotor_cmd``
(``sensor_msgs/JointState``, rotor speeds, stamped with the tick it answers).
``~/start`` (``std_srvs/Trigger``) starts it; with ``autostart`` it starts by
itself once a command publisher and a reader of the ground truth are connected.

Lockstep (``lockstep: true``, the default): after publishing tick ``t_k`` the
plant waits for the command stamped ``t_k`` and only then integrates to
``t_{k+1}``, so a run goes as fast as the graph answers and is deterministic.
A command for another tick, or a second one for the same tick, is dropped,
counted and logged (rate-limited), and so is one from a publisher that is not
the graph's (:mod:`quad_ros.ros.provenance`). When no command comes within
``tick_timeout_s`` of wall time, the tick is offered again: a late joiner or a
lost message costs time, never a stall (docs/interface.md, "Time and lockstep").
Real time (``lockstep: false``): a wall-clock timer steps the plant at
``control_rate_hz × realtime_factor`` with the latest valid command, whatever its stamp
and whoever sent it.

A command with NaN, an infinity, a negative speed or the wrong names or length
is refused with one rate-limited error line and counted; the plant keeps its
last valid command (and, in lockstep, the tick counts as answered, so the
graph goes on).
"""

from __future__ import annotations

import time
from typing import Any, Callable

from nav_msgs.msg import Path
from std_srvs.srv import Trigger

from quad_ros.ros import conversions, registry, codecs
from quad_ros.core.vehicle.plant import PlantConfig, plant_config
from quad_ros.core.timing import contact_stamp_ns, tick_stamp_ns
from quad_ros.core.rng import make_rng
from quad_ros.core.vehicle.wind import WindModel
from quad_ros.nodes.base import QuadNode, run_node
from quad_ros.ros.domain import graph_on_domain
from quad_ros.ros.qos import LATCHED_QOS

#: Wall seconds between two looks at whether the graph is connected (autostart).
READY_POLL_S = 0.05
#: Wall seconds autostart waits for the default graph's readers once a command
#: publisher is there (a user's graph may have fewer).
AUTOSTART_WAIT_S = 5.0
#: Ticks one real-time timer event may step to catch up with the wall clock: a
#: late event steps what it missed, a machine too slow for the pace falls behind.
MAX_CATCH_UP_TICKS = 10


class PlantNode(QuadNode):
    """The vehicle and its environment (see module docstring)."""

    ROLE = "plant"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        c = self.config
        self.plant = c.make_vehicle()
        self.wind = WindModel(c.wind, make_rng(c.seed, c.wind.seed))
        self.gamma = [0.0] * 4  # rotors off until the first command
        self.counts.update(commands_accepted=0, commands_invalid=0, commands_stale=0,
                           commands_duplicate=0, ticks_offered_again=0)
        self.tick = 0
        self._published_tick = -1
        self._answered_ns = -1  # stamp of the last tick whose command was taken
        self._tick_messages: list[tuple[Any, Any]] = []  # what the tick went out with
        self._published_wall_s = 0.0
        self.tick_wall_s: list[float] = []  # when each tick went out (the bench reads it)
        self._shared_clock_ns = -1
        self.started = False
        self.finished = False
        self.on_finished: Callable[[], None] | None = None

        self.clock_pub = self.advertise("/clock") if c.own_clock else None
        self.odom_pub = self.advertise("ground_truth/odom")
        self.accel_pub = self.advertise("ground_truth/accel")
        self.wind_pub = self.advertise("wind")
        self.touchdown_pub = self.advertise("ground_truth/touchdown")
        # In real time the plant takes anyone's command (``ros2 topic pub``), by design.
        self.command_sub = self.listen("rotor_cmd", self._on_command,
                                       foreign_ok=lambda: not self.config.lockstep,
                                       on_foreign=self._count_foreign_command)
        if not c.own_clock:
            # Several vehicles: a shared clock node publishes /clock once every
            # vehicle has answered; this plant publishes its tick when it comes.
            self.listen("/clock", self._on_shared_clock)
        self.create_service(Trigger, "~/start", self._on_start)
        #: When the scenario ends, s: its duration, or the planned path's end.
        self.end_s = c.duration_s
        if c.duration_s == 0.0:
            endpoint = self._endpoint(self.entry.subscribes, "path")
            self.create_subscription(Path, endpoint.topic, self._on_path, LATCHED_QOS)

        self._timer = None
        self._ready_timer = None
        if c.autostart:
            self._ready_since = 0.0
            self._ready_timer = self.create_timer(READY_POLL_S, self._start_when_ready,
                                                  clock=self._wall)
        self._watch = self.create_timer(c.tick_timeout_s, self._offer_again_if_stuck,
                                        clock=self._wall)
        self.get_logger().info(
            f"{c.model} model, "
            f"{'lockstep' if c.lockstep else f'real time x{c.realtime_factor:g}'}, "
            f"physics {1.0 / c.physics_dt_s:g} Hz, {c.steps_per_tick} steps per tick, "
            f"wind {'on' if c.wind.enabled else 'off'}")

    # --- parameters ------------------------------------------------------------

    def build(self, values: dict[str, Any]) -> PlantConfig:
        """Validate the plant's parameters into a :class:`PlantConfig`."""
        return plant_config(values)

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
        if config.tick_timeout_s != old.tick_timeout_s:
            self.destroy_timer(self._watch)
            self._watch = self.create_timer(config.tick_timeout_s, self._offer_again_if_stuck,
                                            clock=self._wall)

    # --- starting --------------------------------------------------------------

    def _on_path(self, msg: Path) -> None:
        if msg.poses:
            stamp = msg.poses[-1].header.stamp
            self.end_s = stamp.sec + stamp.nanosec * 1e-9
            self.get_logger().info(f"the planned path ends at t = {self.end_s:.3f} s")

    def _on_start(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = not self.started
        self.start()
        response.message = "started" if response.success else "already started"
        return response

    def _start_when_ready(self) -> None:
        """Autostart: tick 0 goes out once a command publisher is connected and every
        reader the default graph has of this plant's topics; after AUTOSTART_WAIT_S
        with a command publisher, whatever has connected. A node that comes later
        gets the tick when it is offered again."""
        if self.command_sub.get_publisher_count() == 0:
            return
        self._ready_since = self._ready_since or time.perf_counter()
        missing = self.unmatched_publishers()
        if missing and time.perf_counter() - self._ready_since < AUTOSTART_WAIT_S:
            return
        if missing:
            self.get_logger().warning(f"starting with readers missing: {', '.join(missing)}")
        self.start()

    def start(self) -> None:
        """Publish tick 0 (lockstep) or start the wall-clock timer (real time)."""
        if self._ready_timer is not None:
            self.destroy_timer(self._ready_timer)
            self._ready_timer = None
        if self.started:
            return
        self.started = True
        self.get_logger().info("started")
        if self.config.own_clock:
            self._publish_tick()
        else:
            self._publish_if_ticked()
        if not self.config.lockstep:
            self._restart_realtime_timer()

    def _restart_realtime_timer(self) -> None:
        if self._timer is not None:
            self.destroy_timer(self._timer)
        period = self.config.physics_dt_s * self.config.steps_per_tick / self.config.realtime_factor
        self._paced_from = (time.perf_counter(), self.tick, period)
        self._timer = self.create_timer(period, self._advance_in_real_time, clock=self._wall)

    def _advance_in_real_time(self) -> None:
        """Real-time timer: step every tick the wall clock has come to since the pace
        was set. A timer event that came late (a busy machine) would otherwise lose
        its ticks, and sim time would fall behind the wall clock for good."""
        since_s, since_tick, period_s = self._paced_from
        due = since_tick + int((time.perf_counter() - since_s) / period_s)
        for _ in range(min(due - self.tick, MAX_CATCH_UP_TICKS)):
            if self.finished:
                return
            self._advance()

    # --- ticks -----------------------------------------------------------------

    def time_ns(self) -> int:
        """Sim time of the current tick, integer nanoseconds."""
        c = self.config
        return tick_stamp_ns(self.tick, c.steps_per_tick, c.physics_dt_s)

    def _on_shared_clock(self, msg: codecs.ClockRecord) -> None:
        # The shared tick and this plant's own step may arrive in either order.
        self.follow_stamp(msg.stamp_ns)
        self._shared_clock_ns = msg.stamp_ns
        self._publish_if_ticked()

    def _publish_if_ticked(self) -> None:
        if (self.started and self._shared_clock_ns == self.time_ns()
                and self._published_tick < self.tick):
            self._publish_tick()

    def _publish_tick(self) -> None:
        self._published_tick = self.tick
        self._published_wall_s = time.perf_counter()
        self.tick_wall_s.append(self._published_wall_s)
        stamp = self.time_ns()
        t = self.plant.time_s
        self.follow_stamp(stamp)
        # The contacts with the ground since the last tick, when they happened.
        outgoing = [(self.touchdown_pub, conversions.vector3_stamped(
            contact.velocity_mps, contact_stamp_ns(contact.time_s, stamp)))
            for contact in self.plant.take_contacts()]
        # The truth first: the sensors, and after them the estimator and the
        # controller, are the lockstep round's critical path; the /clock tick's
        # readers (reference, recorder) can come after.
        outgoing += [
            (self.odom_pub, conversions.odometry_from_state(self.plant.state, stamp)),
            (self.accel_pub, conversions.accel_stamped(self.plant.acceleration_mps2, stamp)),
        ]
        if self.clock_pub is not None:
            outgoing.append((self.clock_pub, conversions.clock_message(stamp)))
        outgoing.append((self.wind_pub, conversions.vector3_stamped(
            self._wind_at(t) or (0.0, 0.0, 0.0), stamp)))
        self._tick_messages = outgoing
        for publisher, record in outgoing:
            publisher.publish(record)

    def _offer_again_if_stuck(self) -> None:
        """Lockstep watch: if the tick's command has not come since the last look,
        publish the tick again (its nodes answer it again, unchanged)."""
        if not (self.config.lockstep and self.started) or self.finished:
            return
        # By the wall clock, not by counting looks: timer events that waited behind
        # a busy executor come in a burst.
        waited_s = time.perf_counter() - self._published_wall_s
        if self._published_tick == self.tick and waited_s >= self.config.tick_timeout_s:
            self.count("ticks_offered_again")
            self.get_logger().warning(
                f"no rotor_cmd for t = {self.time_ns() * 1e-9:.3f} s within "
                f"{self.config.tick_timeout_s:g} s: offering the tick again",
                throttle_duration_sec=1.0)
            self._published_wall_s = time.perf_counter()
            for publisher, record in self._tick_messages:
                publisher.publish(record)

    def _wind_at(self, t_s: float):
        # Without wind the plant has no air model (the course template, Q1–Q3).
        return self.wind.velocity(t_s) if self.config.wind.enabled else None

    def _on_command(self, msg: codecs.JointStateRecord) -> None:
        if not self.config.lockstep:
            self._take_command(msg)
            return
        if type(msg.stamp_ns) is not int:  # decoded from the wire it always is
            self.count("commands_invalid")
            self.get_logger().error(f"rotor_cmd stamped {msg.stamp_ns!r} answers no tick; "
                                    "keeping the last valid command", throttle_duration_sec=1.0)
            return
        expected = self.time_ns()
        if self.finished and msg.stamp_ns == expected and self._answered_ns != expected:
            self._answered_ns = expected  # the final tick's answer: nothing more to do
            return
        if not self.started or self.finished or self._published_tick != self.tick \
                or msg.stamp_ns != expected:
            repeated = msg.stamp_ns == self._answered_ns
            self.count("commands_duplicate" if repeated else "commands_stale")
            self.get_logger().warning(
                f"rotor_cmd stamped {msg.stamp_ns * 1e-9:.3f} s dropped: "
                + ("a second command for that tick" if repeated else
                   f"the plant waits for the command of t = {expected * 1e-9:.3f} s"),
                throttle_duration_sec=1.0)
            return
        self._answered_ns = expected
        self._take_command(msg)
        self._advance()

    def _count_foreign_command(self, msg: codecs.JointStateRecord) -> None:
        """A command from outside the graph, dropped: for the tick the plant waits on
        (or answered last) a second command for it, else one for another tick."""
        second = msg.stamp_ns in (self.time_ns(), self._answered_ns)
        self.count("commands_duplicate" if second else "commands_stale")

    def _take_command(self, msg: codecs.JointStateRecord) -> None:
        try:
            self.gamma = conversions.parse_rotor_command(msg)
        except ValueError as error:
            self.count("commands_invalid")
            self.get_logger().error(f"{error}; keeping the last valid command",
                                    throttle_duration_sec=1.0)
            return
        self.counts["commands_accepted"] += 1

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
        if self.end_s > 0.0 and self.plant.time_s >= self.end_s - 0.5 * c.physics_dt_s:
            self._finish()

    def _finish(self) -> None:
        self.finished = True
        if self._timer is not None:
            self.destroy_timer(self._timer)
            self._timer = None
        self.get_logger().info(f"scenario complete at t = {self.plant.time_s:.3f} s")
        self.publish_diagnostics(registry.FINAL_REPORT)
        self.done = True
        if self.on_finished is not None:
            self.on_finished()


def refuse_a_running_graph() -> str | None:
    """Started by hand where a quad_ros graph runs, a plant would be a second sim
    clock on its domain: it refuses, in one line (docs/interface.md, "Outputs")."""
    return graph_on_domain()


def main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros plant``."""
    return run_node(PlantNode, PlantNode.ROLE, args, refuse=refuse_a_running_graph)


if __name__ == "__main__":
    raise SystemExit(main())
