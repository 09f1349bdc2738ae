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

"""The estimator: a Kalman filter on the sensors' messages; velocity is never measured.

Subscribes to the topic of every sensor it fuses (``gps/fix``, ``imu/data``,
``gyro/data``; which ones, and which of their channels, its parameters say:
:class:`~quad_ros.core.estimation.fusion.TickFusion`) and to ``rotor_cmd``;
publishes ``estimate/odom`` (``nav_msgs/Odometry`` with the pose and twist
covariance) once per tick. For tick ``t_k`` it waits for the measurements due
at ``t_k`` (it knows the shared sensor rates, which are fixed while running)
and, after tick 0, for the command stamped ``t_{k−1}``, applied since; then it
predicts, fuses the tick's samples in the catalog's order (the no-ROS loop's
call) and publishes. The result depends only on the data, never on the order
of arrival. It needs no ``/clock``: the command of one tick announces the
next, so a tick that brings no measurement is estimated as soon as it comes.

Every measurement is checked and gated before it is fused (each channel's
``fuse``, :mod:`quad_ros.core.sensors.checks`): one that is non-finite,
flagged invalid (a ``NavSatFix`` without a fix or with an unknown covariance
type, an ``Imu`` field whose covariance is marked −1), malformed, or whose
innovation fails the filter's χ² gate is not fused, and the filter predicts
through it. So is a message stamped at a tick when its sensor is not due (or
at no tick at all); one for a tick already estimated is dropped. Inputs
stamped ahead wait in the tick window (:mod:`quad_ros.nodes.lockstep`); a
plant that does not wait (real time) may leave the estimator so far behind that
an input is lost: the tick is then estimated without it (a lost command: the
last valid one), and ticks all of whose inputs were lost are predicted through.
The tick is estimated and published all the same. Only the graph's
own sensors and controller are heard (:mod:`quad_ros.ros.provenance`). Counts per channel
(``<channel>_accepted``, ``<channel>_rejected`` and
``<channel>_rejected_<reason>``) and per sensor (``<sensor>_stale``,
``<sensor>_duplicate``). Each rejection reason of each channel is logged at
once, then at most once a second.
"""

from __future__ import annotations

from typing import Any

from quad_ros.core.estimation.config import EstimatorConfig, estimator_config
from quad_ros.core.estimation.fusion import Update, tally, tally_reset
from quad_ros.core.sensors.checks import NOT_DUE
from quad_ros.core.sensors.spec import due_at
from quad_ros.core.timing import tick_stamp_ns
from quad_ros.core.estimation.gates import ACCEPTED, INNOVATION
from quad_ros.nodes.base import QuadNode, run_node
from quad_ros.nodes.lockstep import OFF_TICK, REPEAT, STALE
from quad_ros.ros import codecs, conversions, registry

#: The inbox channel of the commands, beside the sensors' names.
COMMAND = "rotor_cmd"


class EstimatorNode(QuadNode):
    """Kalman filter node (see module docstring)."""

    ROLE = "estimator"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        c = self.config
        self.filter = c.make_filter()
        self.sensors = {spec.name: spec for spec in c.fusion.sensors}
        #: The sensors' messages of each tick, and the γ of each command filed under
        #: the tick after the one it answers, the tick it is applied up to (the first
        #: one wins, as in the plant; an invalid command counts as the last valid one).
        self.inbox = self.make_inbox((*self.sensors, COMMAND))
        self.last_valid_gamma = [0.0] * 4
        self.gamma = self.last_valid_gamma  # the command the filter predicted with last
        self.counts.update(commands_invalid=0)
        self.counts.update(c.fusion.new_counts())
        self.tick = 0  # the next tick to estimate
        self._predicted = False  # the prediction to ``tick`` is done
        self._expected = self._due_at(0)
        self._inputs_of = self._inputs_at  # bound once: asked for at every input

        self.publisher = self.advertise("estimate/odom")
        for name, spec in self.sensors.items():
            self.listen(spec.topic, lambda m, n=name: self._on_input(n, m))
        self.listen("rotor_cmd", self._on_command)
        fused = ", ".join(item.channel.label for _, channels in c.fusion.plan for item in channels)
        self.get_logger().info(f"{self.values['filter']} filter at {1.0 / c.dt_s:g} Hz on {fused}")

    def build(self, values: dict[str, Any]) -> EstimatorConfig:
        return estimator_config(values)

    def apply(self, config: EstimatorConfig) -> None:
        """Run-time changes retune the filter's noise and gates; the estimate and its
        covariance carry on."""
        x, P = self.filter.x.copy(), self.filter.P.copy()
        on_ground = self.filter.on_ground
        self.config = config
        self.filter = config.make_filter(x)
        self.filter.reset(x, P)
        # So does whether it rests on the ground (when the new filter knows the ground).
        self.filter.on_ground = on_ground and self.filter.ground_height_m is not None

    # --- inputs ------------------------------------------------------------------

    def tick_stamp_ns(self, tick: int) -> int:
        """Sim time of tick ``tick``, ns, as the plant stamps it."""
        c = self.config
        return tick_stamp_ns(tick, c.steps_per_tick, c.physics_dt_s)

    def _due(self, sensor: str, tick: int) -> bool:
        """Whether ``sensor`` samples at ``tick`` (its rate on the tick grid)."""
        previous = self.tick_stamp_ns(tick - 1) * 1e-9 if tick > 0 else None
        return due_at(self.config.rates_hz[sensor], self.tick_stamp_ns(tick) * 1e-9, previous)

    def _due_at(self, tick: int) -> tuple[str, ...]:
        """The sensors due at ``tick``."""
        return tuple(name for name in self.sensors if self._due(name, tick))

    def _inputs_at(self, tick: int) -> tuple[str, ...]:
        """What tick ``tick`` is estimated from: the sensors due at it and, after tick 0,
        the command applied since the tick before (unless predicted with already)."""
        if tick == self.tick:
            return self._expected if tick == 0 or self._predicted else (*self._expected, COMMAND)
        # A tick after some passed over (their inputs lost): the controller never had
        # an estimate of the tick before, so its command will not come.
        return self._due_at(tick)

    def _tick_of(self, stamp_ns: Any) -> int | None:
        """The tick stamped ``stamp_ns``, or ``None`` if no tick is."""
        if type(stamp_ns) is not int or stamp_ns < 0:
            return None
        c = self.config
        tick = round(stamp_ns / (c.steps_per_tick * c.physics_dt_s * 1e9))
        return tick if self.tick_stamp_ns(tick) == stamp_ns else None

    def _on_input(self, sensor: str, msg: Any) -> None:
        stamp_ns = msg.stamp_ns
        done_ns = self.inbox.done_ns
        topic = self.sensors[sensor].topic
        if type(stamp_ns) is int and stamp_ns < done_ns:
            # A tick estimated already, offered again after the next one was done.
            self.count(f"{sensor}_stale")
            self.warn_limited(f"{sensor}_stale", f"{topic}: dropped a message "
                              f"stamped {stamp_ns * 1e-9:.3f} s, a tick estimated already")
            return
        tick = self._tick_of(stamp_ns)
        if tick is None or not self._due(sensor, tick):
            for item in self.config.fusion.channels_of(sensor):
                self._rejected(topic, item.channel, NOT_DUE,
                               f"stamped {stamp_ns!r} ns, not a tick when {sensor} is due")
            return
        if stamp_ns > done_ns and self.inbox.has(sensor, stamp_ns):
            self.count(f"{sensor}_duplicate")  # the first message of a tick is the one used
            return
        if self.new_input(self.inbox, sensor, msg, self.publisher):
            self._process()

    def _on_command(self, msg: codecs.JointStateRecord) -> None:
        stamp_ns = msg.stamp_ns
        # The plant applies the last valid command; so does the filter's prediction.
        try:
            self.last_valid_gamma = conversions.parse_rotor_command(msg)
        except ValueError:
            self.counts["commands_invalid"] += 1
        if type(stamp_ns) is not int:
            return  # no tick's command (rotor_cmd from the wire always has one)
        tick = self.tick_grid.tick_of(stamp_ns)
        if tick is None:  # a command for no tick is none of this graph's
            self._refuse_off_tick(stamp_ns, self.tick_stamp_ns(self.tick - 1))
            return
        applied_until_ns = self.tick_stamp_ns(tick + 1)
        if applied_until_ns > self.config.final_stamp_ns:
            return  # the command of the final tick moves nothing
        # A command for a tick predicted already, or a second one for its tick, is
        # dropped by the inbox (the first one wins).
        filed = self.inbox.put(COMMAND, applied_until_ns, self.last_valid_gamma)
        if filed is OFF_TICK:
            self._refuse_off_tick(self.inbox.dropped_ns - self.tick_grid.stamp_ns(1),
                                  self.tick_stamp_ns(self.tick - 1))
        if filed is not REPEAT and filed is not STALE:
            self._process()

    # --- one tick ------------------------------------------------------------------

    def _process(self) -> None:
        inbox = self.inbox
        while True:
            if self.tick > 0 and not self._predicted:
                # The prediction needs only the command applied since the last tick,
                # so it runs as soon as that arrives, while the plant integrates and
                # the sensors sample: off the lockstep round's critical path.
                gamma = inbox.take(COMMAND, self.tick_stamp_ns(self.tick))
                if gamma is not None:
                    self._predict(gamma)
            stamp_ns = inbox.ready(self._inputs_of)
            if stamp_ns is None or stamp_ns > self.config.final_stamp_ns:
                return  # the scenario is over: the command of its final tick moves nothing
            tick = self.tick_grid.tick_of(stamp_ns)
            while self.tick < tick:
                # Ticks every input of which was lost (a plant that does not wait,
                # real time) are passed over, the filter predicting through them.
                if self.tick > 0 and not self._predicted:
                    self._predict(inbox.take(COMMAND, self.tick_stamp_ns(self.tick))
                                  or self.last_valid_gamma)
                self.tick += 1
                self._predicted = False
                self._expected = self._due_at(self.tick)
            if self.tick > 0 and not self._predicted:
                self._predict(inbox.take(COMMAND, stamp_ns) or self.last_valid_gamma)
            self.follow_stamp(stamp_ns)
            record = self._update(stamp_ns, self._expected, self.gamma if tick > 0 else None)
            inbox.finish(stamp_ns, record)
            self.tick += 1
            self._predicted = False
            self._expected = self._due_at(self.tick)
            self.publisher.publish(record)
            if stamp_ns == self.config.final_stamp_ns:
                self.publish_diagnostics(registry.FINAL_REPORT)  # the counts of the whole run

    def _predict(self, gamma: list[float]) -> None:
        self.filter.predict(gamma)
        self.gamma = gamma
        self._predicted = True

    def _update(self, stamp_ns: int, expected: tuple[str, ...],
                gamma: list[float] | None) -> codecs.OdometryRecord:
        f = self.filter
        # A sample lost on the way (real time only) is not fused: the filter predicts
        # through it.
        messages = {name: self.inbox.take(name, stamp_ns) for name in expected}
        samples = {name: conversions.sensor_sample(self.sensors[name], message)
                   for name, message in messages.items() if message is not None}
        for update in self.config.fusion.fuse(f, samples, gamma, self.config.datum):
            self._counted(update)
        return conversions.odometry_from_state(f.x.tolist(), stamp_ns, f.P)

    def _counted(self, update: Update) -> None:
        """One update, counted; a rejection, a reset or an error in it gets its rate-limited
        line."""
        topic = self.sensors[update.sensor].topic
        if update.reset:
            resets = tally_reset(self.counts, update.channel.name)
            self.warn_limited(f"{update.channel.name}_reset", (
                f"{topic}: {update.channel.label} refused for too long: the filter forgot "
                f"what it reads and took it again ({update.outcome}), {resets} resets so far"))
        if update.error is not None:
            error = update.error
            self.count("callback_errors")
            self.get_logger().error(
                f"{topic}: {update.channel.label} dropped, {type(error).__name__}: "
                f"{error}; keeping the last valid state", throttle_duration_sec=1.0)
        if update.outcome == ACCEPTED:
            tally(self.counts, update.channel.name, update.outcome)
            return
        detail = ""
        if update.outcome == INNOVATION:
            detail = f"normalised innovation squared {update.nis:.3g} > {update.gate:.3g}"
        self._rejected(topic, update.channel, update.outcome, detail)

    def _rejected(self, topic: str, channel: Any, reason: str, detail: str = "") -> None:
        tally(self.counts, channel.name, reason)
        count = self.counts[f"{channel.name}_rejected_{reason}"]
        self.warn_limited(f"{channel.name}_{reason}", (
            f"{topic}: {channel.label} rejected: {reason}"
            f"{f' ({detail})' if detail else ''}, {count} so far; predicting through"))


def main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros estimator``."""
    return run_node(EstimatorNode, EstimatorNode.ROLE, args)


if __name__ == "__main__":
    raise SystemExit(main())
