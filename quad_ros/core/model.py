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

"""The nonlinear 12-state quadcopter model of SPEC §2, its RK4 integrator and ground contact.

State ``x = [px, py, pz, vx, vy, vz, φ, θ, ψ, ωx, ωy, ωz]``: world (ENU) position in
m and velocity in m/s, ZYX Euler angles in rad, body (FLU) angular rates in rad/s.
Input ``γ = [γ1, γ2, γ3, γ4]``: squared rotor speeds, thrust ``k·γ_i`` each.

The derivative is written with Python floats and :mod:`math` on purpose: for a
12-state system that is about 30 times faster than small numpy arrays, and the
physics runs at 1 kHz.
"""

from __future__ import annotations

import math
from typing import Callable, Sequence

from .params import VehicleParams

STATE_SIZE = 12
INPUT_SIZE = 4

#: Index names of the state vector.
STATE_NAMES = ("px", "py", "pz", "vx", "vy", "vz", "roll", "pitch", "yaw", "wx", "wy", "wz")

Derivative = Callable[[Sequence[float], Sequence[float], Sequence[float] | None], list]

ZERO3 = (0.0, 0.0, 0.0)


def derivative(x: Sequence[float], gamma: Sequence[float], params: VehicleParams,
               wind_mps: Sequence[float] | None = None) -> list[float]:
    """ẋ = f(x, γ) of the nonlinear model, with the wind force.

    Parameters
    ----------
    x : sequence of 12 floats
        State (see module docstring).
    gamma : sequence of 4 floats
        Squared rotor speeds γ1..γ4 (not clamped here).
    params : VehicleParams
    wind_mps : sequence of 3 floats, or None
        Wind velocity in the world frame, m/s. The force is
        ``F = ½ρC_D A |v_rel| v_rel`` with ``v_rel = v_wind − ṗ`` (SPEC §2 item 2),
        so with a wind of zero it is the quadratic drag of still air. ``None``
        leaves the air model out: the course template's model of Q1–Q3, whose
        only drag is the linear ``k_d``.

    Returns
    -------
    list of 12 floats
    """
    _, _, _, vx, vy, vz, phi, theta, psi, wx, wy, wz = x
    g1, g2, g3, g4 = gamma
    p = params
    m = p.mass_kg
    ixx, iyy, izz = p.inertia_kgm2

    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)

    thrust_per_mass = p.thrust_coefficient * (g1 + g2 + g3 + g4) / m
    drag = p.linear_drag_nspm / m
    if wind_mps is None:
        rx = ry = rz = wind = 0.0
    else:
        rx = wind_mps[0] - vx
        ry = wind_mps[1] - vy
        rz = wind_mps[2] - vz
        wind = p.wind_drag_factor * math.sqrt(rx * rx + ry * ry + rz * rz) / m

    ax = (cp * st * cf + sp * sf) * thrust_per_mass - drag * vx + wind * rx
    ay = (sp * st * cf - cp * sf) * thrust_per_mass - drag * vy + wind * ry
    az = ct * cf * thrust_per_mass - p.gravity_mps2 - drag * vz + wind * rz

    # Θ̇ = W(Θ)⁻¹ ω (singular at θ = ±90°, which the controller never reaches).
    tt = st / ct
    roll_rate = wx + sf * tt * wy + cf * tt * wz
    pitch_rate = cf * wy - sf * wz
    yaw_rate = (sf * wy + cf * wz) / ct

    lk = p.arm_length_m * p.thrust_coefficient
    tau_x = lk * (g1 - g3)
    tau_y = lk * (g2 - g4)
    tau_z = p.yaw_torque_coefficient * (g1 - g2 + g3 - g4)
    # ω̇ = I⁻¹(τ − ω × Iω) for a diagonal I.
    dwx = (tau_x + (iyy - izz) * wy * wz) / ixx
    dwy = (tau_y + (izz - ixx) * wz * wx) / iyy
    dwz = (tau_z + (ixx - iyy) * wx * wy) / izz

    return [vx, vy, vz, ax, ay, az, roll_rate, pitch_rate, yaw_rate, dwx, dwy, dwz]


def rk4_step(f: Derivative, x: Sequence[float], gamma: Sequence[float], dt: float,
             wind_mps: Sequence[float] | None = None) -> list[float]:
    """One classical Runge–Kutta step of ``ẋ = f(x, γ, wind)`` over ``dt`` seconds.

    ``γ`` and the wind are held constant over the step (zero-order hold).
    """
    n = len(x)
    k1 = f(x, gamma, wind_mps)
    h = 0.5 * dt
    x2 = [x[i] + h * k1[i] for i in range(n)]
    k2 = f(x2, gamma, wind_mps)
    x3 = [x[i] + h * k2[i] for i in range(n)]
    k3 = f(x3, gamma, wind_mps)
    x4 = [x[i] + dt * k3[i] for i in range(n)]
    k4 = f(x4, gamma, wind_mps)
    s = dt / 6.0
    return [x[i] + s * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i]) for i in range(n)]


def clamp_inputs(gamma: Sequence[float], params: VehicleParams) -> list[float]:
    """γ clamped to ``[gamma_min, gamma_max]`` (a squared speed is never negative)."""
    lo, hi = params.gamma_min, params.gamma_max
    return [lo if g < lo else hi if g > hi else float(g) for g in gamma]


class Quadcopter:
    """The simulated vehicle: state, time, the RK4 integrator and the ground at z = 0.

    Parameters
    ----------
    params : VehicleParams
    state : sequence of 12 floats, optional
        Initial state; defaults to at rest at the origin.
    dynamics : callable ``f(x, γ, wind) -> ẋ``, optional
        The model; defaults to the nonlinear :func:`derivative`. The linear model
        of :mod:`quad_ros.core.linearize` plugs in here.
    """

    def __init__(self, params: VehicleParams, state: Sequence[float] | None = None,
                 dynamics: Derivative | None = None) -> None:
        self.params = params
        self.state: list[float] = [0.0] * STATE_SIZE if state is None else [float(v) for v in state]
        if len(self.state) != STATE_SIZE:
            raise ValueError(f"state must have {STATE_SIZE} elements, got {len(self.state)}")
        self.time_s = 0.0
        self.steps = 0
        self.dynamics: Derivative = dynamics or (
            lambda x, u, w: derivative(x, u, params, w))
        self.resting = False
        self._acceleration: tuple[float, float, float] | None = ZERO3
        self._last_inputs: tuple[Sequence[float], Sequence[float] | None] = ((0.0,) * 4, None)

    def step(self, gamma: Sequence[float], dt: float,
             wind_mps: Sequence[float] | None = None) -> list[float]:
        """Advance ``dt`` seconds with inputs ``γ`` (clamped to the limits) and the wind
        (``None``: no air model, see :func:`derivative`).

        The ground is a plane at z = 0: the vehicle never goes below it, and when
        the thrust cannot lift it the vehicle rests there, level, with no velocity.
        """
        gamma = clamp_inputs(gamma, self.params)
        x = rk4_step(self.dynamics, self.state, gamma, dt, wind_mps)
        self.resting = False
        if x[2] <= 0.0:
            x[2] = 0.0
            if x[5] < 0.0:
                x[5] = 0.0
            p = self.params
            lift = p.thrust_coefficient * sum(gamma) * math.cos(x[6]) * math.cos(x[7])
            if lift <= p.mass_kg * p.gravity_mps2:
                x[3] = x[4] = x[5] = 0.0
                x[6] = x[7] = 0.0
                x[9] = x[10] = x[11] = 0.0
                self.resting = True
        self.state = x
        self.steps += 1
        # Integer step count times dt keeps time exact over long runs.
        self.time_s = self.steps * dt
        # The acceleration is wanted only at sensor ticks, not at every step.
        self._acceleration = ZERO3 if self.resting else None
        self._last_inputs = (gamma, wind_mps)
        return x

    @property
    def acceleration_mps2(self) -> tuple[float, float, float]:
        """World acceleration p̈ at the current state under the last step's inputs,
        m/s² (zero when resting on the ground)."""
        if self._acceleration is None:
            gamma, wind = self._last_inputs
            d = self.dynamics(self.state, gamma, wind)
            self._acceleration = (d[3], d[4], d[5])
        return self._acceleration
