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

"""What a measurement must be to be fused, and the reasons one is not.

Each channel's ``fuse`` (:class:`quad_ros.core.sensors.spec.Channel`) checks
the fields of a sample with these functions before it calls the filter; a
sample's fields may be anything a publisher wrote, so none of them raises.
Reasons, in the order they are looked at:

* :data:`NO_FIX`: a ``NavSatFix`` whose ``status.status`` is below
  ``STATUS_FIX`` (``STATUS_NO_FIX``, −1: the receiver has no fix);
* :data:`MARKED_UNKNOWN`: a ``NavSatFix`` with ``position_covariance_type``
  ``COVARIANCE_TYPE_UNKNOWN`` (0) or not a type ``sensor_msgs`` defines; a
  field whose covariance element 0 is −1 (REP-145: "not provided");
* :data:`NONFINITE`: a NaN or infinity among the values or the covariance;
* :data:`INVALID`: the wrong number of values, or values that are no
  measurement (a latitude beyond ±90°, a quaternion whose norm is not 1);
* :data:`~quad_ros.core.estimation.gates.INVALID_COVARIANCE`: a covariance
  that is not one (a negative variance, asymmetric, a correlation above 1), or
  an innovation covariance ``H P Hᵀ + R`` that is not positive definite;
* :data:`~quad_ros.core.estimation.gates.INNOVATION`: the normalised
  innovation squared above the channel's gate.

The estimator node adds :data:`NOT_DUE` (a message stamped at a tick when its
sensor is not due, or at no tick) and :data:`ERROR` (anything unexpected).
"""

from __future__ import annotations

import math
from typing import Any

from quad_ros.core.estimation.gates import INNOVATION, INVALID_COVARIANCE

NONFINITE = "nonfinite"
NO_FIX = "no_fix"
MARKED_UNKNOWN = "unknown_covariance"
INVALID = "invalid"
NOT_DUE = "not_due"
ERROR = "error"
#: Every reason a measurement is not fused.
REASONS = (NO_FIX, MARKED_UNKNOWN, NONFINITE, INVALID, INVALID_COVARIANCE, INNOVATION,
           NOT_DUE, ERROR)

#: Relative slack on the symmetry and the correlations of a covariance (float32 fields).
_COVARIANCE_TOLERANCE = 1e-6


def floats(values: Any, length: int) -> list[float] | None:
    """``values`` as ``length`` floats, or ``None`` if they are not that."""
    try:
        numbers = list(map(float, values))
    except (TypeError, ValueError, OverflowError):
        return None
    return numbers if len(numbers) == length else None


def all_finite(numbers: list[float]) -> bool:
    """Whether every number is finite."""
    # The sum is finite only if each term is; only one that overflowed needs a closer look.
    return math.isfinite(sum(numbers)) or all(map(math.isfinite, numbers))


def checked_values(values: Any, length: int) -> tuple[str | None, list[float] | None]:
    """``(None, values as floats)``, or ``(reason, None)``: not ``length`` finite numbers."""
    numbers = floats(values, length)
    if numbers is None:
        return INVALID, None
    if not all_finite(numbers):
        return NONFINITE, None
    return None, numbers


def marked_unknown(covariance: Any) -> bool:
    """REP-145 / ``sensor_msgs/Imu``: element 0 of −1 says the field is not provided."""
    try:
        return float(covariance[0]) == -1.0
    except (TypeError, ValueError, OverflowError, IndexError, KeyError):
        return False


def checked_covariance(covariance: Any, size: int = 3) -> tuple[str | None, list[float] | None]:
    """A ``size``×``size`` row-major covariance: finite, symmetric, ``|c_ij|² ≤ c_ii c_jj``,
    non-negative variances (zero is a sensor without noise). ``S`` is checked
    positive definite where it is inverted."""
    numbers = floats(covariance, size * size)
    if numbers is None:
        return INVALID_COVARIANCE, None
    if not all_finite(numbers):
        return NONFINITE, None
    diagonal = numbers[::size + 1]
    if min(diagonal) < 0.0:
        return INVALID_COVARIANCE, None
    if not any(numbers[i * size + j] for i in range(size) for j in range(size) if i != j):
        return None, numbers  # diagonal, as every sensor here reports it
    for i in range(size):
        for j in range(i + 1, size):
            c_ij, c_ji = numbers[size * i + j], numbers[size * j + i]
            scale = math.sqrt(diagonal[i] * diagonal[j])
            if abs(c_ij - c_ji) > _COVARIANCE_TOLERANCE * scale or \
                    abs(c_ij) > (1.0 + _COVARIANCE_TOLERANCE) * scale:
                return INVALID_COVARIANCE, None
    return None, numbers


def checked_reading(values: Any, covariance: Any, length: int = 3
                    ) -> tuple[str | None, list[float] | None, list[float] | None]:
    """A reading of ``length`` values and its covariance checked: ``(reason or None,
    values, covariance)``; a covariance marked unknown is :data:`MARKED_UNKNOWN`."""
    if marked_unknown(covariance):
        return MARKED_UNKNOWN, None, None
    reason, vector = checked_values(values, length)
    if reason:
        return reason, None, None
    reason, checked = checked_covariance(covariance, length)
    return reason, vector, checked


def integer(value: Any) -> int | None:
    """An integer field (``int8`` status, ``uint8`` type) as an int, or ``None``."""
    return value if isinstance(value, int) and not isinstance(value, bool) else None
