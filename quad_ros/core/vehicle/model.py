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

"""The nonlinear 12-state quadcopter model (docs/model.md), its RK4 integrator and ground contact.

State ``x = [px, py, pz, vx, vy, vz, φ, θ, ψ, ωx, ωy, ωz]``: world (ENU) position in
m and velocity in m/s, ZYX Euler angles in rad, body (FLU) angular rates in rad/s.
Input ``γ = [γ1, γ2, γ3, γ4]``: squared rotor speeds, thrust ``k·γ_i`` each.

The derivative is written with Python floats and :mod:`math` on purpose: for a
12-state system that is about 30 times faster than small numpy arrays, and the
physics runs at 1 kHz. :func:`derivative` and :func:`rk4_step` are the readable
reference; :func:`nonlinear_rk4` is the same step with the constants taken once
and the four stages written out, which the plant runs (bit for bit the same
numbers, about half the time).
"""

from __future__ import annotations

import math
from math import cos, sin, sqrt
from typing import Callable, NamedTuple, Sequence

from quad_ros.core.vehicle.params import VehicleParams

STATE_SIZE = 12
INPUT_SIZE = 4

#: Index names of the state vector.
STATE_NAMES = ("px", "py", "pz", "vx", "vy", "vz", "roll", "pitch", "yaw", "wx", "wy", "wz")
#: The state's four groups, as slices of the vector.
POSITION = slice(0, 3)
VELOCITY = slice(3, 6)
ATTITUDE = slice(6, 9)
RATES = slice(9, 12)

Derivative = Callable[[Sequence[float], Sequence[float], Sequence[float] | None], list]

#: ``step(x, γ, dt, wind) -> x_next``: one integration step, inputs held over it.
Stepper = Callable[[Sequence[float], Sequence[float], float, Sequence[float] | None], list]

#: ``wind(t_s) -> v_wind`` (m/s, world) or ``None`` (no air model), for :meth:`Quadcopter.advance`.
WindFunction = Callable[[float], Sequence[float] | None]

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
        ``F = ½ρC_D A |v_rel| v_rel`` with ``v_rel = v_wind − ṗ`` (correction 2 of docs/model.md),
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


def nonlinear_rk4(params: VehicleParams) -> Stepper:
    """:func:`rk4_step` of :func:`derivative` for fixed ``params``, as one fast function.

    Returns ``step(x, γ, dt, wind_mps=None) -> list of 12 floats``, the same
    floating-point operations in the same order as the reference (so the same
    numbers, bit for bit) without its overheads: the constants of ``params`` are
    read once here, the terms that depend only on ``γ`` and the wind (thrust,
    torques) once per step instead of once per stage, and the stages are written
    out on named floats instead of lists. A position's derivative is the
    velocity, so each stage evaluates only the other 9.
    """
    m = params.mass_kg
    k = params.thrust_coefficient
    drag = params.linear_drag_nspm / m
    air = params.wind_drag_factor
    gravity = params.gravity_mps2
    ixx, iyy, izz = params.inertia_kgm2
    jx, jy, jz = iyy - izz, izz - ixx, ixx - iyy
    lk = params.arm_length_m * k
    b = params.yaw_torque_coefficient

    def step(x: Sequence[float], gamma: Sequence[float], dt: float,
             wind_mps: Sequence[float] | None = None) -> list[float]:
        g1, g2, g3, g4 = gamma
        thrust = k * (g1 + g2 + g3 + g4) / m
        tau_x = lk * (g1 - g3)
        tau_y = lk * (g2 - g4)
        tau_z = b * (g1 - g2 + g3 - g4)
        still = wind_mps is None
        ux, uy, uz = ZERO3 if still else wind_mps

        def f(vx, vy, vz, phi, theta, psi, wx, wy, wz):
            # derivative()'s arithmetic term for term, rows 3..11.
            cf, sf = cos(phi), sin(phi)
            ct, st = cos(theta), sin(theta)
            cp, sp = cos(psi), sin(psi)
            if still:
                rx = ry = rz = wind = 0.0
            else:
                rx = ux - vx
                ry = uy - vy
                rz = uz - vz
                wind = air * sqrt(rx * rx + ry * ry + rz * rz) / m
            tt = st / ct
            return ((cp * st * cf + sp * sf) * thrust - drag * vx + wind * rx,
                    (sp * st * cf - cp * sf) * thrust - drag * vy + wind * ry,
                    ct * cf * thrust - gravity - drag * vz + wind * rz,
                    wx + sf * tt * wy + cf * tt * wz,
                    cf * wy - sf * wz,
                    (sf * wy + cf * wz) / ct,
                    (tau_x + jx * wy * wz) / ixx,
                    (tau_y + jy * wz * wx) / iyy,
                    (tau_z + jz * wx * wy) / izz)

        h = 0.5 * dt
        px, py, pz, vx, vy, vz, phi, th, ps, wx, wy, wz = x
        # Stage i: accelerations a*, Euler rates e*, angular accelerations d*;
        # the position derivatives are the stage velocities v*.
        ax1, ay1, az1, ef1, et1, ep1, dx1, dy1, dz1 = f(vx, vy, vz, phi, th, ps, wx, wy, wz)
        vx2, vy2, vz2 = vx + h * ax1, vy + h * ay1, vz + h * az1
        ax2, ay2, az2, ef2, et2, ep2, dx2, dy2, dz2 = f(
            vx2, vy2, vz2, phi + h * ef1, th + h * et1, ps + h * ep1,
            wx + h * dx1, wy + h * dy1, wz + h * dz1)
        vx3, vy3, vz3 = vx + h * ax2, vy + h * ay2, vz + h * az2
        ax3, ay3, az3, ef3, et3, ep3, dx3, dy3, dz3 = f(
            vx3, vy3, vz3, phi + h * ef2, th + h * et2, ps + h * ep2,
            wx + h * dx2, wy + h * dy2, wz + h * dz2)
        vx4, vy4, vz4 = vx + dt * ax3, vy + dt * ay3, vz + dt * az3
        ax4, ay4, az4, ef4, et4, ep4, dx4, dy4, dz4 = f(
            vx4, vy4, vz4, phi + dt * ef3, th + dt * et3, ps + dt * ep3,
            wx + dt * dx3, wy + dt * dy3, wz + dt * dz3)
        s = dt / 6.0
        return [px + s * (vx + 2.0 * (vx2 + vx3) + vx4),
                py + s * (vy + 2.0 * (vy2 + vy3) + vy4),
                pz + s * (vz + 2.0 * (vz2 + vz3) + vz4),
                vx + s * (ax1 + 2.0 * (ax2 + ax3) + ax4),
                vy + s * (ay1 + 2.0 * (ay2 + ay3) + ay4),
                vz + s * (az1 + 2.0 * (az2 + az3) + az4),
                phi + s * (ef1 + 2.0 * (ef2 + ef3) + ef4),
                th + s * (et1 + 2.0 * (et2 + et3) + et4),
                ps + s * (ep1 + 2.0 * (ep2 + ep3) + ep4),
                wx + s * (dx1 + 2.0 * (dx2 + dx3) + dx4),
                wy + s * (dy1 + 2.0 * (dy2 + dy3) + dy4),
                wz + s * (dz1 + 2.0 * (dz2 + dz3) + dz4)]

    return step


class Contact(NamedTuple):
    """The vehicle meeting the ground: the instant and the velocity it arrives with.

    Found within the physics step that crossed z = 0 (:func:`contact_in_step`),
    not at a step's end: a 1 kHz step of a 7.8 m/s fall covers 7.8 mm.
    """

    time_s: float
    velocity_mps: tuple[float, float, float]

    @property
    def speed_mps(self) -> float:
        """The impact speed, m/s."""
        vx, vy, vz = self.velocity_mps
        return math.sqrt(vx * vx + vy * vy + vz * vz)


#: Bisection steps of :func:`contact_in_step`: the fraction of the step to 2⁻⁶⁰.
_CONTACT_BISECTIONS = 60


def contact_in_step(start: Sequence[float], end: Sequence[float], t_s: float,
                    dt: float) -> Contact:
    """When and how fast the vehicle met the ground in a step from ``start`` (z > 0)
    at ``t_s`` to ``end`` (z ≤ 0, before the ground put it back), ``dt`` seconds.

    The height within the step is the cubic Hermite interpolant of the heights and
    vertical velocities at its two ends (the free-fall z(t) to about 1e-13 m at
    1 kHz); its zero, found by bisection, is the instant of contact. The velocity
    there is interpolated linearly between the two ends (to about 1e-7 m/s: the
    acceleration changes little within a step).
    """
    z0, vz0, z1, vz1 = start[2], start[5] * dt, end[2], end[5] * dt
    low, high = 0.0, 1.0  # the height is > 0 at low, <= 0 at high
    for _ in range(_CONTACT_BISECTIONS):
        s = 0.5 * (low + high)
        s2 = s * s
        s3 = s2 * s
        z = ((2.0 * s3 - 3.0 * s2 + 1.0) * z0 + (s3 - 2.0 * s2 + s) * vz0
             + (3.0 * s2 - 2.0 * s3) * z1 + (s3 - s2) * vz1)
        if z > 0.0:
            low = s
        else:
            high = s
    s = high
    velocity = tuple(start[i] + s * (end[i] - start[i]) for i in (3, 4, 5))
    return Contact(t_s + s * dt, velocity)  # type: ignore[arg-type]


def clamp_inputs(gamma: Sequence[float], params: VehicleParams) -> list[float]:
    """γ clamped to ``[gamma_min, gamma_max]`` (a squared speed is never negative)."""
    lo, hi = params.gamma_min, params.gamma_max
    return [lo if g < lo else hi if g > hi else float(g) for g in gamma]


def rotor_speeds_radps(gamma: Sequence[float]) -> list[float]:
    """Rotor speeds ω_i = √γ_i, rad/s, as ``rotor_cmd`` carries them (γ is ω²)."""
    return [math.sqrt(g) if g > 0.0 else 0.0 for g in gamma]


def gamma_from_rotor_speeds(speeds_radps: Sequence[float]) -> list[float]:
    """γ_i = ω_i², the inputs of the model, from rotor speeds in rad/s."""
    return [float(w) * float(w) for w in speeds_radps]


def as_commanded(gamma: Sequence[float]) -> list[float]:
    """γ as the plant receives it through ``rotor_cmd``: √γ sent, squared on arrival.

    The round trip can change γ in its last bit; the no-ROS loop applies the same
    numbers so that it and the graph stay equal to floating-point precision.
    """
    return gamma_from_rotor_speeds(rotor_speeds_radps(gamma))


class Quadcopter:
    """The simulated vehicle: state, time, the RK4 integrator and the ground at z = 0.

    Parameters
    ----------
    params : VehicleParams
        Assigning :attr:`params` later takes effect from the next step on (the
        plant node retunes the vehicle at run time).
    state : sequence of 12 floats, optional
        Initial state; defaults to at rest at the origin.
    dynamics : callable ``f(x, γ, wind) -> ẋ``, optional
        The model; defaults to the nonlinear :func:`derivative`, integrated by
        :func:`nonlinear_rk4`. The linear model of :mod:`quad_ros.core.vehicle.linearize`
        plugs in here and is integrated by :func:`rk4_step`.
    """

    def __init__(self, params: VehicleParams, state: Sequence[float] | None = None,
                 dynamics: Derivative | None = None) -> None:
        self._custom_dynamics = dynamics
        self.params = params
        self.state: list[float] = [0.0] * STATE_SIZE if state is None else [float(v) for v in state]
        if len(self.state) != STATE_SIZE:
            raise ValueError(f"state must have {STATE_SIZE} elements, got {len(self.state)}")
        self.time_s = 0.0
        self.steps = 0
        self.resting = False
        #: Each time the vehicle met the ground, in order (see :meth:`take_contacts`).
        self.contacts: list[Contact] = []
        self._acceleration: tuple[float, float, float] | None = ZERO3
        self._last_inputs: tuple[Sequence[float], Sequence[float] | None] = ((0.0,) * 4, None)

    @property
    def params(self) -> VehicleParams:
        """The vehicle constants in effect."""
        return self._params

    @params.setter
    def params(self, params: VehicleParams) -> None:
        # The integrator holds constants derived from the parameters: rebuild it.
        self._params = params
        custom = self._custom_dynamics
        if custom is None:
            self.dynamics: Derivative = lambda x, u, w: derivative(x, u, params, w)
            self._stepper: Stepper = nonlinear_rk4(params)
        else:
            self.dynamics = custom
            self._stepper = lambda x, u, dt, w: rk4_step(custom, x, u, dt, w)

    def step(self, gamma: Sequence[float], dt: float,
             wind_mps: Sequence[float] | None = None) -> list[float]:
        """Advance ``dt`` seconds with inputs ``γ`` (clamped to the limits) and the wind
        (``None``: no air model, see :func:`derivative`).

        The ground is a plane at z = 0: the vehicle never goes below it, and when
        the thrust cannot lift it the vehicle rests there, level, with no velocity.
        A step that meets it from above records the contact (:meth:`take_contacts`).
        """
        gamma = clamp_inputs(gamma, self._params)
        x = self._stepper(self.state, gamma, dt, wind_mps)
        if x[2] <= 0.0:
            if self.state[2] > 0.0:
                self.contacts.append(contact_in_step(self.state, x, self.steps * dt, dt))
            self.resting = self._ground(x, gamma)
        else:
            self.resting = False
        self.state = x
        self.steps += 1
        # Integer step count times dt keeps time exact over long runs.
        self.time_s = self.steps * dt
        # The acceleration is wanted only at sensor ticks, not at every step.
        self._acceleration = ZERO3 if self.resting else None
        self._last_inputs = (gamma, wind_mps)
        return x

    def advance(self, gamma: Sequence[float], dt: float, steps: int,
                wind: WindFunction | None = None) -> list[float]:
        """``steps`` calls of :meth:`step` with the same ``γ``, each with the wind
        ``wind(time_s)`` at its start (``wind`` None: no air model), in one call.

        The same numbers as the loop of :meth:`step`, with the clamp and the
        look-ups done once: the plant runs a whole control period this way.
        """
        gamma = clamp_inputs(gamma, self._params)
        stepper = self._stepper
        x = self.state
        t = self.time_s
        wind_mps = None
        resting = self.resting
        count = self.steps
        for _ in range(steps):
            if wind is not None:
                wind_mps = wind(t)
            start = x
            x = stepper(x, gamma, dt, wind_mps)
            if x[2] <= 0.0:
                if start[2] > 0.0:
                    self.contacts.append(contact_in_step(start, x, t, dt))
                resting = self._ground(x, gamma)
            else:
                resting = False
            count += 1
            t = count * dt
        self.state = x
        self.steps = count
        self.time_s = t
        self.resting = resting
        if steps > 0:
            self._acceleration = ZERO3 if resting else None
            # The acceleration at the new time is that of the wind at the new time,
            # the wind the plant publishes with it: at a redraw of the random wind
            # the last step's wind is the previous draw's.
            self._last_inputs = (gamma, None if wind is None else wind(t))
        return x

    def take_contacts(self) -> list[Contact]:
        """The contacts with the ground since the last call, in time order (and forget them)."""
        contacts, self.contacts = self.contacts, []
        return contacts

    def _ground(self, x: list[float], gamma: Sequence[float]) -> bool:
        """Put a state at or below z = 0 on the ground (in place); whether it rests there."""
        x[2] = 0.0
        if x[5] < 0.0:
            x[5] = 0.0
        p = self._params
        lift = p.thrust_coefficient * sum(gamma) * math.cos(x[6]) * math.cos(x[7])
        if lift > p.mass_kg * p.gravity_mps2:
            return False
        x[3] = x[4] = x[5] = 0.0
        x[6] = x[7] = 0.0
        x[9] = x[10] = x[11] = 0.0
        return True

    @property
    def acceleration_mps2(self) -> tuple[float, float, float]:
        """World acceleration p̈ at the current state under the last inputs, m/s² (zero
        when resting on the ground): after :meth:`advance`, the wind at the current
        time (the one published with the state); after :meth:`step`, the step's."""
        if self._acceleration is None:
            gamma, wind = self._last_inputs
            d = self.dynamics(self.state, gamma, wind)
            self._acceleration = (d[3], d[4], d[5])
        return self._acceleration
