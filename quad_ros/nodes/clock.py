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
``rotor_cmd``, and each plant then publishes its own state at ``t_{k+1}``.
"""

from __future__ import annotations

from typing import Any

from std_msgs.msg import Empty

from .. import messages, wire
from ..core.params import ParameterError, get_float, get_positive
from ..core.simulation import control_ratio, tick_stamp_ns
from .base import STREAM_QOS, QuadNode, drop_clock_subscription, run_node, sim_time_setter


class ClockNode(QuadNode):
    """Publishes ``/clock`` for the vehicles named in ``vehicles`` (namespaces)."""

    ROLE = "clock"

    def __init__(self, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", "/")
        super().__init__(**kwargs)
        self.vehicles = [str(v) for v in self.get_parameter("vehicles").value]
        if not self.vehicles:
            raise ParameterError("parameter 'vehicles' must name at least one namespace")
        self.answers = {ns: 0 for ns in self.vehicles}
        self.tick = 0
        self.started = False
        self.finished = False
        self.publisher = self.advertise(wire.CLOCK, "/clock", STREAM_QOS)
        self._set_time = None
        if self.bus is None:
            drop_clock_subscription(self)  # the authority sets its own time
            self._set_time = sim_time_setter(self)
        for ns in self.vehicles:
            self.listen(wire.FLOAT64_ARRAY, f"{ns}/rotor_cmd",
                        lambda _msg, ns=ns: self._on_answer(ns), STREAM_QOS)
        self.create_subscription(Empty, "~/start", lambda _msg: self.start(), STREAM_QOS)

    def build(self, values: dict[str, Any]) -> tuple[int, float, float]:
        """(physics steps per tick, physics step in s, duration in s)."""
        physics = get_positive(values, "physics_rate_hz")
        steps = control_ratio(physics, get_positive(values, "control_rate_hz"))
        return steps, 1.0 / physics, get_float(values, "scenario.duration_s", minimum=0.0)

    def time_ns(self) -> int:
        """Sim time of the current tick, ns."""
        steps, dt, _ = self.config
        return tick_stamp_ns(self.tick, steps, dt)

    def start(self) -> None:
        """Publish tick 0."""
        if not self.started:
            self.started = True
            self._publish(0)

    def _publish(self, stamp_ns: int) -> None:
        if self._set_time is not None:
            self._set_time(stamp_ns)
        self.publisher.publish(messages.clock_message(stamp_ns))

    def _on_answer(self, namespace: str) -> None:
        self.answers[namespace] += 1
        if self.finished or min(self.answers.values()) <= self.tick:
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
