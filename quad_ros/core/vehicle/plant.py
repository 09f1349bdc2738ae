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

"""What the plant node runs with: the vehicle, its integration, the wind and its pacing."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from quad_ros.core.params.getters import get_bool, get_float, get_int, get_str, get_vector
from quad_ros.core.timing import tick_timing
from quad_ros.core.vehicle.linearize import hover_trim, linear_dynamics
from quad_ros.core.vehicle.model import Quadcopter
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.vehicle.wind import WindParams


@dataclass
class PlantConfig:
    """What the plant runs with."""

    vehicle: VehicleParams
    physics_dt_s: float
    steps_per_tick: int
    model: str
    initial_state: tuple[float, ...]
    wind: WindParams
    seed: int
    lockstep: bool
    realtime_factor: float
    duration_s: float
    autostart: bool
    tick_timeout_s: float
    own_clock: bool

    def make_vehicle(self) -> Quadcopter:
        """The simulated vehicle at its initial state (the linear twin: the Jacobian
        at hover there)."""
        dynamics = None
        if self.model == "linear":
            x0, u0 = hover_trim(self.vehicle, self.initial_state[0:3])
            dynamics = linear_dynamics(self.vehicle, x0, u0)
        return Quadcopter(self.vehicle, self.initial_state, dynamics)


def plant_config(values: Mapping[str, Any]) -> PlantConfig:
    """The plant's parameters as a :class:`PlantConfig`; raise :class:`ParameterError`."""
    steps, physics_dt = tick_timing(values)
    return PlantConfig(
        vehicle=VehicleParams.from_params(values),
        physics_dt_s=physics_dt,
        steps_per_tick=steps,
        model=get_str(values, "model", choices=("nonlinear", "linear")),
        initial_state=get_vector(values, "initial_state", 12),
        wind=WindParams.from_params(values),
        seed=get_int(values, "run_seed", minimum=0),
        lockstep=get_bool(values, "lockstep"),
        realtime_factor=get_float(values, "realtime_factor", minimum=0.0,
                                  exclusive_minimum=True),
        duration_s=get_float(values, "scenario.duration_s", minimum=0.0),
        autostart=get_bool(values, "autostart"),
        tick_timeout_s=get_float(values, "tick_timeout_s", minimum=0.01, maximum=3600.0),
        own_clock=get_str(values, "clock", choices=("own", "follow")) == "own",
    )
