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

"""The IMU: orientation as an AHRS gives it and specific force, ``sensor_msgs/Imu`` on ``imu/data``.

Gaussian noise on each Euler angle of the true attitude (reported as a unit
quaternion, body FLU to world ENU) and on each body axis of the specific force
``f = Rᵀ(p̈ − g_vec)`` (+g on z at rest, REP-145); its angular velocity field
is marked unknown. The estimator fuses the orientation as an attitude update
and, with ``use_specific_force``, the specific force as an update of its own.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from quad_ros.core.params.getters import get_float
from quad_ros.core.sensors.checks import (INVALID, MARKED_UNKNOWN, checked_covariance,
                                          checked_reading, checked_values, marked_unknown)
from quad_ros.core.sensors.spec import (UNKNOWN_COVARIANCE, Channel, Covariance9, FaultField,
                                        Fusion, SensorModel, SensorSpec, Truth, Vector3,
                                        diagonal_covariance, rate_parameter, seed_parameter)
from quad_ros.core.vehicle.frames import (euler_to_quaternion, quaternion_to_euler,
                                          rotation_matrix, world_to_body)

#: How far a quaternion's norm may be from 1 (a float32 one is within 1e-7).
QUATERNION_NORM_TOLERANCE = 1e-3


@dataclass(frozen=True)
class ImuParams:
    """IMU configuration (``/**/imu``).

    Attributes
    ----------
    rate_hz : float, Hz (> 0).
    orientation_sigma_rad : float, noise σ on each Euler angle, rad (≥ 0).
    specific_force_sigma_mps2 : float, noise σ per body axis, m/s² (≥ 0).
    seed : int, component seed (≥ 0).
    """

    rate_hz: float = 100.0
    orientation_sigma_rad: float = 0.01
    specific_force_sigma_mps2: float = 0.05
    seed: int = 2

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> "ImuParams":
        """Build from the imu node's flat parameters; raise ``ParameterError``."""
        return cls(
            rate_hz=rate_parameter(values, "imu"),
            orientation_sigma_rad=get_float(values, "orientation_sigma_rad", minimum=0.0),
            specific_force_sigma_mps2=get_float(values, "specific_force_sigma_mps2", minimum=0.0),
            seed=seed_parameter(values))


@dataclass(frozen=True, slots=True)
class ImuSample:
    """One IMU sample, the orientation and linear-acceleration fields of ``sensor_msgs/Imu``.

    Attributes
    ----------
    orientation_xyzw : 4 floats, unit quaternion body (FLU) → world (ENU).
    orientation_covariance : 9 floats, ``diag(σ²)`` on (roll, pitch, yaw), rad².
    specific_force_body_mps2 : 3 floats, ``Rᵀ(p̈ − g_vec)`` in the body frame, m/s²
        (+g on z at rest, REP-145).
    specific_force_covariance : 9 floats, ``diag(σ²)``, (m/s²)².
    """

    orientation_xyzw: tuple[float, float, float, float]
    orientation_covariance: Covariance9
    specific_force_body_mps2: Vector3
    specific_force_covariance: Covariance9


class ImuSensor(SensorModel):
    """Orientation as an AHRS reports it, and specific force, with Gaussian noise;
    six standard normals per sample (three angles, three forces)."""

    def __init__(self, params: ImuParams, rng: Any) -> None:
        super().__init__(params, rng)
        s_o = params.orientation_sigma_rad
        s_f = params.specific_force_sigma_mps2
        self.orientation_covariance = diagonal_covariance((s_o, s_o, s_o))
        self.specific_force_covariance = diagonal_covariance((s_f, s_f, s_f))

    def measure(self, truth: Truth) -> ImuSample:
        """A noisy sample of the vehicle's attitude (φ, θ, ψ of the state) and of its
        specific force, from the true acceleration ``p̈`` (zero at rest)."""
        n = self.rng.standard_normal(6).tolist()
        state = truth.state
        phi, theta, psi = state[6], state[7], state[8]
        # An accelerometer senses everything but gravity: f = Rᵀ(p̈ − (0, 0, −g)).
        ax, ay, az = truth.acceleration_mps2
        fx, fy, fz = world_to_body(rotation_matrix(phi, theta, psi),
                                   (ax, ay, az + truth.gravity_mps2))
        s_o = self.params.orientation_sigma_rad
        s_f = self.params.specific_force_sigma_mps2
        quaternion = euler_to_quaternion(phi + s_o * n[0], theta + s_o * n[1], psi + s_o * n[2])
        force = (fx + s_f * n[3], fy + s_f * n[4], fz + s_f * n[5])
        return ImuSample(quaternion, self.orientation_covariance, force,
                         self.specific_force_covariance)

    def fault_values(self, sample: ImuSample) -> list[list[float]]:
        """The orientation as (roll, pitch, yaw) in rad, and the specific force."""
        return [list(quaternion_to_euler(*sample.orientation_xyzw)),
                list(sample.specific_force_body_mps2)]

    def with_fault_values(self, sample: ImuSample, values: Sequence[Sequence[float]]) -> ImuSample:
        return ImuSample(euler_to_quaternion(*values[0]), sample.orientation_covariance,
                         tuple(values[1]), sample.specific_force_covariance)  # type: ignore[arg-type]

    def invalid_sample(self) -> ImuSample:
        """Both covariances marked not provided (−1), the message's default values."""
        return ImuSample((0.0, 0.0, 0.0, 1.0), UNKNOWN_COVARIANCE, (0.0, 0.0, 0.0),
                         UNKNOWN_COVARIANCE)


def fuse_orientation(kalman: Any, sample: ImuSample, fusion: Fusion) -> str:
    """An AHRS orientation (unit quaternion x, y, z, w, body to world) and its
    covariance on (roll, pitch, yaw), rad², fused as an attitude update."""
    if marked_unknown(sample.orientation_covariance):
        return MARKED_UNKNOWN
    reason, quaternion = checked_values(sample.orientation_xyzw, 4)
    if reason:
        return reason
    norm = math.sqrt(sum(q * q for q in quaternion))
    if not abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE:
        return INVALID
    reason, covariance = checked_covariance(sample.orientation_covariance)
    if reason:
        return reason
    return kalman.update_attitude(quaternion_to_euler(*quaternion), covariance, fusion.gate)


def fuse_specific_force(kalman: Any, sample: ImuSample, fusion: Fusion) -> str:
    """An accelerometer's specific force (body frame, m/s²) and covariance, (m/s²)²,
    fused at the inputs applied since the last tick (a valid command: the caller's)."""
    reason, force, covariance = checked_reading(sample.specific_force_body_mps2,
                                                sample.specific_force_covariance)
    return reason or kalman.update_specific_force(force, fusion.gamma, covariance, fusion.gate)


SPEC = SensorSpec(
    name="imu", summary="orientation and specific force, body frame",
    topic="imu/data", message="sensor_msgs/msg/Imu",
    fields={"orientation": "orientation_xyzw", "orientation_covariance": "orientation_covariance",
            "linear_acceleration": "specific_force_body_mps2",
            "linear_acceleration_covariance": "specific_force_covariance"},
    inputs=("odom", "accel"), params=ImuParams, model=ImuSensor, sample=ImuSample,
    channels=(
        Channel("imu_orientation", dof=3, gate_key="orientation_sd", label="IMU orientation",
                fuse=fuse_orientation),
        Channel("imu_specific_force", dof=3, gate_key="specific_force_sd",
                label="IMU specific force", fuse=fuse_specific_force,
                enabled_by="use_specific_force", needs_command=True)),
    fault_fields=(FaultField("orientation_bias_rad", "orientation_outlier_rad"),
                  FaultField("specific_force_bias_mps2", "specific_force_outlier_mps2")))
