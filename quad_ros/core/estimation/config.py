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

"""What the estimator runs with: its filter, what it fuses, the sensor rates and the datum."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from quad_ros.core.estimation.fusion import TickFusion
from quad_ros.core.estimation.settings import estimator_from_params
from quad_ros.core.geodesy import GeodeticDatum
from quad_ros.core.params.getters import get_float, get_vector
from quad_ros.core.sensors.spec import rate_parameter
from quad_ros.core.timing import tick_stamp_ns, tick_timing
from quad_ros.core.vehicle.params import VehicleParams


@dataclass
class EstimatorConfig:
    """What the estimator runs with.

    Attributes
    ----------
    vehicle : VehicleParams
    dt_s : float, the filter's period (the control period), s.
    steps_per_tick, physics_dt_s : the tick's physics steps and their length (tick stamps).
    values : the estimator's flat parameters (the filter's kind and tuning).
    initial_state : the prior mean.
    fusion : TickFusion, what it fuses, in which order, with which gates.
    rates_hz : ``{sensor: rate}`` of the sensors fused, Hz.
    datum : GeodeticDatum, the ``map`` frame's origin.
    final_stamp_ns : the last tick of the scenario (no end when its duration is 0), ns.
    """

    vehicle: VehicleParams
    dt_s: float
    steps_per_tick: int
    physics_dt_s: float
    values: dict
    initial_state: tuple[float, ...]
    fusion: TickFusion
    rates_hz: dict
    datum: GeodeticDatum
    final_stamp_ns: float

    def make_filter(self, state=None):
        """The filter (the kind and tuning of ``values``), at ``state`` or the initial one."""
        return estimator_from_params(self.vehicle, self.values, self.dt_s,
                                     self.initial_state if state is None else state)


def estimator_config(values: Mapping[str, Any]) -> EstimatorConfig:
    """The estimator's parameters as an :class:`EstimatorConfig`; raise ``ParameterError``."""
    vehicle = VehicleParams.from_params(values)
    steps, physics_dt = tick_timing(values)
    dt = steps * physics_dt
    initial_state = get_vector(values, "initial_state", 12)
    estimator_from_params(vehicle, values, dt, initial_state)  # validates the filter keys
    fusion = TickFusion(values)
    duration = get_float(values, "scenario.duration_s", minimum=0.0)
    return EstimatorConfig(
        final_stamp_ns=(tick_stamp_ns(round(duration / dt), steps, physics_dt)
                        if duration > 0.0 else float("inf")),
        vehicle=vehicle, dt_s=dt, steps_per_tick=steps, physics_dt_s=physics_dt,
        values=dict(values), initial_state=initial_state, fusion=fusion,
        rates_hz={spec.name: rate_parameter(values, spec.name) for spec in fusion.sensors},
        datum=GeodeticDatum.from_params(values))
