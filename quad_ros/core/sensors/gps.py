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

"""The GPS: position fixes around a WGS84 datum, ``sensor_msgs/NavSatFix`` on ``gps/fix``.

Gaussian noise per ENU axis on the true position, reported as latitude,
longitude and ellipsoidal altitude around the ``map`` frame's datum with its
``diag(σ²)`` ENU covariance. The estimator brings each fix back into the
``map`` frame and fuses it as a position update (three values).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

from quad_ros.core.geodesy import GeodeticDatum, enu_to_fix, fix_to_enu
from quad_ros.core.params.getters import get_vector
from quad_ros.core.sensors.checks import (INVALID, MARKED_UNKNOWN, NO_FIX, all_finite,
                                          checked_covariance, checked_values, integer)
from quad_ros.core.sensors.spec import (Channel, Covariance9, FaultField, Fusion, SensorModel,
                                        SensorSpec, Truth, Vector3, diagonal_covariance,
                                        rate_parameter, seed_parameter)

#: ``sensor_msgs/NavSatStatus`` and ``NavSatFix`` constants a fix carries.
STATUS_NO_FIX = -1
STATUS_FIX = 0
COVARIANCE_TYPE_UNKNOWN = 0
COVARIANCE_TYPE_DIAGONAL_KNOWN = 2
#: ``NavSatFix.position_covariance_type`` values that carry a covariance:
#: APPROXIMATED (1), DIAGONAL_KNOWN (2), KNOWN (3); not UNKNOWN (0).
KNOWN_COVARIANCE_TYPES = (1, COVARIANCE_TYPE_DIAGONAL_KNOWN, 3)

_ZERO9 = (0.0,) * 9
_NAN = float("nan")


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
        """Build from the gps node's flat parameters; raise ``ParameterError``."""
        return cls(rate_hz=rate_parameter(values, "gps"),
                   sigma_m=get_vector(values, "sigma_m", 3, minimum=0.0),  # type: ignore[arg-type]
                   datum=GeodeticDatum.from_params(values), seed=seed_parameter(values))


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


class GpsSensor(SensorModel):
    """Position with Gaussian noise in ENU, reported as a WGS84 fix; three standard
    normals per fix."""

    def __init__(self, params: GpsParams, rng: Any) -> None:
        super().__init__(params, rng)
        self.covariance_enu_m2 = diagonal_covariance(params.sigma_m)

    def measure(self, truth: Truth) -> GpsFix:
        """A noisy fix of the true position ``(e, n, u)`` (m, ``map`` frame)."""
        sx, sy, sz = self.params.sigma_m
        nx, ny, nz = self.rng.standard_normal(3).tolist()
        e, n, u = truth.state[0], truth.state[1], truth.state[2]
        lat, lon, alt = enu_to_fix((e + sx * nx, n + sy * ny, u + sz * nz), self.params.datum)
        return GpsFix(lat, lon, alt, self.covariance_enu_m2)

    def fault_values(self, fix: GpsFix) -> list[list[float]]:
        """The position, in ENU metres around the datum."""
        return [list(fix_to_enu(fix.latitude_deg, fix.longitude_deg, fix.altitude_m,
                                self.params.datum))]

    def with_fault_values(self, fix: GpsFix, values: Sequence[Sequence[float]]) -> GpsFix:
        lat, lon, alt = enu_to_fix(values[0], self.params.datum)
        return GpsFix(lat, lon, alt, fix.covariance_enu_m2, fix.status, fix.covariance_type)

    def invalid_sample(self) -> GpsFix:
        """Status NO_FIX, a NaN position and covariance type UNKNOWN."""
        return GpsFix(_NAN, _NAN, _NAN, _ZERO9, STATUS_NO_FIX, COVARIANCE_TYPE_UNKNOWN)


def fuse_fix(kalman: Any, fix: GpsFix, fusion: Fusion) -> str:
    """A fix's fields (WGS84 degrees and m, ENU covariance m², its status and
    covariance type) checked, brought into the ``map`` frame and fused as a
    position update."""
    status = integer(fix.status)
    if status is None:
        return INVALID
    if status < STATUS_FIX:
        return NO_FIX
    # COVARIANCE_TYPE_UNKNOWN (0), and any type sensor_msgs does not define.
    if integer(fix.covariance_type) not in KNOWN_COVARIANCE_TYPES:
        return MARKED_UNKNOWN
    reason, geodetic = checked_values((fix.latitude_deg, fix.longitude_deg, fix.altitude_m), 3)
    if reason:
        return reason
    latitude, longitude, altitude = geodetic
    if abs(latitude) > 90.0 or abs(longitude) > 180.0:
        return INVALID
    reason, covariance = checked_covariance(fix.covariance_enu_m2)
    if reason:
        return reason
    enu = fix_to_enu(latitude, longitude, altitude, fusion.datum)
    if not all_finite(list(enu)):
        return INVALID  # an altitude so far out its conversion overflows
    return kalman.update_position(enu, covariance, fusion.gate)


SPEC = SensorSpec(
    name="gps", summary="position fixes around a WGS84 datum",
    topic="gps/fix", message="sensor_msgs/msg/NavSatFix",
    fields={"latitude": "latitude_deg", "longitude": "longitude_deg", "altitude": "altitude_m",
            "position_covariance": "covariance_enu_m2", "status": "status",
            "position_covariance_type": "covariance_type"},
    inputs=("odom",), params=GpsParams, model=GpsSensor, sample=GpsFix,
    channels=(Channel("gps", dof=3, gate_key="gps_sd", label="GPS fix", fuse=fuse_fix),),
    fault_fields=(FaultField("bias_m", "outlier_m"),))
