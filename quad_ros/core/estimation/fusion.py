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

"""Each sensor measurement checked, then fused through the filter's gate, and counted.

The estimator node (on the fields of each message) and the no-ROS loop (on
the core sensors' samples) both feed the filter through these functions, so
both fuse and reject exactly the same measurements (SPEC §8). A function
returns :data:`ACCEPTED`, or the reason the measurement was not fused; the
filter then predicts through it. It never raises, whatever the values: a
message's fields may be anything a publisher wrote.

Reasons, in the order they are looked at:

* :data:`NO_FIX`: a ``NavSatFix`` whose ``status.status`` is below
  ``STATUS_FIX`` (``STATUS_NO_FIX``, −1: the receiver has no fix);
* :data:`UNKNOWN_COVARIANCE`: a ``NavSatFix`` with ``position_covariance_type``
  ``COVARIANCE_TYPE_UNKNOWN`` (0) or not a type ``sensor_msgs`` defines; an
  ``Imu`` field whose covariance element 0 is −1 (REP-145: "not provided");
* :data:`NONFINITE`: a NaN or infinity among the values or the covariance;
* :data:`INVALID`: the wrong number of values, or values that are no
  measurement (a latitude beyond ±90°, a longitude beyond ±180°, a quaternion
  whose norm is not 1);
* :data:`INVALID_COVARIANCE`: a covariance that is not one (a negative
  variance, asymmetric, a correlation above 1), or an innovation covariance
  ``H P Hᵀ + R`` that is not positive definite;
* :data:`INNOVATION`: the normalised innovation squared above the filter's
  gate (:mod:`quad_ros.core.estimation`).

The node adds :data:`NOT_DUE` (a message stamped at a tick when its sensor is
not due, or at no tick) and :data:`ERROR` (anything unexpected). It counts
each update in :func:`tally`: ``<channel>_accepted``, ``<channel>_rejected``
and ``<channel>_rejected_<reason>``, channels being :data:`CHANNELS`.
"""

from __future__ import annotations

import math
from typing import Any, MutableMapping, Sequence

from quad_ros.core.estimation.gates import ACCEPTED, INNOVATION, INVALID_COVARIANCE
from quad_ros.core.vehicle.frames import quaternion_to_euler
from quad_ros.core.sensors.models import (COVARIANCE_TYPE_DIAGONAL_KNOWN, STATUS_FIX, GeodeticDatum,
                                          RateSchedule, fix_to_enu)

NONFINITE = "nonfinite"
NO_FIX = "no_fix"
UNKNOWN_COVARIANCE = "unknown_covariance"
INVALID = "invalid"
NOT_DUE = "not_due"
ERROR = "error"
#: Every reason a measurement is not fused.
REASONS = (NO_FIX, UNKNOWN_COVARIANCE, NONFINITE, INVALID, INVALID_COVARIANCE, INNOVATION,
           NOT_DUE, ERROR)

#: What the estimator fuses, one count set each: the GPS fix, the IMU's
#: orientation and specific force (one message, two updates), the gyro rates.
CHANNELS = ("gps", "imu_orientation", "imu_specific_force", "gyro")

#: ``NavSatFix.position_covariance_type`` values that carry a covariance:
#: APPROXIMATED (1), DIAGONAL_KNOWN (2), KNOWN (3); not UNKNOWN (0).
KNOWN_COVARIANCE_TYPES = (1, COVARIANCE_TYPE_DIAGONAL_KNOWN, 3)

#: How far a quaternion's norm may be from 1 (a float32 one is within 1e-7).
QUATERNION_NORM_TOLERANCE = 1e-3

#: Relative slack on the symmetry and the correlations of a covariance (float32 fields).
_COVARIANCE_TOLERANCE = 1e-6


def channels_of(sensor: str, use_specific_force: bool) -> tuple[str, ...]:
    """The channels a message of ``sensor`` (``gps``, ``imu``, ``gyro``) feeds."""
    if sensor == "imu":
        return ("imu_orientation", "imu_specific_force") if use_specific_force \
            else ("imu_orientation",)
    return (sensor,)


def new_counts(use_specific_force: bool) -> dict[str, int]:
    """Zero ``<channel>_accepted`` and ``<channel>_rejected`` for every channel fused."""
    channels = [c for c in CHANNELS if use_specific_force or c != "imu_specific_force"]
    return {f"{channel}_{what}": 0 for channel in channels for what in ("accepted", "rejected")}


def tally(counts: MutableMapping[str, int], channel: str, outcome: str) -> None:
    """Count one update of ``channel``: accepted, or rejected and why."""
    if outcome == ACCEPTED:
        key = f"{channel}_accepted"
        counts[key] = counts.get(key, 0) + 1
        return
    for key in (f"{channel}_rejected", f"{channel}_rejected_{outcome}"):
        counts[key] = counts.get(key, 0) + 1


def due_at(rate_hz: float, t_s: float, previous_t_s: float | None) -> bool:
    """Whether a sensor at ``rate_hz`` samples at the tick ``t_s``, the tick before
    being at ``previous_t_s`` (``None`` for the first tick): what its
    :class:`~quad_ros.core.sensors.RateSchedule`, asked at every tick, answers there."""
    schedule = RateSchedule(rate_hz)
    if previous_t_s is not None:
        schedule.due(previous_t_s)  # the schedule after the tick before, whatever it said
    return schedule.due(t_s)


# --- checks ---------------------------------------------------------------------------


def _floats(values: Any, length: int) -> list[float] | None:
    """``values`` as ``length`` floats, or ``None`` if they are not that."""
    try:
        numbers = list(map(float, values))
    except (TypeError, ValueError, OverflowError):
        return None
    return numbers if len(numbers) == length else None


def _finite(numbers: list[float]) -> bool:
    # The sum is finite only if each term is; only one that overflowed needs a closer look.
    return math.isfinite(sum(numbers)) or all(map(math.isfinite, numbers))


def _check_values(values: Any, length: int) -> tuple[str | None, list[float] | None]:
    numbers = _floats(values, length)
    if numbers is None:
        return INVALID, None
    if not _finite(numbers):
        return NONFINITE, None
    return None, numbers


def _marked_unknown(covariance: Any) -> bool:
    """REP-145 / ``sensor_msgs/Imu``: element 0 of −1 says the field is not provided."""
    try:
        return float(covariance[0]) == -1.0
    except (TypeError, ValueError, OverflowError, IndexError, KeyError):
        return False


def _check_covariance(covariance: Any) -> tuple[str | None, list[float] | None]:
    """A 3×3 row-major covariance of 9 numbers: finite, symmetric, ``|c_ij|² ≤ c_ii c_jj``,
    non-negative variances (zero is a sensor without noise). ``S`` is checked
    positive definite where it is inverted."""
    numbers = _floats(covariance, 9)
    if numbers is None:
        return INVALID_COVARIANCE, None
    if not _finite(numbers):
        return NONFINITE, None
    diagonal = numbers[0], numbers[4], numbers[8]
    if min(diagonal) < 0.0:
        return INVALID_COVARIANCE, None
    if not any(numbers[k] for k in (1, 2, 3, 5, 6, 7)):
        return None, numbers  # diagonal, as every sensor here reports it
    for i, j in ((0, 1), (0, 2), (1, 2)):
        c_ij, c_ji = numbers[3 * i + j], numbers[3 * j + i]
        scale = math.sqrt(diagonal[i] * diagonal[j])
        if abs(c_ij - c_ji) > _COVARIANCE_TOLERANCE * scale or \
                abs(c_ij) > (1.0 + _COVARIANCE_TOLERANCE) * scale:
            return INVALID_COVARIANCE, None
    return None, numbers


def _int(value: Any) -> int | None:
    """An integer field (``int8`` status, ``uint8`` type) as an int, or ``None``."""
    return value if isinstance(value, int) and not isinstance(value, bool) else None


# --- fusing ---------------------------------------------------------------------------


def fuse_fix(kalman: Any, latitude_deg: Any, longitude_deg: Any, altitude_m: Any,
             covariance_enu_m2: Any, status: Any, covariance_type: Any,
             datum: GeodeticDatum) -> str:
    """A ``NavSatFix``'s fields (WGS84 degrees and m, ENU covariance m², its
    ``status.status`` and ``position_covariance_type``) checked, brought into the
    ``map`` frame and fused as a position update."""
    status = _int(status)
    if status is None:
        return INVALID
    if status < STATUS_FIX:
        return NO_FIX
    # COVARIANCE_TYPE_UNKNOWN (0), and any type sensor_msgs does not define.
    if _int(covariance_type) not in KNOWN_COVARIANCE_TYPES:
        return UNKNOWN_COVARIANCE
    reason, geodetic = _check_values((latitude_deg, longitude_deg, altitude_m), 3)
    if reason:
        return reason
    latitude, longitude, altitude = geodetic
    if abs(latitude) > 90.0 or abs(longitude) > 180.0:
        return INVALID
    reason, covariance = _check_covariance(covariance_enu_m2)
    if reason:
        return reason
    enu = fix_to_enu(latitude, longitude, altitude, datum)
    if not _finite(list(enu)):
        return INVALID  # an altitude so far out its conversion overflows
    return kalman.update_position(enu, covariance)


def fuse_orientation(kalman: Any, quaternion_xyzw: Any, covariance_rad2: Any) -> str:
    """An AHRS orientation (unit quaternion x, y, z, w, body to world) and its
    covariance on (roll, pitch, yaw), rad², fused as an attitude update."""
    if _marked_unknown(covariance_rad2):
        return UNKNOWN_COVARIANCE
    reason, quaternion = _check_values(quaternion_xyzw, 4)
    if reason:
        return reason
    norm = math.sqrt(sum(q * q for q in quaternion))
    if not abs(norm - 1.0) <= QUATERNION_NORM_TOLERANCE:
        return INVALID
    reason, covariance = _check_covariance(covariance_rad2)
    if reason:
        return reason
    return kalman.update_attitude(quaternion_to_euler(*quaternion), covariance)


def _vector_and_covariance(values: Any, covariance: Any
                           ) -> tuple[str | None, list[float] | None, list[float] | None]:
    """A 3-vector reading and its 3×3 covariance checked: (reason or ``None``, both)."""
    if _marked_unknown(covariance):
        return UNKNOWN_COVARIANCE, None, None
    reason, vector = _check_values(values, 3)
    if reason:
        return reason, None, None
    reason, checked = _check_covariance(covariance)
    return reason, vector, checked


def fuse_specific_force(kalman: Any, force_body_mps2: Any, gamma: Sequence[float],
                        covariance_m2ps4: Any) -> str:
    """An accelerometer's specific force (body frame, m/s²) and covariance,
    (m/s²)², fused at the inputs ``gamma`` applied since the last tick (a valid
    command: the caller's)."""
    reason, force, covariance = _vector_and_covariance(force_body_mps2, covariance_m2ps4)
    return reason or kalman.update_specific_force(force, gamma, covariance)


def fuse_rates(kalman: Any, rates_body_radps: Any, covariance_rad2ps2: Any) -> str:
    """A gyro's body rates (rad/s) and covariance, (rad/s)², fused as a rate update."""
    reason, rates, covariance = _vector_and_covariance(rates_body_radps, covariance_rad2ps2)
    return reason or kalman.update_rates(rates, covariance)
