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

"""Process noise and the prior: white-noise densities per state group, Van Loan's integral."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np
from scipy.linalg import expm

from quad_ros.core.vehicle.model import STATE_SIZE
from quad_ros.core.params.getters import get_float


#: State groups, in the order of the state vector, with their ``process_sigma.*``
#: keys (white-noise densities, unit/√s) and ``initial_sigma.*`` keys (unit).
PROCESS_SIGMA_KEYS = ("position_mps", "velocity_mps2", "attitude_radps", "rate_radps2")
INITIAL_SIGMA_KEYS = ("position_m", "velocity_mps", "attitude_rad", "rate_radps")


def discrete_process_noise(A: Any, noise_density: Any,
                           dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """ZOH transition and discrete process noise of ``ẋ = A x + w``, Van Loan's method.

    ``w`` is white noise of spectral density ``Q_c``; over one period the noise
    it adds has covariance ``Q = ∫₀^dt e^{Aτ} Q_c e^{Aᵀτ} dτ``. Van Loan (1978):
    the exponential of ``[[−A, Q_c], [0, Aᵀ]]·dt`` holds ``e^{Aᵀdt}`` in its
    lower right block and ``e^{−A dt} Q`` in its upper right one.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Continuous state matrix, 1/s.
    noise_density : array_like, shape (n, n)
        ``Q_c`` (``G Q_c Gᵀ`` when the noise enters through ``G``), unit²/s.
    dt_s : float
        Period, s.

    Returns
    -------
    Ad : ndarray, shape (n, n)
        ``e^{A·dt}``.
    Q : ndarray, shape (n, n)
        Symmetric, positive semi-definite.
    """
    A = np.asarray(A, dtype=float)
    Qc = np.asarray(noise_density, dtype=float)
    n = A.shape[0]
    block = np.zeros((2 * n, 2 * n))
    block[:n, :n] = -A
    block[:n, n:] = Qc
    block[n:, n:] = A.T
    exponential = expm(block * dt_s)
    Ad = exponential[n:, n:].T
    Q = Ad @ exponential[:n, n:]
    return Ad, 0.5 * (Q + Q.T)


def _group_diagonal(values: Mapping[str, Any], prefix: str, keys: Sequence[str],
                    strictly_positive: bool) -> np.ndarray:
    """Diagonal of 12 squared σ, three per state group, from ``prefix + key`` parameters."""
    diagonal = np.empty(STATE_SIZE)
    for group, key in enumerate(keys):
        sigma = get_float(values, prefix + key, minimum=0.0, exclusive_minimum=strictly_positive)
        diagonal[3 * group:3 * group + 3] = sigma * sigma
    return diagonal


def process_noise_density(values: Mapping[str, Any]) -> np.ndarray:
    """``Q_c`` (12, 12) from ``process_sigma.*``: diagonal, σ² per state group.

    Each σ is the density of white noise on that group's derivative, the
    standard deviation of the random walk it drives after one second:
    ``position_mps`` (unmodelled velocity, m/s/√Hz), ``velocity_mps2``
    (unmodelled acceleration, m/s²/√Hz: wind, linearisation),
    ``attitude_radps`` (rad/s/√Hz) and ``rate_radps2`` (rad/s²/√Hz). Zero is allowed.

    Raises
    ------
    ParameterError
        Naming the key that is missing, not a number or negative.
    """
    return np.diag(_group_diagonal(values, "process_sigma.", PROCESS_SIGMA_KEYS, False))


def initial_covariance(values: Mapping[str, Any]) -> np.ndarray:
    """``P0`` (12, 12) from ``initial_sigma.*``: diagonal, σ² per state group (σ > 0).

    Raises
    ------
    ParameterError
        Naming the key that is missing, not a number or not positive.
    """
    return np.diag(_group_diagonal(values, "initial_sigma.", INITIAL_SIGMA_KEYS, True))
