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

"""Geometric tracking on SE(3) (Lee, Leok, McClamroch, CDC 2010), as RotorPy's ``SE3Control``.

The position loop asks for a force, the attitude loop turns the body's z axis
onto it, on the rotation matrices themselves (no Euler angles, no small-angle
linearisation; the yaw error goes the short way round by construction):

1. ``e_p = p − p_d``, ``e_v = v − v_d`` and the desired force
   ``F_des = m(−K_p e_p − K_d e_v + a_d + g ẑ) + k_d v_d``. The last term is
   the linear drag the reference velocity meets: this vehicle is slow (0.3 kg
   with 0.2 N·s/m of drag, 0.1 m/s² of drag at the mission's 0.5 m/s cruise),
   and without it the law would fly every leg a drag's worth of position
   error behind. The drag of the velocity error, ``−k_d e_v``, stays: it is
   damping the law gets for free. Taking ``v_d`` rather than the fed-back
   ``v`` keeps the estimate's velocity noise out of the feed-forward;
2. the thrust ``u1 = F_des · b3`` (``b3`` the body z axis in the world: a
   vehicle tilted away from the force gives only the part along its axis);
3. the desired attitude ``R_des = [b1_des b2_des b3_des]``, ``b3_des`` along
   ``F_des``, ``b2_des = b3_des × c1 / |·|`` with ``c1 = [cos ψ_d, sin ψ_d, 0]``,
   ``b1_des = b2_des × b3_des``;
4. the attitude error ``e_R = ½ vee(R_desᵀ R − Rᵀ R_des)``, the rate error
   ``e_ω = ω − Rᵀ R_des ω_des`` with ``ω_des = 0`` (a setpoint carries no
   angular rate), and the torque ``τ = I(−K_R e_R − K_ω e_ω) + ω × Iω``
   (the gains per unit inertia, as RotorPy's: angular accelerations);
5. the mixer: the model's thrust and torques solved exactly for ``γ``
   (:meth:`Se3Law.mix`), clamped to the input limits.

The arithmetic is on Python floats with :mod:`math`: for 3-vectors numpy's
per-call cost dominates, and the law runs at every control tick.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

from quad_ros.core.control.law import ControlLaw
from quad_ros.core.params.getters import get_vector
from quad_ros.core.trajectory import Setpoint
from quad_ros.core.vehicle.frames import rotation_matrix
from quad_ros.core.vehicle.model import clamp_inputs
from quad_ros.core.vehicle.params import VehicleParams

#: Nine floats: the columns b1, b2, b3 of a rotation matrix, one after the other.
Axes = tuple[float, float, float, float, float, float, float, float, float]

#: Below this length (N, or a unit vector's) a direction is taken as undefined.
_TINY = 1e-12


def desired_axes(fx: float, fy: float, fz: float, cos_yaw: float, sin_yaw: float) -> Axes:
    """The columns of ``R_des`` for the force ``F_des = (fx, fy, fz)`` and the yaw ψ_d.

    ``b3_des = F/|F|``, ``b2_des = b3_des × c1 / |·|`` with ``c1 = [cos ψ_d,
    sin ψ_d, 0]``, ``b1_des = b2_des × b3_des``. Where a direction is undefined
    the law still gets a rotation: no force at all keeps ``b3_des = ẑ``, and a
    force along ``c1`` (a 90° tilt) takes ``b2_des = [−sin ψ_d, cos ψ_d, 0]``.
    """
    norm = math.sqrt(fx * fx + fy * fy + fz * fz)
    if norm > _TINY:
        zx, zy, zz = fx / norm, fy / norm, fz / norm
    else:
        zx, zy, zz = 0.0, 0.0, 1.0
    # b3_des × c1, c1 = (cos ψ, sin ψ, 0).
    yx, yy, yz = -zz * sin_yaw, zz * cos_yaw, zx * sin_yaw - zy * cos_yaw
    norm = math.sqrt(yx * yx + yy * yy + yz * yz)
    if norm > _TINY:
        yx, yy, yz = yx / norm, yy / norm, yz / norm
    else:
        yx, yy, yz = -sin_yaw, cos_yaw, 0.0
    # b1_des = b2_des × b3_des.
    return (yy * zz - yz * zy, yz * zx - yx * zz, yx * zy - yy * zx,
            yx, yy, yz, zx, zy, zz)


def attitude_error(axes: Axes, desired: Axes) -> tuple[float, float, float]:
    """``e_R = ½ vee(R_desᵀ R − Rᵀ R_des)`` (body frame) from the columns of ``R``, ``R_des``.

    Element (i, j) of ``R_desᵀ R`` is ``b_des,i · b_j``, so
    ``e_R = ½ (b3_des·b2 − b2_des·b3, b1_des·b3 − b3_des·b1, b2_des·b1 − b1_des·b2)``.
    For ``R = R_des exp(δ^)`` it is ``(sin|δ|/|δ|) δ``: the rotation vector δ
    from the desired attitude to the actual one, to third order.
    """
    ax, ay, az, bx, by, bz, cx, cy, cz = axes
    dax, day, daz, dbx, dby, dbz, dcx, dcy, dcz = desired
    return (0.5 * ((dcx * bx + dcy * by + dcz * bz) - (dbx * cx + dby * cy + dbz * cz)),
            0.5 * ((dax * cx + day * cy + daz * cz) - (dcx * ax + dcy * ay + dcz * az)),
            0.5 * ((dbx * ax + dby * ay + dbz * az) - (dax * bx + day * by + daz * bz)))


def euler_of_axes(axes: Axes) -> tuple[float, float, float]:
    """ZYX Euler angles ``(φ, θ, ψ)`` of the rotation with these columns (``R = Rz Ry Rx``)."""
    ax, ay, az, _, _, bz, _, _, cz = axes
    return (math.atan2(bz, cz), math.asin(max(-1.0, min(1.0, -az))), math.atan2(ay, ax))


class Se3Law(ControlLaw):
    """Geometric tracking on SE(3) (see the module docstring).

    Parameters
    ----------
    params : VehicleParams
    kp_position : 3 floats
        ``K_p``, acceleration per metre of position error (x, y, z), 1/s².
    kd_position : 3 floats
        ``K_d``, acceleration per m/s of velocity error (x, y, z), 1/s.
    kp_attitude : 3 floats
        ``K_R``, angular acceleration per radian of attitude error (body x, y, z),
        rad/s² per rad.
    kd_attitude : 3 floats
        ``K_ω``, angular acceleration per rad/s of body-rate error (body x, y, z), 1/s.
    """

    name = "se3"

    def __init__(self, params: VehicleParams, kp_position: Sequence[float],
                 kd_position: Sequence[float], kp_attitude: Sequence[float],
                 kd_attitude: Sequence[float]) -> None:
        gains = [tuple(float(v) for v in g)
                 for g in (kp_position, kd_position, kp_attitude, kd_attitude)]
        if any(len(g) != 3 for g in gains):
            raise ValueError("each gain must have 3 values")
        self.params = params
        self.kp_position, self.kd_position, self.kp_attitude, self.kd_attitude = gains
        # The constants of a tick, taken once.
        self._mass_kg = params.mass_kg
        self._weight_n = params.mass_kg * params.gravity_mps2
        self._drag_nspm = params.linear_drag_nspm
        self._inertia = tuple(float(v) for v in params.inertia_kgm2)
        k = params.thrust_coefficient
        self._per_thrust = 0.25 / k                                # γ per N of u1, each rotor
        self._per_roll_pitch = 0.5 / (params.arm_length_m * k)     # γ per N·m of τx or τy
        self._per_yaw = 0.25 / params.yaw_torque_coefficient       # γ per N·m of τz

    @classmethod
    def from_params(cls, vehicle: VehicleParams, values: Mapping[str, Any],
                    period_s: float) -> "Se3Law":
        """The law of the controller's ``se3.*`` gains (each 3 values ≥ 0); raise
        ``ParameterError``. The law is continuous: it has no use for the period."""
        return cls(vehicle,
                   get_vector(values, "se3.kp_position", 3, minimum=0.0),
                   get_vector(values, "se3.kd_position", 3, minimum=0.0),
                   get_vector(values, "se3.kp_attitude", 3, minimum=0.0),
                   get_vector(values, "se3.kd_attitude", 3, minimum=0.0))

    def feed_forward_force(self, setpoint: Setpoint) -> tuple[float, float, float]:
        """``m(a_d + g ẑ) + k_d v_d``: ``F_des`` with no tracking error, N (world)."""
        m, kd = self._mass_kg, self._drag_nspm
        (vx, vy, vz), (ax, ay, az) = setpoint.velocity_mps, setpoint.acceleration_mps2
        return (m * ax + kd * vx, m * ay + kd * vy, m * az + self._weight_n + kd * vz)

    def desired_force(self, state: Sequence[float], setpoint: Setpoint
                      ) -> tuple[float, float, float]:
        """``F_des = m(−K_p e_p − K_d e_v + a_d + g ẑ) + k_d v_d``, N (world)."""
        fx, fy, fz = self.feed_forward_force(setpoint)
        return self._add_feedback(fx, fy, fz, state, setpoint)

    def _add_feedback(self, fx: float, fy: float, fz: float, state: Sequence[float],
                      setpoint: Setpoint) -> tuple[float, float, float]:
        m = self._mass_kg
        kpx, kpy, kpz = self.kp_position
        kdx, kdy, kdz = self.kd_position
        (px, py, pz), (vx, vy, vz) = setpoint.position_m, setpoint.velocity_mps
        return (fx - m * (kpx * (state[0] - px) + kdx * (state[3] - vx)),
                fy - m * (kpy * (state[1] - py) + kdy * (state[4] - vy)),
                fz - m * (kpz * (state[2] - pz) + kdz * (state[5] - vz)))

    def reference(self, setpoint: Setpoint) -> list[float]:
        """Position and velocity of the setpoint, the ZYX Euler angles of ``R_des`` with
        no tracking error (the attitude that flies the setpoint), zero rates."""
        yaw = setpoint.yaw_rad
        return self._reference(setpoint, self.feed_forward_force(setpoint),
                               math.cos(yaw), math.sin(yaw))

    @staticmethod
    def _reference(setpoint: Setpoint, force: tuple[float, float, float],
                   cos_yaw: float, sin_yaw: float) -> list[float]:
        roll, pitch, yaw = euler_of_axes(desired_axes(*force, cos_yaw, sin_yaw))
        return [*setpoint.position_m, *setpoint.velocity_mps, roll, pitch, yaw, 0.0, 0.0, 0.0]

    def track(self, state: Sequence[float], setpoint: Setpoint) -> tuple[list[float], list[float]]:
        yaw = setpoint.yaw_rad
        c, s = math.cos(yaw), math.sin(yaw)
        force0 = self.feed_forward_force(setpoint)
        fx, fy, fz = self._add_feedback(*force0, state, setpoint)
        r = rotation_matrix(state[6], state[7], state[8])
        (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = r
        axes = (r00, r10, r20, r01, r11, r21, r02, r12, r22)
        thrust = fx * r02 + fy * r12 + fz * r22            # F_des · b3
        ex, ey, ez = attitude_error(axes, desired_axes(fx, fy, fz, c, s))
        wx, wy, wz = state[9], state[10], state[11]        # e_ω = ω (ω_des = 0)
        ix, iy, iz = self._inertia
        kx, ky, kz = self.kp_attitude
        dx, dy, dz = self.kd_attitude
        # τ = I(−K_R e_R − K_ω e_ω) + ω × Iω for a diagonal I.
        torque = (-ix * (kx * ex + dx * wx) + (iz - iy) * wy * wz,
                  -iy * (ky * ey + dy * wy) + (ix - iz) * wz * wx,
                  -iz * (kz * ez + dz * wz) + (iy - ix) * wx * wy)
        return self.mix(thrust, torque), self._reference(setpoint, force0, c, s)

    def mix(self, thrust_n: float, torque_nm: Sequence[float]) -> list[float]:
        """γ for the thrust ``u1`` (N) and the body torques ``τ`` (N·m), clamped to the limits.

        The model's ``[u1, τx, τy, τz] = M γ`` with::

            M = [[k,   k,    k,   k  ],
                 [L k, 0,   −L k, 0  ],
                 [0,   L k,  0,  −L k],
                 [b,  −b,    b,  −b  ]]

        has the inverse::

            M⁻¹ = [[1/(4k),  1/(2Lk),  0,        1/(4b)],
                   [1/(4k),  0,        1/(2Lk), −1/(4b)],
                   [1/(4k), −1/(2Lk),  0,        1/(4b)],
                   [1/(4k),  0,       −1/(2Lk), −1/(4b)]]
        """
        tx, ty, tz = torque_nm
        common = self._per_thrust * thrust_n
        yaw = self._per_yaw * tz
        roll = self._per_roll_pitch * tx
        pitch = self._per_roll_pitch * ty
        return clamp_inputs((common + yaw + roll, common - yaw + pitch,
                             common + yaw - roll, common - yaw - pitch), self.params)

    def summary(self) -> str:
        def three(values: Sequence[float]) -> str:
            return "[" + ", ".join(f"{v:g}" for v in values) + "]"

        return (f"se3: geometric tracking on SE(3) (Lee, Leok, McClamroch 2010); "
                f"kp_position {three(self.kp_position)} 1/s^2, "
                f"kd_position {three(self.kd_position)} 1/s, "
                f"kp_attitude {three(self.kp_attitude)} rad/s^2 per rad, "
                f"kd_attitude {three(self.kd_attitude)} 1/s")
