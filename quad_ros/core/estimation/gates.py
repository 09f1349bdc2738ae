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

"""Innovation gates: the χ² test each fusion passes, and what an update did."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping


from quad_ros.core.params.getters import get_float


#: What an update did: fused the measurement, or skipped it because its
#: normalised innovation failed the gate, or because its innovation covariance
#: ``S = H P Hᵀ + R`` is not positive definite (then no Kalman gain exists).
ACCEPTED = "accepted"
INNOVATION = "innovation"
INVALID_COVARIANCE = "invalid_covariance"


def gate_threshold(gate_sd: float, dof: int) -> float:
    """The largest normalised innovation squared an update of ``dof`` values passes.

    A gate of ``gate_sd`` standard deviations is the χ² quantile with ``dof``
    degrees of freedom at the probability that a normal value lies within
    ``gate_sd`` σ of its mean: for one value, exactly ``|y| ≤ gate_sd·√S``; for
    more, the same chance of rejecting a measurement that fits the model
    (5 σ: 5.7e-7, 31.8 for three values). From about 38 σ that chance is below
    the smallest double and there is no gate (``inf``).
    """
    if not gate_sd > 0.0 or isinstance(dof, bool) or not isinstance(dof, int) or dof < 1:
        raise ValueError(f"a gate needs gate_sd > 0 and dof >= 1, got {gate_sd} and {dof}")
    tail = math.erfc(gate_sd / math.sqrt(2.0))
    if tail == 0.0:
        return math.inf
    from scipy.special import chdtri  # noqa: PLC0415 (only filters built with gates need it)

    return float(chdtri(dof, tail))


@dataclass(frozen=True)
class InnovationGates:
    """Gate of each update, in standard deviations (``inf``: none; see :func:`gate_threshold`).

    Attributes
    ----------
    position_sd : GPS position.
    attitude_sd : IMU orientation.
    specific_force_sd : IMU specific force.
    rates_sd : gyro rates.
    """

    position_sd: float = math.inf
    attitude_sd: float = math.inf
    specific_force_sd: float = math.inf
    rates_sd: float = math.inf

    def thresholds(self, dof: int = 3) -> dict[str, float]:
        """``{update: largest NIS it passes}`` for updates of ``dof`` values."""
        return {name: gate_threshold(getattr(self, f"{name}_sd"), dof)
                for name in ("position", "attitude", "specific_force", "rates")}


#: No gate on any update (the filters' default: every measurement is fused).
NO_GATES = InnovationGates()

#: The ``innovation_gate.*`` key of each of :class:`InnovationGates`' fields.
GATE_KEYS = {"position_sd": "gps_sd", "attitude_sd": "orientation_sd",
             "specific_force_sd": "specific_force_sd", "rates_sd": "gyro_sd"}


def innovation_gates(values: Mapping[str, Any]) -> InnovationGates:
    """:class:`InnovationGates` from ``innovation_gate.*``, in standard deviations.

    At least 1 σ (a narrower gate would refuse most good measurements); from
    about 38 σ up a gate lets everything through (:func:`gate_threshold`).

    Raises
    ------
    ParameterError
        Naming the key that is missing, not a number or below 1.
    """
    return InnovationGates(**{field: get_float(values, f"innovation_gate.{key}", minimum=1.0)
                              for field, key in GATE_KEYS.items()})
