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

"""Linear models offline: the source's operating point, the controller designs, model gaps.

What Q2 and Q3 of the report compute with the core from the parameter files,
beside what the graph flies.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from quad_ros.core.control.design import design_from_params, discretize, reachability_rank
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.vehicle.frames import wrap_angle
from quad_ros.core.vehicle.linearize import hover_trim, jacobians, linear_dynamics
from quad_ros.core.vehicle.params import VehicleParams


def seed_operating_point(vehicle: VehicleParams, x0: Sequence[float], dt_s: float,
                         ticks: int) -> dict[str, Any]:
    """The source's linear model, linearised at γ = 0 and used as ``ẋ = A x + B γ``.

    Offline, with the core: :func:`quad_ros.core.vehicle.linearize.jacobians` at the hover
    state with γ = 0, no ``f(x0, u0)`` offset (the source treats the point as an
    equilibrium), driven by the hover inputs; and the hover-trim linear model of
    this project for comparison. Both are exact ZOH recursions (constant input).
    """
    x0 = np.asarray(x0, dtype=float)
    _, u_hover = hover_trim(vehicle)
    A0, B0 = jacobians(vehicle, x0, np.zeros(4))
    Ad0, Bd0 = discretize(A0, B0, dt_s)
    hover = linear_dynamics(vehicle)
    Ah, Bh = hover.A, hover.B
    offset = np.asarray(hover(np.zeros(12), np.zeros(4)), dtype=float)  # f(x0,u0) − A x0 − B u0
    Adh, Bdh = discretize(Ah, np.column_stack([Bh, offset]), dt_s)
    seed = np.empty((ticks, 12))
    trim = np.empty((ticks, 12))
    seed[0] = trim[0] = x0
    u_aug = np.append(u_hover, 1.0)
    for k in range(1, ticks):
        seed[k] = Ad0 @ seed[k - 1] + Bd0 @ u_hover
        trim[k] = Adh @ trim[k - 1] + Bdh @ u_aug
    Ad, Bd = discretize(*jacobians(vehicle, *hover_trim(vehicle)), dt_s)
    return {"time_s": np.arange(ticks) * dt_s, "seed": seed, "trim": trim,
            "rank_seed": reachability_rank(Ad0, Bd0), "rank_hover": reachability_rank(Ad, Bd),
            "tilt_block_seed": A0[3:6, 6:9], "tilt_block_hover": Ah[3:6, 6:9]}


def designs(vehicle: VehicleParams, controller: dict[str, Any], dt_s: float) -> dict[str, Any]:
    """LQR and pole-placement designs at ``dt_s`` (a failed design: its one-line reason)."""
    out: dict[str, Any] = {}
    for method in ("lqr", "place"):
        try:
            out[method] = design_from_params(vehicle, {**controller, "method": method}, dt_s)
        except ParameterError as error:
            out[method] = str(error)
    return out


def model_gap(nonlinear: np.ndarray, linear: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Distance between two runs' states at the same ticks: position (m) and Euler angles (rad).

    ``|p_a − p_b|`` and ``|wrap(Θ_a − Θ_b)|`` of (N, 12) states, each of shape (N,):
    the angle gap is taken on the circle, so a yaw of π against −π is no gap.
    """
    nonlinear, linear = np.asarray(nonlinear, dtype=float), np.asarray(linear, dtype=float)
    position = np.linalg.norm(nonlinear[:, 0:3] - linear[:, 0:3], axis=1)
    angle = np.linalg.norm(wrap_angle(nonlinear[:, 6:9] - linear[:, 6:9]), axis=1)
    return position, angle
