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
    # scipy.special takes a tenth of a second: the sensor nodes import this module for
    # its names and never compute a quantile.
    from scipy.special import chdtri  # noqa: PLC0415 (see above)

    return float(chdtri(dof, tail))


#: Where each update's gate is, in standard deviations: ``innovation_gate.<key>``.
GATE_PREFIX = "innovation_gate."


def gate_from_params(values: Mapping[str, Any], key: str, dof: int) -> float:
    """The largest NIS an update of ``dof`` values passes, from its gate
    ``innovation_gate.<key>`` in standard deviations (:func:`gate_threshold`).

    At least 1 σ (a narrower gate would refuse most good measurements); from
    about 38 σ up a gate lets everything through.

    Raises
    ------
    ParameterError
        Naming the key that is missing, not a number or below 1.
    """
    return gate_threshold(get_float(values, GATE_PREFIX + key, minimum=1.0), dof)
