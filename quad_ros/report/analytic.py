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

"""Closed forms of the open-loop runs of Q1: free fall with linear drag, the yaw spin."""

from __future__ import annotations

from typing import Sequence

import numpy as np

from quad_ros.core.vehicle.params import VehicleParams


def free_fall_analytic(t_s: np.ndarray, z0_m: float, vehicle: VehicleParams) -> np.ndarray:
    """z(t) of a fall from rest with linear drag.

    ``z(t) = z0 − (mg/k_d)t + (m²g/k_d²)(1 − e^(−k_d t/m))``, the solution of
    ``z̈ = −g − (k_d/m)ż`` with ``z(0) = z0``, ``ż(0) = 0``; shape of ``t_s``.
    """
    m, g, kd = vehicle.mass_kg, vehicle.gravity_mps2, vehicle.linear_drag_nspm
    t = np.asarray(t_s, dtype=float)
    return z0_m - (m * g / kd) * t + (m * m * g / (kd * kd)) * (1.0 - np.exp(-kd * t / m))


def yaw_torque(gamma: Sequence[float], vehicle: VehicleParams) -> float:
    """τ_z = b(γ1 − γ2 + γ3 − γ4), N·m: rotors 1 and 3 turn one way, 2 and 4 the other."""
    g1, g2, g3, g4 = gamma
    return vehicle.yaw_torque_coefficient * (g1 - g2 + g3 - g4)


def yaw_acceleration(gamma: Sequence[float], vehicle: VehicleParams) -> float:
    """ψ̈ = τ_z/I_zz of a level vehicle at rest, rad/s² (:func:`yaw_torque`)."""
    return yaw_torque(gamma, vehicle) / vehicle.inertia_kgm2[2]
