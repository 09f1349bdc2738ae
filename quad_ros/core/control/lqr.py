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

"""The run-time control law: ``γ = γ_ff − K (x − r)``, clamped to the input limits.

``K`` comes from :mod:`quad_ros.core.control.design` (``control.dlqr`` or
``control.place`` on the ZOH hover model). The reference state ``r`` and the
feed-forward input ``γ_ff`` come from the setpoint: this vehicle is slow (a
0.3 kg body with 0.2 N·s/m drag), so tracking a moving setpoint with hover
feed-forward alone lags it by decimetres. Inverting the translational dynamics
for the setpoint's acceleration and velocity gives the thrust and the attitude
that fly it, and the LQR only corrects the residual.

Landing (:class:`LandingSettings`, :meth:`TrackingController.track`). The
vehicle meets the ground where its estimate is wrong by, centimetres before or
after the setpoint does, and from that first contact on it must stay down. The
ground holds a vehicle whose thrust does not exceed its weight, so:

1. once the setpoint descends with it, or the feedback's height, below
   ``descent_height_m``, and while it rests on the ground, the collective
   thrust stays between ``W − k_d·v_max`` and the weight ``W`` (``v_max`` =
   ``max_descent_speed_mps``): the vehicle never climbs back, whenever the
   ground comes, and never sinks faster than ``v_max`` (the drag at ``v_max``
   balances the lowest thrust), whatever its estimate says;
2. once the setpoint rests on the ground, the height reference is put
   ``press_m`` below it, so the thrust goes to the bottom of that band and a
   vehicle still in the air comes down at ``v_max`` at most;
3. once, in addition, the estimate has been at most ``touchdown_height_m``
   high and moving vertically at most ``touchdown_speed_mps`` for
   ``touchdown_hold_s``, the vehicle has landed: the rotors idle (γ_min)
   until the setpoint leaves the ground again.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

from quad_ros.core.vehicle.frames import wrap_angle
from quad_ros.core.vehicle.model import clamp_inputs
from quad_ros.core.vehicle.params import VehicleParams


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


#: Landing phases of a setpoint (:meth:`TrackingController.landing_phase`).
FLYING, DESCENT, ON_GROUND = "flying", "descent", "on_ground"

#: The top of the landing band, as a share of the weight: 1 ‰ below it (3 mN by
#: default), so that neither the air's vertical force on a vehicle at rest (under
#: 1 mN in the shipped winds) nor the rounding of the command on its way to the
#: plant (rotor speeds √γ, squared again) can lift it.
_WEIGHT_SHARE = 0.999


@dataclass(frozen=True)
class LandingSettings:
    """How the controller lands (see the module docstring), the ``landing.*`` parameters.

    Attributes
    ----------
    press_m : float
        Height reference below a setpoint resting on the ground, m (≥ 0).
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


class TrackingController:
    """Full-state feedback around a feed-forward trajectory.

    Parameters
    ----------
    params : VehicleParams
    gain : (4, 12) array_like
        Feedback gain ``K``.
    use_feed_forward : bool
        With ``False`` the law is the seed's ``γ = γ_hover − K(x − r)`` with ``r``
        holding only the setpoint's position, velocity and yaw.
    landing : LandingSettings
        How :meth:`track` lands.
    period_s : float
        The control period, s: :meth:`track` is called once per period.

    Attributes
    ----------
    landed : bool
        Whether the vehicle has landed on a setpoint resting on the ground, and
        the rotors idle (:meth:`track`'s state from tick to tick).
    """

    def __init__(self, params: VehicleParams, gain: Sequence[Sequence[float]],
                 use_feed_forward: bool = True,
                 landing: LandingSettings = LandingSettings(), period_s: float = 0.01) -> None:
        self.params = params
        self.landing = landing
        self.period_s = float(period_s)
        self._touching_s = 0.0  # how long the estimate has looked landed
        self.gain = [[float(v) for v in row] for row in gain]
        if len(self.gain) != 4 or any(len(row) != 12 for row in self.gain):
            raise ValueError("gain must be 4x12")
        self.use_feed_forward = use_feed_forward
        self.landed = False

    def reference(self, position_m: Sequence[float], velocity_mps: Sequence[float],
                  acceleration_mps2: Sequence[float], yaw_rad: float
                  ) -> tuple[list[float], float]:
        """Reference state ``r`` (12,) and per-rotor feed-forward input ``γ_ff``."""
        p = self.params
        if self.use_feed_forward:
            thrust, roll, pitch = feed_forward(p, velocity_mps, acceleration_mps2, yaw_rad)
            gamma_ff = thrust / (4.0 * p.thrust_coefficient)
        else:
            roll = pitch = 0.0
            gamma_ff = p.hover_gamma
        r = [*position_m, *velocity_mps, roll, pitch, yaw_rad, 0.0, 0.0, 0.0]
        if _resting_on_ground(position_m, velocity_mps, acceleration_mps2):
            r[2] = -self.landing.press_m
        return r, gamma_ff

    def landing_phase(self, position_m: Sequence[float], velocity_mps: Sequence[float],
                      acceleration_mps2: Sequence[float], height_m: float) -> str:
        """:data:`ON_GROUND` for a setpoint resting on the ground (z ≤ 0, at rest);
        :data:`DESCENT` for one descending while it, or the feedback's height
        ``height_m``, is at most ``descent_height_m`` up; else :data:`FLYING`."""
        if _resting_on_ground(position_m, velocity_mps, acceleration_mps2):
            return ON_GROUND
        if velocity_mps[2] < 0.0 and min(position_m[2], height_m) <= self.landing.descent_height_m:
            return DESCENT
        return FLYING

    def track(self, state: Sequence[float], position_m: Sequence[float],
              velocity_mps: Sequence[float], acceleration_mps2: Sequence[float],
              yaw_rad: float) -> tuple[list[float], list[float]]:
        """One tick of the controller: ``(γ, r)`` for the feedback ``state`` and the
        setpoint, landing as the module docstring says (this updates :attr:`landed`).
        The node and the no-ROS loop both call this."""
        r, gamma_ff = self.reference(position_m, velocity_mps, acceleration_mps2, yaw_rad)
        phase = self.landing_phase(position_m, velocity_mps, acceleration_mps2, state[2])
        if phase != ON_GROUND:
            self.landed = False
            self._touching_s = 0.0
        elif not self.landed:
            landing = self.landing
            if (state[2] <= landing.touchdown_height_m
                    and abs(state[5]) <= landing.touchdown_speed_mps):
                self._touching_s += self.period_s
            else:
                self._touching_s = 0.0
            self.landed = self._touching_s >= landing.touchdown_hold_s - 0.5 * self.period_s
        if self.landed:
            return [self.params.gamma_min] * 4, r
        gamma = self.command(state, r, gamma_ff)
        if phase != FLYING:
            gamma = self.landing_band(gamma)
        return gamma, r

    def carry_on_from(self, other: "TrackingController") -> None:
        """Take over the landing state of ``other`` (the law this one retunes)."""
        self.landed = other.landed
        self._touching_s = other._touching_s

    def landing_band(self, gamma: Sequence[float]) -> list[float]:
        """γ (within the limits) moved to a collective thrust inside the landing band
        ``[W − k_d·v_max, 0.999·W]``: every rotor by the same amount, so the
        torques stay as they are, unless a rotor limit is in the way."""
        p = self.params
        k = p.thrust_coefficient
        weight = p.mass_kg * p.gravity_mps2
        high = _WEIGHT_SHARE * weight / k
        low = min(high, (weight - p.linear_drag_nspm * self.landing.max_descent_speed_mps) / k)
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

    def command(self, state: Sequence[float], reference: Sequence[float],
                gamma_ff: float) -> list[float]:
        """``γ = γ_ff − K (x − r)`` clamped to the limits; the yaw error is wrapped."""
        error = [state[i] - reference[i] for i in range(12)]
        error[8] = wrap_angle(error[8])
        gamma = [gamma_ff - sum(k * e for k, e in zip(row, error)) for row in self.gain]
        return clamp_inputs(gamma, self.params)


def _resting_on_ground(position_m: Sequence[float], velocity_mps: Sequence[float],
                       acceleration_mps2: Sequence[float]) -> bool:
    """Whether a setpoint rests on the ground: at or below z = 0, not moving."""
    return position_m[2] <= 0.0 and not any(velocity_mps) and not any(acceleration_mps2)
