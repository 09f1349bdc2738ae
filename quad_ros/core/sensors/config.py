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

"""What a sensor node runs with: its model's parameters and its faults, from its parameters.

The sensor node calls :func:`sensor_config` on its ROS parameters (at start
and for every change), and the no-ROS loop on the same files, so the two
cannot read a value differently.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from quad_ros.core import sensors
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.rng import make_rng
from quad_ros.core.sensors.faults import FaultySensor, SensorFaults, faults_from_params, with_faults
from quad_ros.core.sensors.spec import SensorSpec


@dataclass(frozen=True)
class SensorConfig:
    """A sensor's specification, its model's parameters and its faults."""

    spec: SensorSpec
    params: Any
    faults: SensorFaults

    @property
    def role(self) -> str:
        """The sensor's name: its node, its YAML section."""
        return self.spec.name

    def make_sensor(self, run_seed: int, rng: Any = None) -> FaultySensor:
        """The sensor of one run behind its faults: noise stream ``rng``, or
        ``make_rng(run_seed, params.seed)``; outlier stream from the same seeds."""
        model = self.spec.model(self.params,
                                make_rng(run_seed, self.params.seed) if rng is None else rng)
        return with_faults(model, self.faults, run_seed)


def sensor_config(role: str, values: Mapping[str, Any]) -> SensorConfig:
    """A sensor node's parameters as a :class:`SensorConfig`; raise :class:`ParameterError`."""
    if role not in sensors.NAMES:
        raise ParameterError(f"unknown sensor '{role}' (one of {', '.join(sensors.NAMES)})")
    spec = sensors.spec_of(role)
    return SensorConfig(spec, spec.params.from_params(values), faults_from_params(role, values))
