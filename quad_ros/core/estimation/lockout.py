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

"""Resets: a filter that has refused a sensor for long does not lock itself out.

The gates protect the filter from bad measurements, but they trust its
covariance. When the filter flies on prediction while its model is wrong (the
IMU and the gyro refused for seconds in a turn: the hover model leaves out the
thrust lost to the tilt), its state drifts farther than its covariance says.
The good measurements that come back then fail the gate, nothing pulls the
state back and the drift grows: the filter has locked itself out, and the
vehicle follows its estimate off the path (docs/faults.md, "Sensor faults").

Flight estimators reset instead: PX4 EKF2 resets its position and velocity to
the GPS once GPS fusion has failed its innovation test for longer than a
timeout. Here every channel with states of its own to forget
(:data:`FORGETS`) gets the same: once it has gone ``reset_timeout_s`` without
a measurement fused (refused at the gate, or none valid) and the next one
fails the gate, the filter forgets those states (:func:`forget`: their
correlations cleared, their variances raised to the prior's,
``initial_sigma.*``, unless larger) and fuses the measurement again through
the gate, which a measurement that fits the world now passes. The GPS
forgets the position altogether (a variance of 1 km²·10⁰: any drift is
inside it), so its fix is taken as it is, and the velocity with it. The
timeout then starts again: a sensor that keeps sending bad values moves the
estimate at most once per timeout.

A normal flight never comes near it: a good reading fails a 5 σ gate with a
chance of 5.7·10⁻⁷, and a reset needs every reading of the timeout refused
or missing and the next one refused.
"""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from quad_ros.core.estimation.gates import ACCEPTED, INNOVATION
from quad_ros.core.estimation.noise import initial_covariance
from quad_ros.core.params.getters import get_positive
from quad_ros.core.sensors.spec import rate_parameter
from quad_ros.core.vehicle.model import ATTITUDE, POSITION, RATES, VELOCITY

#: The parameter: how long without a measurement fused before a refused one resets, s.
TIMEOUT_KEY = "reset_timeout_s"

#: Variance the GPS reset gives the position, m² (1 km σ): any drift is well inside
#: it, so the fix fused next moves the position all the way to itself.
FORGOTTEN_POSITION_VARIANCE_M2 = 1e6

#: What each channel's reset forgets: the state blocks it reads, and for each the
#: variance to raise it to (``None``: the prior's). The barometer has none of its own.
FORGETS: dict[str, tuple[tuple[slice, float | None], ...]] = {
    "gps": ((POSITION, FORGOTTEN_POSITION_VARIANCE_M2), (VELOCITY, None)),
    "imu_specific_force": ((VELOCITY, None),),
    "imu_orientation": ((ATTITUDE, None),),
    "gyro": ((RATES, None),),
}


def resets_key(channel: str) -> str:
    """The count of a channel's resets."""
    return f"{channel}_resets"


def forget(kalman: Any, variances: Sequence[tuple[slice, float]]) -> None:
    """Make ``kalman`` forget the state blocks of ``variances`` (block, variance):
    their rows and columns of ``P`` cleared but the diagonal, which is raised to
    the block's variance where it is smaller; the state itself is left alone."""
    P = kalman.P
    for block, variance in variances:
        index = np.arange(block.start, block.stop)
        diagonal = np.maximum(P[index, index], variance)
        P[block, :] = 0.0
        P[:, block] = 0.0
        P[index, index] = diagonal
    kalman.reset(kalman.x, P)


class Lockout:
    """How long one channel has gone unfused, and when that resets the filter.

    Parameters
    ----------
    values : mapping
        The estimator's flat parameters: :data:`TIMEOUT_KEY` (> 0, s), the
        sensor's rate ``<sensor>_rate_hz`` and ``initial_sigma.*``.
    sensor, channel : the sensor's name and the channel's (a key of :data:`FORGETS`).

    Attributes
    ----------
    limit : int, readings not fused in a row after which a refused one resets (≥ 1).
    not_fused : int, the readings since the last one fused (or the last reset).
    variances : ``(block, variance)`` pairs: what the reset raises the blocks to.
    """

    def __init__(self, values: Mapping[str, Any], sensor: str, channel: str) -> None:
        timeout_s = get_positive(values, TIMEOUT_KEY)
        self.limit = max(1, math.ceil(timeout_s * rate_parameter(values, sensor) - 1e-9))
        prior = np.diag(initial_covariance(values))
        self.variances = tuple((block, float(prior[block.start]) if variance is None
                                else variance) for block, variance in FORGETS[channel])
        self.not_fused = 0

    def due(self, outcome: str) -> bool:
        """Count one reading that did ``outcome``; whether it calls for a reset:
        refused at the gate after ``limit`` readings in a row not fused."""
        if outcome == ACCEPTED:
            self.not_fused = 0
            return False
        self.not_fused += 1
        return outcome == INNOVATION and self.not_fused > self.limit

    def reset(self, kalman: Any) -> None:
        """Forget the channel's states (:func:`forget`); the timeout starts again."""
        forget(kalman, self.variances)
        self.not_fused = 0
