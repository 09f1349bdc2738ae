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

"""What an accelerometer reads: the specific force in flight and at rest, and its Jacobians."""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

from quad_ros.core.vehicle.frames import rotation_matrix, world_to_body
from quad_ros.core.vehicle.model import INPUT_SIZE, STATE_SIZE, VELOCITY, derivative
from quad_ros.core.vehicle.params import VehicleParams


#: The air the nonlinear filters assume: still, so the model keeps the quadratic
#: drag of moving through it (``½ρC_D A|ṗ|ṗ``) but knows no wind.
STILL_AIR = (0.0, 0.0, 0.0)


def specific_force(x: Sequence[float], gamma: Sequence[float], params: VehicleParams) -> np.ndarray:
    """What an ideal accelerometer reads in :data:`STILL_AIR`: ``f = Rᵀ(p̈ + g ẑ)``, body frame.

    Parameters
    ----------
    x : sequence of 12 floats
        State.
    gamma : sequence of 4 floats
        Inputs applied, squared rotor speeds.
    params : VehicleParams

    Returns
    -------
    ndarray, shape (3,)
        Specific force, m/s² (``[0, 0, g]`` at hover).
    """
    xdot = derivative(x, gamma, params, STILL_AIR)
    rotation = rotation_matrix(x[6], x[7], x[8])
    return np.array(world_to_body(rotation, (xdot[3], xdot[4], xdot[5] + params.gravity_mps2)))


def specific_force_jacobian(x: Sequence[float], gamma: Sequence[float],
                            params: VehicleParams) -> np.ndarray:
    """``∂f/∂x`` of :func:`specific_force`, shape (3, 12), analytic.

    With ``a(v) = −(k_d/m)v − (c/m)|v|v`` the drag acceleration in still air
    (``c = ½ρC_D A``), ``f = [0, 0, kΣγ/m] + Rᵀ a``: it depends on velocity
    and attitude only, so the position and rate columns are zero. ``γ`` enters
    only the thrust term, which has no state derivative.
    """
    m = params.mass_kg
    v = np.asarray(x[3:6], dtype=float)
    phi, theta, psi = float(x[6]), float(x[7]), float(x[8])
    speed = math.sqrt(float(v @ v))
    c = params.wind_drag_factor / m
    drag = -(params.linear_drag_nspm / m + c * speed) * v
    d_drag = -(params.linear_drag_nspm / m + c * speed) * np.eye(3)
    if speed > 0.0:
        d_drag -= (c / speed) * np.outer(v, v)
    # Rᵀ = Rx(φ)ᵀ Ry(θ)ᵀ Rz(ψ)ᵀ and the derivative of each factor.
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    rx_t = np.array([[1.0, 0.0, 0.0], [0.0, cf, sf], [0.0, -sf, cf]])
    ry_t = np.array([[ct, 0.0, -st], [0.0, 1.0, 0.0], [st, 0.0, ct]])
    rz_t = np.array([[cp, sp, 0.0], [-sp, cp, 0.0], [0.0, 0.0, 1.0]])
    d_rx_t = np.array([[0.0, 0.0, 0.0], [0.0, -sf, cf], [0.0, -cf, -sf]])
    d_ry_t = np.array([[-st, 0.0, -ct], [0.0, 0.0, 0.0], [ct, 0.0, -st]])
    d_rz_t = np.array([[-sp, cp, 0.0], [-cp, -sp, 0.0], [0.0, 0.0, 0.0]])
    drag_yawed = rz_t @ drag
    drag_level = ry_t @ drag_yawed
    jacobian = np.zeros((3, STATE_SIZE))
    jacobian[:, VELOCITY] = rx_t @ ry_t @ rz_t @ d_drag
    jacobian[:, 6] = d_rx_t @ drag_level
    jacobian[:, 7] = rx_t @ (d_ry_t @ drag_yawed)
    jacobian[:, 8] = rx_t @ (ry_t @ (d_rz_t @ drag))
    return jacobian


def hover_specific_force_model(params: VehicleParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The specific force linearised at hover: ``f ≈ C_f x + D_f (γ − u0) + f_hover``.

    From ``f = [0, 0, kΣγ/m] − (k_d/m)·Rᵀṗ + Rᵀ F_wind/m`` at ``ṗ = 0``, ``Θ = 0``:
    ``∂f/∂ṗ = −(k_d/m) I`` (the quadratic wind drag has zero slope there), the
    attitude enters only through ``Rᵀṗ`` and so drops out, and ``∂f_z/∂γ_i = k/m``.

    Returns
    -------
    C_f : ndarray, shape (3, 12)
        ``−k_d/m`` on the three velocity columns, 1/s.
    D_f : ndarray, shape (3, 4)
        ``k/m`` on the z row, m/s² per unit γ.
    f_hover : ndarray, shape (3,)
        ``[0, 0, g]``, m/s².
    """
    drag = params.linear_drag_nspm / params.mass_kg
    C_f = np.zeros((3, STATE_SIZE))
    C_f[:, VELOCITY] = -drag * np.eye(3)
    D_f = np.zeros((3, INPUT_SIZE))
    D_f[2, :] = params.thrust_coefficient / params.mass_kg
    return C_f, D_f, np.array([0.0, 0.0, params.gravity_mps2])


def resting_specific_force(x: Sequence[float], params: VehicleParams) -> np.ndarray:
    """What an ideal accelerometer reads on a vehicle at rest: ``f = Rᵀ g ẑ``, body frame.

    ``g·[−sin θ, cos θ sin φ, cos θ cos φ]``, m/s² (``[0, 0, g]`` level): the
    ground's support, whatever the rotors do.
    """
    phi, theta = float(x[6]), float(x[7])
    g = params.gravity_mps2
    ct = math.cos(theta)
    return np.array([-g * math.sin(theta), g * ct * math.sin(phi), g * ct * math.cos(phi)])


def resting_specific_force_jacobian(x: Sequence[float], params: VehicleParams) -> np.ndarray:
    """``∂f/∂x`` of :func:`resting_specific_force`, shape (3, 12): roll and pitch only."""
    phi, theta = float(x[6]), float(x[7])
    g = params.gravity_mps2
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    jacobian = np.zeros((3, STATE_SIZE))
    jacobian[:, 6] = [0.0, g * ct * cf, -g * ct * sf]
    jacobian[:, 7] = [-g * ct, -g * st * sf, -g * st * cf]
    return jacobian
