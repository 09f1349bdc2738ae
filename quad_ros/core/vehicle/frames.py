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

"""Rotations between the body frame (FLU, ``base_link``) and the world frame (ENU, ``map``).

Attitude is ZYX Euler angles Θ = (φ roll, θ pitch, ψ yaw) in radians, and
``R = Rz(ψ)·Ry(θ)·Rx(φ)`` maps body vectors to world vectors. Quaternions are
``(x, y, z, w)``, the order of ``geometry_msgs/Quaternion``. Plain float math:
these run in the physics and sensor inner loops.
"""

from __future__ import annotations

import math
from typing import Sequence

import numpy as np

Matrix3 = tuple[tuple[float, float, float], tuple[float, float, float], tuple[float, float, float]]

_TWO_PI = 2.0 * math.pi


def rotation_matrix(phi: float, theta: float, psi: float) -> Matrix3:
    """Body-to-world rotation ``R = Rz(ψ)·Ry(θ)·Rx(φ)``, rows of a 3×3 matrix."""
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    return (
        (cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
        (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
        (-st, ct * sf, ct * cf),
    )


def body_to_world(rotation: Matrix3, vector: Sequence[float]) -> tuple[float, float, float]:
    """``R·v``: a body-frame vector expressed in the world frame."""
    x, y, z = vector
    r0, r1, r2 = rotation
    return (r0[0] * x + r0[1] * y + r0[2] * z,
            r1[0] * x + r1[1] * y + r1[2] * z,
            r2[0] * x + r2[1] * y + r2[2] * z)


def world_to_body(rotation: Matrix3, vector: Sequence[float]) -> tuple[float, float, float]:
    """``Rᵀ·v``: a world-frame vector expressed in the body frame."""
    x, y, z = vector
    r0, r1, r2 = rotation
    return (r0[0] * x + r1[0] * y + r2[0] * z,
            r0[1] * x + r1[1] * y + r2[1] * z,
            r0[2] * x + r1[2] * y + r2[2] * z)


def euler_to_quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """ZYX Euler angles (rad) to a unit quaternion ``(x, y, z, w)``."""
    cf, sf = math.cos(phi / 2), math.sin(phi / 2)
    ct, st = math.cos(theta / 2), math.sin(theta / 2)
    cp, sp = math.cos(psi / 2), math.sin(psi / 2)
    return (sf * ct * cp - cf * st * sp,
            cf * st * cp + sf * ct * sp,
            cf * ct * sp - sf * st * cp,
            cf * ct * cp + sf * st * sp)


def quaternion_to_euler(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """Unit quaternion ``(x, y, z, w)`` to ZYX Euler angles ``(φ, θ, ψ)`` in rad."""
    phi = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    theta = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    psi = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return phi, theta, psi


def wrap_angle(angle: float | np.ndarray) -> float | np.ndarray:
    """An angle in rad wrapped to (−π, π], the range of ``atan2(sin a, cos a)``.

    The one angle wrap of the package: Euler-angle errors, innovations and
    feedback errors all go through it. A float gives a float (plain float math
    for the estimator's per-update calls), an array an array of the same shape,
    elementwise. An angle already in (−π, π] comes back unchanged, bit for bit,
    so wrapping a small error costs it no precision; −π and every odd multiple
    of π map to +π.
    """
    if isinstance(angle, (float, int)):  # numpy's float64 is a float
        if -math.pi < angle <= math.pi:
            return float(angle)
        wrapped = (angle + math.pi) % _TWO_PI - math.pi  # in [−π, π): Python's % is floored
        return math.pi if wrapped == -math.pi else wrapped
    angle = np.asarray(angle, dtype=float)
    wrapped = (angle + math.pi) % _TWO_PI - math.pi
    wrapped = np.where(wrapped == -math.pi, math.pi, wrapped)
    return np.where((angle > -math.pi) & (angle <= math.pi), angle, wrapped)
