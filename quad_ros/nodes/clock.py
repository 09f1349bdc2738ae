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

"""The shared sim clock of several vehicles in one lockstep graph.

With one vehicle its plant is the sim-time authority. With several, each
plant runs with ``clock: follow`` and this node publishes ``/clock``: tick
``t_{k+1}`` goes out once every vehicle has answered tick ``t_k`` with its
``rotor_cmd`` stamped ``t_k``, and each plant then publishes its own state at
``t_{k+1}``. Only the graph's controllers answer (:mod:`quad_ros.ros.provenance`),
and a command stamped for a tick not yet sent answers nothing.
"""

from __future__ import annotations

from typing import Any

from std_srvs.srv import Trigger

from quad_ros.ros import conversions, codecs
from quad_ros.core.params.getters import ParameterError, get_float, get_positive
from quad_ros.core.timing import control_ratio, tick_stamp_ns
from quad_ros.nodes.base import QuadNode, run_node


class ClockNode(QuadNode):
    """Publishes ``/clock`` for the vehicles named in ``vehicles`` (namespaces)."""

    ROLE = "clock"

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", "/")
        super().__init__(**kwargs)
        self.vehicles = [str(v) for v in self.get_parameter("vehicles").value]
        if not self.vehicles:
            raise ParameterError("parameter 'vehicles' must name at least one namespace")
        #: The newest tick each vehicle has answered, by its stamp.
        self.answers = {ns: -1 for ns in self.vehicles}
        self.tick = 0
        self.started = False
        self.finished = False
        self.publisher = self.advertise("/clock")
        for ns in self.vehicles:
            self.listen_raw(f"{ns}/rotor_cmd", codecs.JOINT_STATE,
                            lambda msg, ns=ns: self._on_answer(ns, msg))
        self.create_service(Trigger, "~/start", self._on_start)

    def build(self, values: dict[str, Any]) -> tuple[int, float, float]:
        """(physics steps per tick, physics step in s, duration in s)."""
        physics = get_positive(values, "physics_rate_hz")
        steps = control_ratio(physics, get_positive(values, "control_rate_hz"))
        return steps, 1.0 / physics, get_float(values, "scenario.duration_s", minimum=0.0)

    def time_ns(self) -> int:
        """Sim time of the current tick, ns."""
        steps, dt, _ = self.config
        return tick_stamp_ns(self.tick, steps, dt)

    def _on_start(self, _request: Trigger.Request, response: Trigger.Response) -> Trigger.Response:
        response.success = not self.started
        self.start()
        response.message = "started" if response.success else "already started"
        return response

    def start(self) -> None:
        """Publish tick 0."""
        if not self.started:
            self.started = True
            self._publish(0)

    def _publish(self, stamp_ns: int) -> None:
        self.follow_stamp(stamp_ns)
        self.publisher.publish(conversions.clock_message(stamp_ns))

    def _on_answer(self, namespace: str, msg: codecs.JointStateRecord) -> None:
        if msg.stamp_ns > self.time_ns():
            self._refuse_off_tick(msg.stamp_ns, self.time_ns())  # no tick of this clock's
            return
        self.answers[namespace] = max(self.answers[namespace], msg.stamp_ns)
        if self.finished or min(self.answers.values()) < self.time_ns():
            return
        self.tick += 1
        self._publish(self.time_ns())
        steps, dt, duration = self.config
        if duration > 0.0 and self.tick * steps * dt >= duration - 0.5e-9:
            self.finished = True


def main(args: list[str] | None = None) -> int:
    """``ros2 run quad_ros clock``."""
    return run_node(ClockNode, ClockNode.ROLE, args)


if __name__ == "__main__":
    raise SystemExit(main())
