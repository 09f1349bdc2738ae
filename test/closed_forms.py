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

"""Closed forms the tests check the model against (no code of the package in them)."""

from __future__ import annotations

import numpy as np

from quad_ros.core.vehicle.params import VehicleParams

#: The vehicle of the default parameters (the course template's).
VEHICLE = VehicleParams()


def free_fall_height(t, z0: float = 5.0, p: VehicleParams = VEHICLE):
    """z(t) of a body falling from rest at ``z0`` under gravity and linear drag
    (float or array ``t``)."""
    m, g, kd = p.mass_kg, p.gravity_mps2, p.linear_drag_nspm
    return z0 - m * g / kd * t + m * m * g / (kd * kd) * (1.0 - np.exp(-kd * np.asarray(t) / m))


def free_fall_impact(z0: float = 5.0, p: VehicleParams = VEHICLE) -> tuple[float, float]:
    """(time s, speed m/s) at which that fall meets z = 0: the root of z(t) by
    bisection, and |ż| = (mg/k_d)(1 − e^{−k_d t/m}) there."""
    low, high = 0.0, 10.0
    for _ in range(200):
        mid = 0.5 * (low + high)
        low, high = (mid, high) if free_fall_height(mid, z0, p) > 0.0 else (low, mid)
    t = 0.5 * (low + high)
    m, g, kd = p.mass_kg, p.gravity_mps2, p.linear_drag_nspm
    return t, float(m * g / kd * (1.0 - np.exp(-kd * t / m)))
