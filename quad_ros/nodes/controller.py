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
one ``rotor_cmd`` per tick (``sensor_msgs/JointState``, rotor speeds, stamped
with the tick) once the tick's reference and feedback have both arrived. With
``feedback: open_loop`` it plays fixed inputs (Q1, Q2). ``K`` comes from
``control.dlqr`` (or ``control.place``) on the ZOH hover model; the
reachability rank and the closed-loop eigenvalues are logged at start-up.
Landing (``landing.*``): the thrust band near the ground and the rotors idling
once landed, :mod:`quad_ros.core.control.lqr`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from quad_ros.ros import conversions, codecs
from quad_ros.core.control.config import ControllerConfig, controller_config
from quad_ros.nodes.base import QuadNode, run_node
from quad_ros.nodes.lockstep import TickInbox

FEEDBACK_TOPICS = {"estimate": "estimate/odom", "ground_truth": "ground_truth/odom"}


class ControllerNode(QuadNode):
    """Full-state feedback around the reference's feed-forward (see module docstring)."""

    ROLE = "controller"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        feedback = self.config.feedback
        self.inbox = TickInbox(("reference", "feedback"))
        self.publisher = self.advertise("rotor_cmd")
        if feedback == "open_loop":
            self.listen("/clock", self._on_clock)
        else:
            self.listen("reference", lambda m: self._on_input("reference", m))
            self.listen(FEEDBACK_TOPICS[feedback], lambda m: self._on_input("feedback", m))
        self._log_design()

    def build(self, values: dict[str, Any]) -> ControllerConfig:
        return controller_config(values)

    def apply(self, config: ControllerConfig) -> None:
        # The landing state carries on into the retuned law.
        config.law.carry_on_from(self.config.law)
        self.config = config
        self._log_design()

    def _log_design(self) -> None:
        d = self.config.design
        moduli = np.sort(np.abs(d.eigenvalues))[::-1]
        self.get_logger().info(
            f"feedback {self.config.feedback}; {d.summary()}; closed-loop |eigenvalues| "
            f"{np.array2string(moduli, precision=4, max_line_width=400)}")

    def _on_clock(self, msg: codecs.ClockRecord) -> None:
        if self.new_input(self.inbox, "reference", msg, self.publisher):
            self.follow_stamp(msg.stamp_ns)
            self._send(msg.stamp_ns, self.config.open_loop_gamma)

    def _on_input(self, channel: str, msg: Any) -> None:
        stamp_ns = msg.stamp_ns
        if not (self.new_input(self.inbox, channel, msg, self.publisher)
                and self.inbox.has("reference", stamp_ns) and self.inbox.has("feedback", stamp_ns)):
            return
        self.follow_stamp(stamp_ns)
        law = self.config.law
        position, velocity, acceleration, yaw = conversions.setpoint_from_reference(
            self.inbox.take("reference", stamp_ns))
        state = conversions.state_from_odometry(self.inbox.take("feedback", stamp_ns))
        gamma, _ = law.track(state, position, velocity, acceleration, yaw)
        self._send(stamp_ns, gamma)

    def _send(self, stamp_ns: int, gamma: list[float]) -> None:
        record = conversions.rotor_command(gamma, stamp_ns)
        self.inbox.finish(stamp_ns, record)
        self.publisher.publish(record)


def main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros controller``."""
    return run_node(ControllerNode, ControllerNode.ROLE, args)


if __name__ == "__main__":
    raise SystemExit(main())
