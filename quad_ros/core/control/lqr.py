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

"""The LQR law: ``γ = γ_ff − K (x − r)``, clamped to the input limits.

``K`` comes from :mod:`quad_ros.core.control.design` (the discrete LQR, as
``control.dlqr``, or pole placement, as ``control.place``, on the ZOH hover
model; the ``method`` parameter). The reference state ``r`` and the
feed-forward input ``γ_ff`` come from the setpoint: this vehicle is slow (a
0.3 kg body with 0.2 N·s/m drag), so tracking a moving setpoint with hover
feed-forward alone lags it by decimetres. Inverting the translational dynamics
for the setpoint's acceleration and velocity gives the thrust and the attitude
that fly it (:func:`~quad_ros.core.control.law.feed_forward`), and the LQR
only corrects the residual.
"""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

from quad_ros.core.control.design import ControllerDesign, design_from_params
from quad_ros.core.control.law import ControlLaw, feed_forward
from quad_ros.core.params.getters import get_bool
from quad_ros.core.trajectory import Setpoint
from quad_ros.core.vehicle.frames import wrap_angle
from quad_ros.core.vehicle.model import clamp_inputs
from quad_ros.core.vehicle.params import VehicleParams


class LqrLaw(ControlLaw):
    """Full-state feedback around a feed-forward trajectory.

    Parameters
    ----------
    params : VehicleParams
    gain : (4, 12) array_like
        Feedback gain ``K``.
    use_feed_forward : bool
        With ``False`` the law is the seed's ``γ = γ_hover − K(x − r)`` with ``r``
        holding only the setpoint's position, velocity and yaw.
    design : ControllerDesign, optional
        The design ``K`` comes from, for the log and the figures.
    """

    name = "lqr"

    def __init__(self, params: VehicleParams, gain: Sequence[Sequence[float]],
                 use_feed_forward: bool = True, design: ControllerDesign | None = None) -> None:
        self.params = params
        self.gain = [[float(v) for v in row] for row in gain]
        if len(self.gain) != 4 or any(len(row) != 12 for row in self.gain):
            raise ValueError("gain must be 4x12")
        self.use_feed_forward = use_feed_forward
        self.design = design

    @classmethod
    def from_params(cls, vehicle: VehicleParams, values: Mapping[str, Any],
                    period_s: float) -> "LqrLaw":
        """The law of the controller's parameters (``method`` and its weights or poles,
        ``use_feed_forward``); raise ``ParameterError``."""
        design = design_from_params(vehicle, values, period_s)
        return cls(vehicle, design.K, get_bool(values, "use_feed_forward"), design)

    def reference_and_feed_forward(self, setpoint: Setpoint) -> tuple[list[float], float]:
        """Reference state ``r`` (12,) and per-rotor feed-forward input ``γ_ff``."""
        p = self.params
        if self.use_feed_forward:
            thrust, roll, pitch = feed_forward(p, setpoint.velocity_mps, setpoint.acceleration_mps2,
                                               setpoint.yaw_rad)
            gamma_ff = thrust / (4.0 * p.thrust_coefficient)
        else:
            roll = pitch = 0.0
            gamma_ff = p.hover_gamma
        r = [*setpoint.position_m, *setpoint.velocity_mps, roll, pitch, setpoint.yaw_rad,
             0.0, 0.0, 0.0]
        return r, gamma_ff

    def reference(self, setpoint: Setpoint) -> list[float]:
        return self.reference_and_feed_forward(setpoint)[0]

    def track(self, state: Sequence[float], setpoint: Setpoint) -> tuple[list[float], list[float]]:
        r, gamma_ff = self.reference_and_feed_forward(setpoint)
        return self.command(state, r, gamma_ff), r

    def command(self, state: Sequence[float], reference: Sequence[float],
                gamma_ff: float) -> list[float]:
        """``γ = γ_ff − K (x − r)`` clamped to the limits; the yaw error is wrapped."""
        error = [state[i] - reference[i] for i in range(12)]
        error[8] = wrap_angle(error[8])
        gamma = [gamma_ff - sum(k * e for k, e in zip(row, error)) for row in self.gain]
        return clamp_inputs(gamma, self.params)

    def summary(self) -> str:
        d = self.design
        if d is None:
            return "lqr: a gain given as it is"
        moduli = np.sort(np.abs(d.eigenvalues))[::-1]
        return (f"{d.summary()}; closed-loop |eigenvalues| "
                f"{np.array2string(moduli, precision=4, max_line_width=400)}")

    def figures(self) -> dict[str, Any]:
        """The design's reachability rank and closed-loop spectral radius."""
        if self.design is None:
            return {}
        return {"reachability_rank": self.design.rank,
                "spectral_radius": float(self.design.spectral_radius)}
