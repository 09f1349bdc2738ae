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

"""Jacobian linearisation of the nonlinear model (Q2) and the linear plant model.

The operating point of the hover studies is the hover equilibrium, with every
``γ_i = mg/(4k)``; the seed's ``γ_i = 0`` is not an equilibrium (correction 1 of docs/model.md).
:func:`jacobians` gives the analytic ``A = ∂f/∂x`` and ``B = ∂f/∂γ`` of
:func:`quad_ros.core.vehicle.model.derivative` at any operating point, and
:class:`LinearModel` turns them into a drop-in ``dynamics`` for
:class:`quad_ros.core.vehicle.model.Quadcopter` (plant ``model: linear``).
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from quad_ros.core.vehicle.model import INPUT_SIZE, STATE_SIZE, ZERO3, derivative
from quad_ros.core.vehicle.params import VehicleParams


def hover_trim(params: VehicleParams, position_m: Sequence[float] = ZERO3,
               yaw_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """The hover equilibrium: level, at rest, every rotor at ``γ = mg/(4k)``.

    Parameters
    ----------
    params : VehicleParams
    position_m : sequence of 3 floats
        World position of the hover point, m. The dynamics do not depend on it.
    yaw_rad : float
        Heading ψ, rad. Any heading is an equilibrium.

    Returns
    -------
    x0 : ndarray, shape (12,)
        Trim state.
    u0 : ndarray, shape (4,)
        Trim input, all equal to ``params.hover_gamma``.
    """
    if len(position_m) != 3:
        raise ValueError(f"position_m must have 3 elements, got {len(position_m)}")
    x0 = np.zeros(STATE_SIZE)
    x0[0:3] = position_m
    x0[8] = yaw_rad
    u0 = np.full(INPUT_SIZE, params.hover_gamma)
    return x0, u0


def jacobians(params: VehicleParams, x0: Sequence[float], u0: Sequence[float],
              wind_mps: Sequence[float] = ZERO3) -> tuple[np.ndarray, np.ndarray]:
    """Analytic Jacobians of the nonlinear model at an operating point.

    Parameters
    ----------
    params : VehicleParams
    x0 : sequence of 12 floats
        Operating state (any, not only an equilibrium); ``|θ| < 90°``.
    u0 : sequence of 4 floats
        Operating input γ.
    wind_mps : sequence of 3 floats
        Wind velocity in the world frame at the operating point, m/s.

    Returns
    -------
    A : ndarray, shape (12, 12)
        ``∂f/∂x`` at ``(x0, u0)``.
    B : ndarray, shape (12, 4)
        ``∂f/∂γ`` at ``(x0, u0)``.

    Notes
    -----
    The terms are those of :func:`quad_ros.core.vehicle.model.derivative`: the thrust
    direction ``R(Θ)·ẑ`` and its attitude derivatives, the linear drag and the
    derivative of the wind force ``c|r|r/m`` (``r = v_wind − ṗ``) with respect to
    the velocity, ``−(c/m)(|r| I + r rᵀ/|r|)`` (zero at ``r = 0``), the Euler
    kinematics ``W(Θ)⁻¹ω`` and the gyroscopic terms of ``ω × Iω``.
    """
    x = np.asarray(x0, dtype=float)
    u = np.asarray(u0, dtype=float)
    if x.shape != (STATE_SIZE,) or u.shape != (INPUT_SIZE,):
        raise ValueError(f"x0 must have shape (12,) and u0 (4,), got {x.shape} and {u.shape}")
    p = params
    m = p.mass_kg
    ixx, iyy, izz = p.inertia_kgm2
    vel = x[3:6]
    phi, theta, psi = x[6:9]
    wx, wy, wz = x[9:12]
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    thrust_per_mass = p.thrust_coefficient * float(u.sum()) / m

    A = np.zeros((STATE_SIZE, STATE_SIZE))
    B = np.zeros((STATE_SIZE, INPUT_SIZE))

    # ṗ = v
    A[0:3, 3:6] = np.eye(3)

    # p̈ = (T/m)·R(Θ)ẑ − (k_d/m)·v + (c/m)|r|r − g ẑ
    thrust_direction = np.array([cp * st * cf + sp * sf, sp * st * cf - cp * sf, ct * cf])
    d_direction = np.array([  # columns ∂/∂φ, ∂/∂θ, ∂/∂ψ of R(Θ)ẑ
        [-cp * st * sf + sp * cf, cp * ct * cf, -sp * st * cf + cp * sf],
        [-sp * st * sf - cp * cf, sp * ct * cf, cp * st * cf + sp * sf],
        [-ct * sf, -st * cf, 0.0],
    ])
    A[3:6, 6:9] = thrust_per_mass * d_direction
    relative = np.asarray(wind_mps, dtype=float) - vel
    speed = float(np.linalg.norm(relative))
    d_wind = np.zeros((3, 3))
    if speed > 0.0:
        # ∂(|r|r)/∂r = |r| I + r rᵀ/|r|, and ∂r/∂v = −I.
        d_wind = -(p.wind_drag_factor / m) * (speed * np.eye(3)
                                              + np.outer(relative, relative) / speed)
    A[3:6, 3:6] = -(p.linear_drag_nspm / m) * np.eye(3) + d_wind
    B[3:6, :] = (p.thrust_coefficient / m) * thrust_direction[:, None]

    # Θ̇ = W(Θ)⁻¹ω
    tt = st / ct
    sec2 = 1.0 / (ct * ct)
    A[6, 6] = cf * tt * wy - sf * tt * wz
    A[6, 7] = (sf * wy + cf * wz) * sec2
    A[6, 9:12] = (1.0, sf * tt, cf * tt)
    A[7, 6] = -sf * wy - cf * wz
    A[7, 9:12] = (0.0, cf, -sf)
    A[8, 6] = (cf * wy - sf * wz) / ct
    A[8, 7] = (sf * wy + cf * wz) * st * sec2
    A[8, 9:12] = (0.0, sf / ct, cf / ct)

    # ω̇ = I⁻¹(τ − ω × Iω), I diagonal
    A[9, 10:12] = ((iyy - izz) * wz / ixx, (iyy - izz) * wy / ixx)
    A[10, 9] = (izz - ixx) * wz / iyy
    A[10, 11] = (izz - ixx) * wx / iyy
    A[11, 9:11] = ((ixx - iyy) * wy / izz, (ixx - iyy) * wx / izz)
    lk = p.arm_length_m * p.thrust_coefficient
    B[9, :] = (lk / ixx, 0.0, -lk / ixx, 0.0)
    B[10, :] = (0.0, lk / iyy, 0.0, -lk / iyy)
    b = p.yaw_torque_coefficient / izz
    B[11, :] = (b, -b, b, -b)
    return A, B


def hover_jacobians(params: VehicleParams, yaw_rad: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of :func:`jacobians` at :func:`hover_trim`, no wind; shapes (12, 12), (12, 4)."""
    x0, u0 = hover_trim(params, yaw_rad=yaw_rad)
    return jacobians(params, x0, u0)


def _sparse_rows(matrix: np.ndarray) -> tuple[tuple[tuple[int, float], ...], ...]:
    """Rows of a matrix as tuples of ``(column, value)`` for its non-zero entries."""
    return tuple(tuple((int(j), float(row[j])) for j in np.flatnonzero(row)) for row in matrix)


class LinearModel:
    """The linearised plant ``ẋ = f(x0, u0) + A(x − x0) + B(γ − u0) + wind``.

    A callable ``f(x, γ, wind_mps) -> ẋ`` (list of 12 floats) with the signature
    of the ``dynamics`` argument of :class:`quad_ros.core.vehicle.model.Quadcopter`.
    ``f(x0, u0)`` is zero at an equilibrium; keeping it makes the model the
    first-order expansion at any operating point.

    Parameters
    ----------
    params : VehicleParams
    x0 : sequence of 12 floats, optional
        Operating state; default the hover trim at the origin.
    u0 : sequence of 4 floats, optional
        Operating input; default the hover input.

    Notes
    -----
    Wind: ``A`` and ``B`` are taken without wind, and the wind enters as an
    exogenous force on the velocity rows, the drag the wind puts on a vehicle
    moving at the operating velocity ``v0``:
    ``c·|v_w − v0|(v_w − v0)/m − c·|v0|(−v0)/m``, with ``c = ½ρC_D A``.
    Linearising the wind force itself would drop it entirely at hover, where its
    derivative vanishes; evaluating it at the current velocity would make the
    model nonlinear. What this leaves out is the change of the wind drag with the
    vehicle's own velocity, a damping of about ``2c|v_w|/m`` (0.03 s⁻¹ for a
    1 m/s wind with the defaults), small next to ``k_d/m`` (0.67 s⁻¹).

    The evaluation is pure float over the non-zero entries of ``A`` and ``B``
    (23 of them at hover): it runs four times per physics step.
    """

    def __init__(self, params: VehicleParams, x0: Sequence[float] | None = None,
                 u0: Sequence[float] | None = None) -> None:
        trim_x, trim_u = hover_trim(params)
        x0_arr = trim_x if x0 is None else np.asarray(x0, dtype=float)
        u0_arr = trim_u if u0 is None else np.asarray(u0, dtype=float)
        A, B = jacobians(params, x0_arr, u0_arr)
        self.params = params
        self.x0 = x0_arr.copy()
        self.u0 = u0_arr.copy()
        self.A = A
        self.B = B
        for array in (self.x0, self.u0, self.A, self.B):
            array.flags.writeable = False
        f0 = np.asarray(derivative(x0_arr, u0_arr, params), dtype=float)
        # Everything constant folds into one offset: ẋ = c + A x + B γ.
        self._offset = tuple(float(v) for v in f0 - A @ x0_arr - B @ u0_arr)
        self._a_rows = _sparse_rows(A)
        self._b_rows = _sparse_rows(B)
        self._v0 = tuple(float(v) for v in x0_arr[3:6])
        self._wind_per_mass = params.wind_drag_factor / params.mass_kg
        # Wind force at the operating velocity in still air, already inside f0.
        vx, vy, vz = self._v0
        still = self._wind_per_mass * math.sqrt(vx * vx + vy * vy + vz * vz)
        self._still_air = (-still * vx, -still * vy, -still * vz)

    def wind_acceleration(self, wind_mps: Sequence[float]) -> tuple[float, float, float]:
        """Acceleration the wind adds to the linear model, m/s², world frame, shape (3,)."""
        rx = wind_mps[0] - self._v0[0]
        ry = wind_mps[1] - self._v0[1]
        rz = wind_mps[2] - self._v0[2]
        scale = self._wind_per_mass * math.sqrt(rx * rx + ry * ry + rz * rz)
        s0 = self._still_air
        return scale * rx - s0[0], scale * ry - s0[1], scale * rz - s0[2]

    def __call__(self, x: Sequence[float], gamma: Sequence[float],
                 wind_mps: Sequence[float] | None = None) -> list[float]:
        """ẋ of the linear model: list of 12 floats (state and input as in the nonlinear model)."""
        out = list(self._offset)
        for i, row in enumerate(self._a_rows):
            acc = out[i]
            for j, a in row:
                acc += a * x[j]
            out[i] = acc
        for i, row in enumerate(self._b_rows):
            acc = out[i]
            for j, b in row:
                acc += b * gamma[j]
            out[i] = acc
        if wind_mps is not None:
            ax, ay, az = self.wind_acceleration(wind_mps)
            out[3] += ax
            out[4] += ay
            out[5] += az
        return out


def linear_dynamics(params: VehicleParams, x0: Sequence[float] | None = None,
                    u0: Sequence[float] | None = None) -> LinearModel:
    """The linear plant at ``(x0, u0)`` (default hover), as a ``Quadcopter`` ``dynamics``.

    See :class:`LinearModel`.
    """
    return LinearModel(params, x0, u0)
