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

"""The controller: ``γ = γ_ff − K(x − r)`` on the estimate or the ground truth.

Subscribes to ``reference`` and the feedback (``estimate/odom`` or
``ground_truth/odom``, chosen by ``feedback``; ``/clock`` open loop); publishes
one ``rotor_cmd`` per tick once the tick's reference and feedback have both
arrived. With
``feedback: open_loop`` it plays fixed inputs (Q1, Q2). ``K`` comes from
``control.dlqr`` (or ``control.place``) on the ZOH hover model; the
reachability rank and the closed-loop eigenvalues are logged at start-up.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .. import messages, wire
from ..core.controller import TrackingController
from ..core.design import ControllerDesign, design_from_params
from ..core.params import VehicleParams, get_bool, get_float, get_str
from ..core.simulation import FEEDBACK_CHOICES, control_ratio, open_loop_inputs
from .base import STREAM_QOS, QuadNode, run_node
from .lockstep import TickInbox

FEEDBACK_TOPICS = {"estimate": "estimate/odom", "ground_truth": "ground_truth/odom"}


@dataclass
class ControllerConfig:
    """The control law and where its feedback comes from."""

    feedback: str
    design: ControllerDesign
    law: TrackingController
    open_loop_gamma: list[float]


class ControllerNode(QuadNode):
    """Full-state feedback around the reference's feed-forward (see module docstring)."""

    ROLE = "controller"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.inbox = TickInbox(("reference", "estimate", "ground_truth"))
        self.publisher = self.advertise(wire.FLOAT64_ARRAY, "rotor_cmd", STREAM_QOS)
        # Closed loop, the reference and the feedback carry the tick's stamp and
        # show the ticks; open loop nothing does but /clock.
        self._clock_subscribed = False
        self.follow_time = self.time_from_inputs()
        self._listen_to_clock_if_open_loop()
        self.listen(wire.REFERENCE, "reference", lambda m: self._on_input("reference", m),
                    STREAM_QOS)
        self._feedback_listeners: dict[str, Any] = {}
        self._listen_to_feedback()
        self._log_design()

    def build(self, values: dict[str, Any]) -> ControllerConfig:
        vehicle = VehicleParams.from_params(values)
        physics_rate = get_float(values, "physics_rate_hz", minimum=0.0, exclusive_minimum=True)
        control_rate = get_float(values, "control_rate_hz", minimum=0.0, exclusive_minimum=True)
        dt = control_ratio(physics_rate, control_rate) / physics_rate
        design = design_from_params(vehicle, values, dt)
        return ControllerConfig(
            feedback=get_str(values, "feedback", choices=FEEDBACK_CHOICES),
            design=design,
            law=TrackingController(vehicle, design.K, get_bool(values, "use_feed_forward")),
            open_loop_gamma=open_loop_inputs(vehicle, values),
        )

    def apply(self, config: ControllerConfig) -> None:
        self.config = config
        self._listen_to_feedback()
        self._listen_to_clock_if_open_loop()
        self._log_design()

    def _listen_to_clock_if_open_loop(self) -> None:
        if self.config.feedback == "open_loop" and not self._clock_subscribed:
            self._clock_subscribed = True
            self.listen_clock(self._on_clock)

    def _listen_to_feedback(self) -> None:
        """Subscribe to the feedback topic in use only: over the middleware every
        subscription is a delivery per tick (and one more reader for the publisher)."""
        channel = self.config.feedback
        if channel not in FEEDBACK_TOPICS or channel in self._feedback_listeners:
            return
        for old, subscription in list(self._feedback_listeners.items()):
            if subscription is not None:  # on the local bus a listener costs nothing
                self.destroy_subscription(subscription)
                del self._feedback_listeners[old]
        self._feedback_listeners[channel] = self.listen(
            wire.ODOMETRY, FEEDBACK_TOPICS[channel],
            lambda m, c=channel: self._on_input(c, m), STREAM_QOS)

    def _log_design(self) -> None:
        d = self.config.design
        moduli = np.sort(np.abs(d.eigenvalues))[::-1]
        self.get_logger().info(
            f"feedback {self.config.feedback}; {d.summary()}; closed-loop |eigenvalues| "
            f"{np.array2string(moduli, precision=4, max_line_width=400)}")

    def _on_clock(self, msg: wire.ClockRecord) -> None:
        self.inbox.add_tick(msg.stamp_ns)
        self._process()

    def _on_input(self, channel: str, msg: Any) -> None:
        self.follow_time(msg.stamp_ns)
        self.inbox.add_tick(msg.stamp_ns)  # each input stream is in tick order
        self.inbox.put(channel, msg.stamp_ns, msg)
        self._process()

    def _process(self) -> None:
        c = self.config
        while (stamp_ns := self.inbox.head()) is not None:
            if c.feedback == "open_loop":
                gamma = c.open_loop_gamma
            else:
                if not (self.inbox.has("reference", stamp_ns) and self.inbox.has(c.feedback, stamp_ns)):
                    return
                position, velocity, acceleration, yaw = messages.setpoint_from_reference(
                    self.inbox.take("reference", stamp_ns))
                state = messages.state_from_odometry(self.inbox.take(c.feedback, stamp_ns))
                r, gamma_ff = c.law.reference(position, velocity, acceleration, yaw)
                gamma = c.law.command(state, r, gamma_ff)
            self.inbox.finish_head()
            self.publisher.publish(messages.rotor_command(gamma))


def main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros controller``."""
    return run_node(ControllerNode, ControllerNode.ROLE, args)


if __name__ == "__main__":
    raise SystemExit(main())
