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

"""The ``map`` frame's WGS84 origin, and positions between ENU metres and geodetic fixes.

The GPS reports around the datum and the estimator brings its fixes back with
it; the barometer's pressure is that of the datum's altitude plus the height.
The conversions are pymap3d's (WGS84 ellipsoid).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import pymap3d

from quad_ros.core.params.getters import get_float

Vector3 = tuple[float, float, float]


@dataclass(frozen=True)
class GeodeticDatum:
    """WGS84 geodetic origin of the ``map`` frame (the ``map_datum.*`` parameters).

    Attributes
    ----------
    latitude_deg : float, in [−90, 90].
    longitude_deg : float, in [−180, 180].
    altitude_m : float, ellipsoidal height, m.
    """

    latitude_deg: float = 47.397742
    longitude_deg: float = 8.545594
    altitude_m: float = 488.0

    @classmethod
    def from_params(cls, values: Mapping[str, Any]) -> "GeodeticDatum":
        """From the shared ``map_datum.*`` parameters; raise ``ParameterError``."""
        return cls(
            latitude_deg=get_float(values, "map_datum.latitude_deg", minimum=-90.0, maximum=90.0),
            longitude_deg=get_float(values, "map_datum.longitude_deg", minimum=-180.0,
                                    maximum=180.0),
            altitude_m=get_float(values, "map_datum.altitude_m"))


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
