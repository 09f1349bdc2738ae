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

"""Landing: what wraps any control law so that the vehicle comes down and stays down.

The vehicle meets the ground where its estimate is wrong by, centimetres before
or after the setpoint does, and from that first contact on it must stay down.
The ground holds a vehicle whose thrust does not exceed its weight, so
:class:`Landing` acts on the law's inputs (:meth:`Landing.track`):

1. once the setpoint descends with it, or the feedback's height, below
   ``descent_height_m``, and while it rests on the ground, the collective
   thrust stays between ``W − k_d·v_max`` and the weight ``W`` (``v_max`` =
   ``max_descent_speed_mps``): the vehicle never climbs back, whenever the
   ground comes, and never sinks faster than ``v_max`` (the drag at ``v_max``
   balances the lowest thrust), whatever its estimate says;
2. once the setpoint rests on the ground, the law is given a setpoint
   ``press_m`` below the ground, so the thrust goes to the bottom of that band
   and a vehicle still in the air comes down at ``v_max`` at most;
3. once, in addition, the estimate has been at most ``touchdown_height_m``
   high and moving vertically at most ``touchdown_speed_mps`` for
   ``touchdown_hold_s``, the vehicle has landed: the rotors idle (γ_min)
   until the setpoint leaves the ground again.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

from quad_ros.core.control.law import ControlLaw
from quad_ros.core.trajectory import Setpoint
from quad_ros.core.vehicle.model import clamp_inputs
from quad_ros.core.vehicle.params import VehicleParams

#: Landing phases of a setpoint (:meth:`Landing.phase`).
FLYING, DESCENT, ON_GROUND = "flying", "descent", "on_ground"

#: The top of the landing band, as a share of the weight: 1 ‰ below it (3 mN by
#: default), so that neither the air's vertical force on a vehicle at rest (under
#: 1 mN in the shipped winds) nor the rounding of the command on its way to the
#: plant (rotor speeds √γ, squared again) can lift it.
_WEIGHT_SHARE = 0.999


@dataclass(frozen=True)
class LandingSettings:
    """How the vehicle lands (see the module docstring), the ``landing.*`` parameters.

    Attributes
    ----------
    press_m : float
        Height of the setpoint given to the law below one resting on the ground, m (≥ 0).
    descent_height_m : float
        Height (of the setpoint or the feedback) below which a descending
        setpoint keeps the thrust in the landing band, m (≥ 0).
    max_descent_speed_mps : float
        ``v_max``: the landing band's lowest thrust is ``W − k_d·v_max``, m/s (> 0).
    touchdown_height_m : float
        Estimated height at or below which the vehicle may count as landed, m.
    touchdown_speed_mps : float
        Estimated vertical speed at or below which it may count as landed, m/s.
    touchdown_hold_s : float
        How long both must hold, with the setpoint on the ground, before the
        vehicle counts as landed, s.
    """

    press_m: float = 0.05
    descent_height_m: float = 0.3
    max_descent_speed_mps: float = 0.12
    touchdown_height_m: float = 0.05
    touchdown_speed_mps: float = 0.1
    touchdown_hold_s: float = 1.0


def resting_on_ground(setpoint: Setpoint) -> bool:
    """Whether a setpoint rests on the ground: at or below z = 0, not moving."""
    return (setpoint.position_m[2] <= 0.0 and not any(setpoint.velocity_mps)
            and not any(setpoint.acceleration_mps2))


class Landing:
    """A control law with the landing of the module docstring around it.

    Parameters
    ----------
    law : ControlLaw
    params : VehicleParams
    settings : LandingSettings
    period_s : float
        The control period, s: :meth:`track` is called once per period.

    Attributes
    ----------
    landed : bool
        Whether the vehicle has landed on a setpoint resting on the ground, and
        the rotors idle (:meth:`track`'s state from tick to tick).
    """

    def __init__(self, law: ControlLaw, params: VehicleParams,
                 settings: LandingSettings = LandingSettings(), period_s: float = 0.01) -> None:
        self.law = law
        self.params = params
        self.settings = settings
        self.period_s = float(period_s)
        self.landed = False
        self._touching_s = 0.0  # how long the estimate has looked landed

    def phase(self, setpoint: Setpoint, height_m: float) -> str:
        """:data:`ON_GROUND` for a setpoint resting on the ground (z ≤ 0, at rest);
        :data:`DESCENT` for one descending while it, or the feedback's height
        ``height_m``, is at most ``descent_height_m`` up; else :data:`FLYING`."""
        if resting_on_ground(setpoint):
            return ON_GROUND
        if setpoint.velocity_mps[2] < 0.0 and \
                min(setpoint.position_m[2], height_m) <= self.settings.descent_height_m:
            return DESCENT
        return FLYING

    def pressed(self, setpoint: Setpoint) -> Setpoint:
        """The setpoint the law is given for one resting on the ground: ``press_m`` under it."""
        x, y, _ = setpoint.position_m
        return setpoint._replace(position_m=(x, y, -self.settings.press_m))

    def reference(self, setpoint: Setpoint) -> list[float]:
        """The law's 12-state reference for ``setpoint`` (pressed when on the ground)."""
        return self.law.reference(self.pressed(setpoint) if resting_on_ground(setpoint)
                                  else setpoint)

    def track(self, state: Sequence[float], setpoint: Setpoint) -> tuple[list[float], list[float]]:
        """One tick of the controller: ``(γ, r)`` for the feedback ``state`` and the
        setpoint, landing as the module docstring says (this updates :attr:`landed`).
        The node and the no-ROS loop both call this."""
        phase = self.phase(setpoint, state[2])
        target = self.pressed(setpoint) if phase == ON_GROUND else setpoint
        if phase != ON_GROUND:
            self.landed = False
            self._touching_s = 0.0
        elif not self.landed:
            s = self.settings
            if state[2] <= s.touchdown_height_m and abs(state[5]) <= s.touchdown_speed_mps:
                self._touching_s += self.period_s
            else:
                self._touching_s = 0.0
            self.landed = self._touching_s >= s.touchdown_hold_s - 0.5 * self.period_s
        if self.landed:
            return [self.params.gamma_min] * 4, self.law.reference(target)
        gamma, r = self.law.track(state, target)
        if phase != FLYING:
            gamma = self.band(gamma)
        return gamma, r

    def carry_on_from(self, other: "Landing") -> None:
        """Take over the landing state of ``other`` (the one this one replaces), and
        its law's state."""
        self.landed = other.landed
        self._touching_s = other._touching_s
        self.law.carry_on_from(other.law)

    def band(self, gamma: Sequence[float]) -> list[float]:
        """γ (within the limits) moved to a collective thrust inside the landing band
        ``[W − k_d·v_max, 0.999·W]``: every rotor by the same amount, so the
        torques stay as they are, unless a rotor limit is in the way."""
        p = self.params
        k = p.thrust_coefficient
        weight = p.mass_kg * p.gravity_mps2
        high = _WEIGHT_SHARE * weight / k
        low = min(high, (weight - p.linear_drag_nspm * self.settings.max_descent_speed_mps) / k)
        total = sum(gamma)
        target = high if total > high else low if total < low else total
        if target == total:
            return list(gamma)
        gamma = clamp_inputs([g + 0.25 * (target - total) for g in gamma], p)
        total = sum(gamma)
        if total > high:
            # A rotor held at γ_min took less than its share: the others' excess
            # above γ_min scaled down alike (γ_min is far below the hover input).
            lowest = p.gamma_min
            scale = (high - 4.0 * lowest) / (total - 4.0 * lowest)
            gamma = [lowest + (g - lowest) * scale for g in gamma]
        return gamma
