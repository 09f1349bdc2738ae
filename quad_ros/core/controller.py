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

``K`` comes from :mod:`quad_ros.core.design` (``control.dlqr`` or
``control.place`` on the ZOH hover model). The reference state ``r`` and the
feed-forward input ``γ_ff`` come from the setpoint: this vehicle is slow (a
0.3 kg body with 0.2 N·s/m drag), so tracking a moving setpoint with hover
feed-forward alone lags it by decimetres. Inverting the translational dynamics
for the setpoint's acceleration and velocity gives the thrust and the attitude
that fly it, and the LQR only corrects the residual.
"""

from __future__ import annotations

import math
from typing import Sequence

from .frames import wrap_angle
from .model import clamp_inputs
from .params import VehicleParams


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
    touchdown_press_m : float
        Landing: once the setpoint rests on the ground (z ≤ 0, no velocity), the
        height reference is put this far below it, so the vehicle settles onto
        the ground with less than its weight in thrust and stays there instead
        of hovering a hair above it for ever.
    """

    def __init__(self, params: VehicleParams, gain: Sequence[Sequence[float]],
                 use_feed_forward: bool = True, touchdown_press_m: float = 0.05) -> None:
        self.params = params
        self.touchdown_press_m = touchdown_press_m
        self.gain = [[float(v) for v in row] for row in gain]
        if len(self.gain) != 4 or any(len(row) != 12 for row in self.gain):
            raise ValueError("gain must be 4x12")
        self.use_feed_forward = use_feed_forward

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
        if position_m[2] <= 0.0 and not any(velocity_mps) and not any(acceleration_mps2):
            r[2] = -self.touchdown_press_m
        return r, gamma_ff

    def command(self, state: Sequence[float], reference: Sequence[float],
                gamma_ff: float) -> list[float]:
        """``γ = γ_ff − K (x − r)`` clamped to the limits; the yaw error is wrapped."""
        error = [state[i] - reference[i] for i in range(12)]
        error[8] = wrap_angle(error[8])
        gamma = [gamma_ff - sum(k * e for k, e in zip(row, error)) for row in self.gain]
        return clamp_inputs(gamma, self.params)
