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

"""What a control law is: the interface each law of :mod:`quad_ros.core.control` implements.

A law turns the state fed back (the estimate, or the truth) and the setpoint
of a tick into the four rotor inputs γ, within the vehicle's limits. The
controller node and the no-ROS loop call :meth:`ControlLaw.track` once per
control period, through the landing (:mod:`quad_ros.core.control.landing`),
which wraps any law. A law is built from the controller's parameters by its
``from_params(vehicle, values, period_s)``, and the table of laws
(:data:`quad_ros.core.control.LAWS`) selects one by ``law``.

:func:`feed_forward` is the thrust and attitude that fly a setpoint's
acceleration, for any law that wants them.
"""

from __future__ import annotations

import math
from typing import Any, Sequence

from quad_ros.core.trajectory import Setpoint
from quad_ros.core.vehicle.params import VehicleParams


class ControlLaw:
    """Base of a control law (see the module docstring).

    A subclass implements :meth:`track` and :meth:`reference`, and says what it
    is (:meth:`summary`) and what its design shows (:meth:`figures`); a law with
    a state of its own (an integrator) carries it over in :meth:`carry_on_from`.
    """

    #: The law's name in the table (``controller.law``).
    name = ""

    def track(self, state: Sequence[float], setpoint: Setpoint) -> tuple[list[float], list[float]]:
        """One tick: ``(γ, r)``, the inputs (clamped to the vehicle's limits) for the
        feedback ``state`` (12 values) and the 12-state reference ``r`` it tracked."""
        raise NotImplementedError

    def reference(self, setpoint: Setpoint) -> list[float]:
        """The 12-state reference the law tracks for ``setpoint`` (position, velocity,
        the attitude that flies it, zero rates)."""
        raise NotImplementedError

    def carry_on_from(self, other: "ControlLaw") -> None:
        """Take over the state of ``other``, the law this one replaces at run time
        (a change of its parameters); a law without a state has nothing to take."""

    def summary(self) -> str:
        """One line for the start-up log: what the law is and how it was designed."""
        return self.name

    def figures(self) -> dict[str, Any]:
        """What the law's design shows, for a run's figures (none by default)."""
        return {}


def feed_forward(params: VehicleParams, velocity_mps: Sequence[float],
                 acceleration_mps2: Sequence[float], yaw_rad: float
                 ) -> tuple[float, float, float]:
    """Thrust and attitude that produce a world acceleration at a world velocity.

    Solves ``R(φ, θ, ψ)·[0, 0, T/m] = a + g·ẑ + (k_d/m)·v`` for the total thrust
    ``T`` and the roll ``φ`` and pitch ``θ`` at the given yaw. The wind and its
    air drag are unknown to the controller; the feedback takes them up.

    Returns
    -------
    (thrust_n, roll_rad, pitch_rad)
    """
    drag = params.linear_drag_nspm / params.mass_kg
    fx = acceleration_mps2[0] + drag * velocity_mps[0]
    fy = acceleration_mps2[1] + drag * velocity_mps[1]
    fz = acceleration_mps2[2] + drag * velocity_mps[2] + params.gravity_mps2
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    # The force direction in the yaw-aligned frame is [sθcφ, −sφ, cθcφ].
    fx_yaw = c * fx + s * fy
    fy_yaw = -s * fx + c * fy
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    roll = math.asin(max(-1.0, min(1.0, -fy_yaw / norm)))
    pitch = math.atan2(fx_yaw, fz)
    return params.mass_kg * norm, roll, pitch
