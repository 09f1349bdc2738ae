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

"""The controller: the control law ``controller.law`` on the estimate or the ground truth.

Subscribes to ``reference`` and the feedback (``estimate/odom`` or
``ground_truth/odom``, chosen by ``feedback``; ``/clock`` open loop); publishes
one ``rotor_cmd`` per tick (``sensor_msgs/JointState``, rotor speeds, stamped
with the tick) once the tick's reference and feedback have both arrived. With
``feedback: open_loop`` it plays fixed inputs (Q1, Q2). The law (LQR by
default, :mod:`quad_ros.core.control`) flies inside the landing
(:mod:`quad_ros.core.control.landing`); what it is and how it was designed
(the LQR's reachability rank and closed-loop eigenvalues) is logged at start-up.

The reference and the feedback of each tick are checked before the law sees
them (:mod:`quad_ros.core.control.inputs`): one that is non-finite, whose
quaternion is not a unit one, or that is beyond where the vehicle can be at
that time is refused and counted (``<input>_rejected`` and
``<input>_rejected_<reason>``, the input ``reference``, ``estimate`` or
``ground_truth``), with a warning at most once a second per input and reason,
and the tick is answered from the last valid one (at first the known start,
held there): lockstep goes on.
"""

from __future__ import annotations

from typing import Any

from quad_ros.core.control.config import ControllerConfig, controller_config
from quad_ros.core.control.inputs import feedback_problem, reference_problem
from quad_ros.core.trajectory import Setpoint
from quad_ros.nodes.base import QuadNode, run_node
from quad_ros.ros import codecs, conversions, registry

#: What the controller needs of a tick: its setpoint (open loop: its ``/clock``
#: tick, filed as the reference) and, in closed loop, its feedback.
OPEN_LOOP_INPUTS = ("reference",)
CLOSED_LOOP_INPUTS = ("reference", "feedback")


def feedback_topics() -> dict[str, str]:
    """The Odometry the controller reads for each ``feedback`` choice, from its entry."""
    return {endpoint.when[1][0]: endpoint.topic
            for endpoint in registry.NODES["controller"].subscribes
            if endpoint.type_name == registry.ODOMETRY and endpoint.when is not None}


class ControllerNode(QuadNode):
    """The control law on the feedback, around the reference (see module docstring)."""

    ROLE = "controller"

    def __init__(self, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        feedback = self.config.feedback
        self.inbox = self.make_inbox(CLOSED_LOOP_INPUTS)
        self.publisher = self.advertise("rotor_cmd")
        # What a tick is answered from when its input is refused: the last valid one,
        # at first the known start and a setpoint holding it.
        start = self.config.initial_state
        self.last_state = list(start)
        self.last_setpoint = Setpoint(start[0:3], (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), start[8])
        if feedback == "open_loop":
            self.listen("/clock", self._on_clock)
        else:
            self.topics = {"reference": "reference", feedback: feedback_topics()[feedback]}
            self.counts.update({f"{name}_rejected": 0 for name in self.topics})
            self.listen("reference", lambda m: self._on_input("reference", m))
            self.listen(feedback_topics()[feedback], lambda m: self._on_input("feedback", m))
        self._log_design()

    def build(self, values: dict[str, Any]) -> ControllerConfig:
        return controller_config(values)

    def apply(self, config: ControllerConfig) -> None:
        # The landing state carries on into the retuned law.
        config.law.carry_on_from(self.config.law)
        self.config = config
        self._log_design()

    def _log_design(self) -> None:
        self.get_logger().info(
            f"feedback {self.config.feedback}; {self.config.law.law.summary()}")

    def _on_clock(self, msg: codecs.ClockRecord) -> None:
        if not self.new_input(self.inbox, "reference", msg, self.publisher):
            return
        while (stamp_ns := self.inbox.ready(OPEN_LOOP_INPUTS)) is not None:
            self.inbox.take("reference", stamp_ns)
            self.follow_stamp(stamp_ns)
            self._send(stamp_ns, self.config.open_loop_gamma)

    def _on_input(self, channel: str, msg: Any) -> None:
        if not self.new_input(self.inbox, channel, msg, self.publisher):
            return
        while (stamp_ns := self.inbox.ready(CLOSED_LOOP_INPUTS)) is not None:
            self.follow_stamp(stamp_ns)
            t_s = stamp_ns * 1e-9
            setpoint = self._checked_reference(self.inbox.take("reference", stamp_ns), t_s)
            state = self._checked_feedback(self.inbox.take("feedback", stamp_ns), t_s)
            gamma, _ = self.config.law.track(state, setpoint)
            self._send(stamp_ns, gamma)

    def _checked_reference(self, msg: codecs.ReferenceRecord, t_s: float) -> Setpoint:
        """The tick's setpoint, or the last valid one if ``msg`` is refused or lost."""
        if msg is None:
            return self.last_setpoint  # lost on the way (real time): the last one stands
        problem = reference_problem(msg.translation, msg.rotation, msg.velocity,
                                    msg.acceleration, t_s, self.config.envelope)
        if problem is None:
            self.last_setpoint = conversions.setpoint_from_reference(msg)
        else:
            self._refused("reference", problem, t_s)
        return self.last_setpoint

    def _checked_feedback(self, msg: codecs.OdometryRecord, t_s: float) -> list[float]:
        """The tick's state, or the last valid one if ``msg`` is refused or lost."""
        if msg is None:
            return self.last_state
        problem = feedback_problem(msg.position, msg.orientation, msg.linear, msg.angular,
                                   t_s, self.config.envelope)
        if problem is None:
            self.last_state = conversions.state_from_odometry(msg)
        else:
            self._refused(self.config.feedback, problem, t_s)
        return self.last_state

    def _refused(self, name: str, reason: str, t_s: float) -> None:
        for key in (f"{name}_rejected", f"{name}_rejected_{reason}"):
            self.count(key)
        count = self.counts[f"{name}_rejected_{reason}"]
        self.warn_limited(f"{name}_{reason}", (
            f"{self.topics[name]}: refused the input stamped {t_s:.3f} s: {reason}, "
            f"{count} so far; flying on the last valid one"))

    def _send(self, stamp_ns: int, gamma: list[float]) -> None:
        record = conversions.rotor_command(gamma, stamp_ns)
        self.inbox.finish(stamp_ns, record)
        self.publisher.publish(record)


def main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros controller``."""
    return run_node(ControllerNode, ControllerNode.ROLE, args)


if __name__ == "__main__":
    raise SystemExit(main())
