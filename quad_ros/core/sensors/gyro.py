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

"""The gyro: body angular rates, ``sensor_msgs/Imu`` (rates only) on ``gyro/data``.

Gaussian noise per body axis on the true rates; the message's orientation and
linear acceleration fields are marked unknown (REP-145). The estimator fuses
the rates as a rate update (three values).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from quad_ros.core.params.getters import get_float
from quad_ros.core.sensors.checks import checked_reading
from quad_ros.core.sensors.spec import (UNKNOWN_COVARIANCE, Channel, Covariance9, FaultField,
                                        Fusion, SensorModel, SensorSpec, Truth, Vector3,
                                        diagonal_covariance, rate_parameter, seed_parameter)


@dataclass(frozen=True)
class GyroParams:
    """Gyro configuration (``/**/gyro``).

    Attributes
    ----------
    rate_hz : float, Hz (> 0).
    sigma_radps : float, noise σ per body axis, rad/s (≥ 0).
    seed : int, component seed (≥ 0).
    """

    rate_hz: float = 100.0
    sigma_radps: float = 0.005
    seed: int = 3

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> "GyroParams":
        """Build from the gyro node's flat parameters; raise ``ParameterError``."""
        return cls(rate_hz=rate_parameter(values, "gyro"),
                   sigma_radps=get_float(values, "sigma_radps", minimum=0.0),
                   seed=seed_parameter(values))


@dataclass(frozen=True, slots=True)
class GyroSample:
    """One gyro sample, the angular-velocity field of ``sensor_msgs/Imu``.

    Attributes
    ----------
    rates_body_radps : 3 floats, body (FLU) angular rates, rad/s.
    covariance : 9 floats, ``diag(σ²)``, (rad/s)².
    """

    rates_body_radps: Vector3
    covariance: Covariance9


class GyroSensor(SensorModel):
    """Body angular rates with Gaussian noise; three standard normals per sample."""

    def __init__(self, params: GyroParams, rng: Any) -> None:
        super().__init__(params, rng)
        s = params.sigma_radps
        self.covariance = diagonal_covariance((s, s, s))

    def measure(self, truth: Truth) -> GyroSample:
        """A noisy sample of the body rates ``(ωx, ωy, ωz)`` = ``state[9:12]``, rad/s."""
        s = self.params.sigma_radps
        nx, ny, nz = self.rng.standard_normal(3).tolist()
        state = truth.state
        return GyroSample((state[9] + s * nx, state[10] + s * ny, state[11] + s * nz),
                          self.covariance)

    def fault_values(self, sample: GyroSample) -> list[list[float]]:
        """The body rates, rad/s."""
        return [list(sample.rates_body_radps)]

    def with_fault_values(self, sample: GyroSample,
                          values: Sequence[Sequence[float]]) -> GyroSample:
        return GyroSample(tuple(values[0]), sample.covariance)  # type: ignore[arg-type]

    def invalid_sample(self) -> GyroSample:
        """The covariance marked not provided (−1), zero rates."""
        return GyroSample((0.0, 0.0, 0.0), UNKNOWN_COVARIANCE)


def fuse_rates(kalman: Any, sample: GyroSample, fusion: Fusion) -> str:
    """A gyro's body rates (rad/s) and covariance, (rad/s)², fused as a rate update."""
    reason, rates, covariance = checked_reading(sample.rates_body_radps, sample.covariance)
    return reason or kalman.update_rates(rates, covariance, fusion.gate)


SPEC = SensorSpec(
    name="gyro", summary="body angular rates",
    topic="gyro/data", message="sensor_msgs/msg/Imu",
    fields={"angular_velocity": "rates_body_radps", "angular_velocity_covariance": "covariance"},
    inputs=("odom",), params=GyroParams, model=GyroSensor, sample=GyroSample,
    channels=(Channel("gyro", dof=3, gate_key="gyro_sd", label="gyro rates", fuse=fuse_rates),),
    fault_fields=(FaultField("bias_radps", "outlier_radps"),))
