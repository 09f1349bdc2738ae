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

"""The vehicle's physical constants, from the ``vehicle.*`` parameters."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from quad_ros.core.params.getters import ParameterError, get_float, get_positive, get_vector


@dataclass(frozen=True)
class VehicleParams:
    """Physical constants of the quadcopter (docs/model.md), SI units.

    Attributes
    ----------
    gravity_mps2 : g, m/s².
    mass_kg : m, kg.
    arm_length_m : L, rotor arm, m.
    thrust_coefficient : k, thrust in N per unit of γ (γ = ω², a squared rotor speed).
    linear_drag_nspm : k_d, linear translational drag, N·s/m.
    inertia_kgm2 : diagonal of I, (Ixx, Iyy, Izz), kg·m².
    yaw_torque_coefficient : b, reaction torque in N·m per unit of γ.
    gamma_min, gamma_max : limits of each γ_i.
    air_density_kgpm3 : ρ, kg/m³ (the seed writes kg m², correction 3 of docs/model.md).
    frontal_area_m2 : A, windward area, m².
    drag_coefficient : C_D of the wind force, dimensionless.
    """

    gravity_mps2: float = 9.8
    mass_kg: float = 0.3
    arm_length_m: float = 0.25
    thrust_coefficient: float = 1.0
    linear_drag_nspm: float = 0.2
    inertia_kgm2: tuple[float, float, float] = (1.0, 1.0, 0.4)
    yaw_torque_coefficient: float = 0.2
    gamma_min: float = 0.0
    gamma_max: float = 1.5
    air_density_kgpm3: float = 1.225
    frontal_area_m2: float = 0.1
    drag_coefficient: float = 0.08

    @property
    def hover_gamma(self) -> float:
        """γ_i that holds hover: mg/(4k), 0.735 with the defaults (docs/model.md, correction 1)."""
        return self.mass_kg * self.gravity_mps2 / (4.0 * self.thrust_coefficient)

    @property
    def wind_drag_factor(self) -> float:
        """½·ρ·C_D·A in kg/m, so that F_wind = factor·|v_rel|·v_rel."""
        return 0.5 * self.air_density_kgpm3 * self.drag_coefficient * self.frontal_area_m2

    @classmethod
    def from_params(cls, values: Mapping[str, Any], prefix: str = "vehicle.") -> "VehicleParams":
        """Build from flat parameters (``vehicle.mass_kg`` …); raise :class:`ParameterError`."""
        p = prefix
        gamma_min = get_float(values, p + "gamma_min", minimum=0.0)
        params = cls(
            gravity_mps2=get_positive(values, p + "gravity_mps2"),
            mass_kg=get_positive(values, p + "mass_kg"),
            arm_length_m=get_positive(values, p + "arm_length_m"),
            thrust_coefficient=get_positive(values, p + "thrust_coefficient"),
            linear_drag_nspm=get_float(values, p + "linear_drag_nspm", minimum=0.0),
            inertia_kgm2=get_vector(values, p + "inertia_kgm2", 3, minimum=0.0,
                                    exclusive_minimum=True),  # type: ignore[arg-type]
            yaw_torque_coefficient=get_positive(values, p + "yaw_torque_coefficient"),
            gamma_min=gamma_min,
            gamma_max=get_float(values, p + "gamma_max", minimum=gamma_min, exclusive_minimum=True),
            air_density_kgpm3=get_float(values, p + "air_density_kgpm3", minimum=0.0),
            frontal_area_m2=get_float(values, p + "frontal_area_m2", minimum=0.0),
            drag_coefficient=get_float(values, p + "drag_coefficient", minimum=0.0),
        )
        if params.hover_gamma > params.gamma_max:
            raise ParameterError(
                f"parameter '{p}gamma_max' = {params.gamma_max} is below the hover input "
                f"{params.hover_gamma:.4g}: the vehicle cannot hover")
        return params
