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

"""Sensor models (SPEC §3): GPS, IMU (AHRS orientation and specific force) and gyro.

Each sensor has its own rate, noise and seeded :class:`numpy.random.Generator`
(build it with :func:`quad_ros.core.rng.make_rng` from the run seed and the
sensor's ``seed`` parameter, or use the sensors' ``seeded`` constructors).
Noise is zero-mean Gaussian and independent per channel and per sample.
Every covariance is 9 floats, a row-major 3×3 matrix, as ``sensor_msgs``
carries it; :data:`UNKNOWN_COVARIANCE` marks a field a sensor does not measure
(REP-145: element 0 is −1).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
import pymap3d

from quad_ros.core.vehicle.frames import euler_to_quaternion, rotation_matrix, world_to_body
from quad_ros.core.params.getters import (ParameterError, get_float, get_int, get_positive,
                                          get_vector)
from quad_ros.core.rng import make_rng

Vector3 = tuple[float, float, float]
Covariance9 = tuple[float, float, float, float, float, float, float, float, float]

#: Covariance of a field the sensor does not measure (REP-145).
UNKNOWN_COVARIANCE: Covariance9 = (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

#: Tolerance, in samples, on the sample index of a time: ``t·rate`` that is an
#: integer up to float rounding (0.3·10 = 2.9999…) counts as that sample.
_INDEX_TOLERANCE = 1e-9


def diagonal_covariance(sigmas: Sequence[float]) -> Covariance9:
    """Row-major 3×3 covariance ``diag(σ²)`` from three standard deviations."""
    sx, sy, sz = sigmas
    return (sx * sx, 0.0, 0.0, 0.0, sy * sy, 0.0, 0.0, 0.0, sz * sz)


class RateSchedule:
    """When a sensor samples: at ``t = n / rate_hz``, n = 0, 1, 2, …

    Sample instants come from an integer count, not from adding periods, so
    they stay exact over long runs: stepping ``T`` seconds from ``t = 0``
    (excluded ``T``) gives exactly ``rate·T`` samples when that is an integer.

    Parameters
    ----------
    rate_hz : float
        Sample rate, Hz (> 0).
    """

    def __init__(self, rate_hz: float) -> None:
        if not rate_hz > 0.0 or not math.isfinite(rate_hz):
            raise ParameterError(f"sample rate must be a finite number > 0, got {rate_hz}")
        self.rate_hz = float(rate_hz)
        self.next_index = 0

    @property
    def period_s(self) -> float:
        """Time between samples, s."""
        return 1.0 / self.rate_hz

    @property
    def next_time_s(self) -> float:
        """Sim time of the next sample instant, s."""
        return self.next_index / self.rate_hz

    def due(self, t_s: float) -> bool:
        """Whether a sample is due at ``t_s``; if so, the instant counts as taken.

        Call it at every time step, with non-decreasing times. When several
        sample instants passed since the last call (a coarse caller), it answers
        true once and skips to the next instant after ``t_s``: a sensor does not
        produce a burst of stale samples.
        """
        index = math.floor(t_s * self.rate_hz + _INDEX_TOLERANCE)
        if index < self.next_index:
            return False
        self.next_index = index + 1
        return True

    def reset(self, t_s: float = 0.0) -> None:
        """Start again: the next sample is the first instant at or after ``t_s``."""
        self.next_index = max(0, math.ceil(t_s * self.rate_hz - _INDEX_TOLERANCE))


def _get_seed(values: Mapping[str, Any]) -> int:
    return get_int(values, "seed", minimum=0)


# --- GPS ------------------------------------------------------------------------------


@dataclass(frozen=True)
class GeodeticDatum:
    """WGS84 geodetic origin of the ``map`` frame.

    Attributes
    ----------
    latitude_deg : float, in [−90, 90].
    longitude_deg : float, in [−180, 180].
    altitude_m : float, ellipsoidal height, m.
    """

    latitude_deg: float = 47.397742
    longitude_deg: float = 8.545594
    altitude_m: float = 488.0


@dataclass(frozen=True)
class GpsParams:
    """GPS configuration (``/**/gps``).

    Attributes
    ----------
    rate_hz : float, Hz (> 0).
    sigma_m : (3,) floats, noise σ per ENU axis (east, north, up), m (≥ 0).
    datum : GeodeticDatum, the map origin.
    seed : int, component seed (≥ 0).
    """

    rate_hz: float = 10.0
    sigma_m: Vector3 = (0.5, 0.5, 0.5)
    datum: GeodeticDatum = GeodeticDatum()
    seed: int = 1

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> "GpsParams":
        """Build from the gps node's flat parameters; raise :class:`ParameterError`."""
        return cls(
            rate_hz=get_positive(values, "gps_rate_hz"),
            sigma_m=get_vector(values, "sigma_m", 3, minimum=0.0),  # type: ignore[arg-type]
            datum=GeodeticDatum(
                latitude_deg=get_float(values, "map_datum.latitude_deg", minimum=-90.0, maximum=90.0),
                longitude_deg=get_float(values, "map_datum.longitude_deg", minimum=-180.0,
                                        maximum=180.0),
                altitude_m=get_float(values, "map_datum.altitude_m"),
            ),
            seed=_get_seed(values),
        )


#: ``sensor_msgs/NavSatStatus`` and ``NavSatFix`` constants a fix carries.
STATUS_NO_FIX = -1
STATUS_FIX = 0
COVARIANCE_TYPE_UNKNOWN = 0
COVARIANCE_TYPE_DIAGONAL_KNOWN = 2


@dataclass(frozen=True, slots=True)
class GpsFix:
    """One GPS fix, the content of a ``sensor_msgs/NavSatFix``.

    Attributes
    ----------
    latitude_deg, longitude_deg : float, WGS84, degrees.
    altitude_m : float, height above the WGS84 ellipsoid, m.
    covariance_enu_m2 : 9 floats, row-major 3×3 ``diag(σ²)`` in ENU, m²
        (NavSatFix ``position_covariance``).
    status : int, NavSatStatus ``status``: :data:`STATUS_FIX` (0), or
        :data:`STATUS_NO_FIX` (−1) when the receiver has no fix.
    covariance_type : int, NavSatFix ``position_covariance_type``:
        :data:`COVARIANCE_TYPE_DIAGONAL_KNOWN` (2), or
        :data:`COVARIANCE_TYPE_UNKNOWN` (0).
    """

    latitude_deg: float
    longitude_deg: float
    altitude_m: float
    covariance_enu_m2: Covariance9
    status: int = STATUS_FIX
    covariance_type: int = COVARIANCE_TYPE_DIAGONAL_KNOWN



def enu_to_fix(position_enu_m: Sequence[float], datum: GeodeticDatum) -> Vector3:
    """ENU position (m) around ``datum`` to ``(latitude°, longitude°, altitude m)``, WGS84."""
    e, n, u = position_enu_m
    lat, lon, alt = pymap3d.enu2geodetic(e, n, u, datum.latitude_deg, datum.longitude_deg,
                                         datum.altitude_m)
    return float(lat), float(lon), float(alt)


def fix_to_enu(latitude_deg: float, longitude_deg: float, altitude_m: float,
               datum: GeodeticDatum) -> Vector3:
    """WGS84 ``(latitude°, longitude°, altitude m)`` to ENU ``(e, n, u)`` in m around ``datum``.

    The inverse of :func:`enu_to_fix`; the estimator uses it to bring fixes
    back into the ``map`` frame.
    """
    e, n, u = pymap3d.geodetic2enu(latitude_deg, longitude_deg, altitude_m, datum.latitude_deg,
                                   datum.longitude_deg, datum.altitude_m)
    return float(e), float(n), float(u)


class GpsSensor:
    """Position with Gaussian noise in ENU, reported as a WGS84 fix.

    Parameters
    ----------
    params : GpsParams
    rng : numpy.random.Generator
        Noise stream; three standard normals per fix.
    """

    def __init__(self, params: GpsParams, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng
        self.schedule = RateSchedule(params.rate_hz)
        self.covariance_enu_m2 = diagonal_covariance(params.sigma_m)

    @classmethod
    def seeded(cls, params: GpsParams, run_seed: int) -> "GpsSensor":
        """The GPS of one run: noise stream ``make_rng(run_seed, params.seed)``."""
        return cls(params, make_rng(run_seed, params.seed))

    @property
    def rate_hz(self) -> float:
        """Fix rate, Hz."""
        return self.params.rate_hz

    def due(self, t_s: float) -> bool:
        """Whether a fix is due at ``t_s`` (see :meth:`RateSchedule.due`)."""
        return self.schedule.due(t_s)

    def measure(self, position_enu_m: Sequence[float]) -> GpsFix:
        """A noisy fix of the true position ``(e, n, u)`` (m, ``map`` frame)."""
        sx, sy, sz = self.params.sigma_m
        nx, ny, nz = self.rng.standard_normal(3).tolist()
        e, n, u = position_enu_m
        lat, lon, alt = enu_to_fix((e + sx * nx, n + sy * ny, u + sz * nz), self.params.datum)
        return GpsFix(lat, lon, alt, self.covariance_enu_m2)


# --- IMU ------------------------------------------------------------------------------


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
        """Build from the imu node's flat parameters; raise :class:`ParameterError`."""
        return cls(
            rate_hz=get_positive(values, "imu_rate_hz"),
            orientation_sigma_rad=get_float(values, "orientation_sigma_rad", minimum=0.0),
            specific_force_sigma_mps2=get_float(values, "specific_force_sigma_mps2", minimum=0.0),
            seed=_get_seed(values),
        )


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


class ImuSensor:
    """Orientation as an AHRS reports it, and specific force, with Gaussian noise.

    Parameters
    ----------
    params : ImuParams
    rng : numpy.random.Generator
        Noise stream; six standard normals per sample (three angles, three forces).
    """

    def __init__(self, params: ImuParams, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng
        self.schedule = RateSchedule(params.rate_hz)
        s_o = params.orientation_sigma_rad
        s_f = params.specific_force_sigma_mps2
        self.orientation_covariance = diagonal_covariance((s_o, s_o, s_o))
        self.specific_force_covariance = diagonal_covariance((s_f, s_f, s_f))

    @classmethod
    def seeded(cls, params: ImuParams, run_seed: int) -> "ImuSensor":
        """The IMU of one run: noise stream ``make_rng(run_seed, params.seed)``."""
        return cls(params, make_rng(run_seed, params.seed))

    @property
    def rate_hz(self) -> float:
        """Sample rate, Hz."""
        return self.params.rate_hz

    def due(self, t_s: float) -> bool:
        """Whether a sample is due at ``t_s`` (see :meth:`RateSchedule.due`)."""
        return self.schedule.due(t_s)

    def measure(self, state: Sequence[float], acceleration_world_mps2: Sequence[float],
                gravity_mps2: float) -> ImuSample:
        """A noisy sample of the vehicle's attitude and specific force.

        Parameters
        ----------
        state : sequence of 12 floats
            True state (:mod:`quad_ros.core.model` layout); uses φ, θ, ψ.
        acceleration_world_mps2 : sequence of 3 floats
            True acceleration ``p̈`` in the world frame, m/s² (zero at rest).
        gravity_mps2 : float
            g, m/s²; gravity is ``(0, 0, −g)`` in ENU.
        """
        n = self.rng.standard_normal(6).tolist()
        phi, theta, psi = state[6], state[7], state[8]
        # An accelerometer senses everything but gravity: f = Rᵀ(p̈ − (0, 0, −g)).
        ax, ay, az = acceleration_world_mps2
        fx, fy, fz = world_to_body(rotation_matrix(phi, theta, psi), (ax, ay, az + gravity_mps2))
        s_o = self.params.orientation_sigma_rad
        s_f = self.params.specific_force_sigma_mps2
        quaternion = euler_to_quaternion(phi + s_o * n[0], theta + s_o * n[1], psi + s_o * n[2])
        force = (fx + s_f * n[3], fy + s_f * n[4], fz + s_f * n[5])
        return ImuSample(quaternion, self.orientation_covariance, force,
                         self.specific_force_covariance)


# --- gyro -----------------------------------------------------------------------------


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
        """Build from the gyro node's flat parameters; raise :class:`ParameterError`."""
        return cls(
            rate_hz=get_positive(values, "gyro_rate_hz"),
            sigma_radps=get_float(values, "sigma_radps", minimum=0.0),
            seed=_get_seed(values),
        )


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


class GyroSensor:
    """Body angular rates with Gaussian noise.

    Parameters
    ----------
    params : GyroParams
    rng : numpy.random.Generator
        Noise stream; three standard normals per sample.
    """

    def __init__(self, params: GyroParams, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng
        self.schedule = RateSchedule(params.rate_hz)
        s = params.sigma_radps
        self.covariance = diagonal_covariance((s, s, s))

    @classmethod
    def seeded(cls, params: GyroParams, run_seed: int) -> "GyroSensor":
        """The gyro of one run: noise stream ``make_rng(run_seed, params.seed)``."""
        return cls(params, make_rng(run_seed, params.seed))

    @property
    def rate_hz(self) -> float:
        """Sample rate, Hz."""
        return self.params.rate_hz

    def due(self, t_s: float) -> bool:
        """Whether a sample is due at ``t_s`` (see :meth:`RateSchedule.due`)."""
        return self.schedule.due(t_s)

    def measure(self, state: Sequence[float]) -> GyroSample:
        """A noisy sample of the body rates ``(ωx, ωy, ωz)`` = ``state[9:12]``, rad/s."""
        s = self.params.sigma_radps
        nx, ny, nz = self.rng.standard_normal(3).tolist()
        rates = (state[9] + s * nx, state[10] + s * ny, state[11] + s * nz)
        return GyroSample(rates, self.covariance)
