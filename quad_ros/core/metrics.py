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

"""Figures of merit of a flight, computed from time series (SPEC §7, ``metrics.json``).

Everything here takes plain arrays sampled at the control rate, so the same
functions serve the no-ROS closed loop and the recorded messages of the graph.
"""

from __future__ import annotations

from typing import Any

import numpy as np

#: The tracking band of the quality targets, m.
TRACKING_BAND_M = 0.15


def tracking_metrics(position_m: np.ndarray, reference_m: np.ndarray) -> dict[str, float]:
    """RMSE, maximum, 95th percentile and share within 0.15 m of ``|p − p_ref|``.

    Parameters
    ----------
    position_m, reference_m : (N, 3) arrays
    """
    error = np.linalg.norm(np.asarray(position_m) - np.asarray(reference_m), axis=1)
    return {
        "tracking_rmse_m": float(np.sqrt(np.mean(error ** 2))),
        "tracking_max_error_m": float(np.max(error)),
        "tracking_p95_m": float(np.percentile(error, 95)),
        "within_0_15m_pct": float(100.0 * np.mean(error <= TRACKING_BAND_M)),
    }


def estimation_metrics(state: np.ndarray, estimate: np.ndarray | None,
                       covariance: np.ndarray | None) -> dict[str, Any]:
    """Position-estimate RMSE and mean NEES of the full state (``None`` without estimator).

    Parameters
    ----------
    state, estimate : (N, 12) arrays
    covariance : (N, 12, 12) array
    """
    if estimate is None:
        return {"estimation_rmse_m": None, "velocity_estimation_rmse_mps": None,
                "estimation_nees_mean": None}
    error = np.asarray(estimate) - np.asarray(state)
    error[:, 8] = (error[:, 8] + np.pi) % (2 * np.pi) - np.pi
    result: dict[str, Any] = {
        "estimation_rmse_m": float(np.sqrt(np.mean(np.sum(error[:, 0:3] ** 2, axis=1)))),
        "velocity_estimation_rmse_mps": float(np.sqrt(np.mean(np.sum(error[:, 3:6] ** 2, axis=1)))),
        "estimation_nees_mean": None,
    }
    if covariance is not None:
        nees = np.einsum("ni,ni->n", error, np.linalg.solve(covariance, error[:, :, None])[:, :, 0])
        result["estimation_nees_mean"] = float(np.mean(nees))
    return result


def landing_metrics(time_s: np.ndarray, state: np.ndarray, target_m: np.ndarray
                    ) -> dict[str, float | None]:
    """Landing error from the target and the vertical speed at the last touchdown.

    The touchdown is the last sample where the vehicle goes from z > 0 to
    z = 0; its speed is that of the sample before contact. ``None`` when the
    vehicle never lands.
    """
    z = state[:, 2]
    on_ground = z <= 1e-9
    result: dict[str, float | None] = {
        "landing_error_m": float(np.linalg.norm(state[-1, 0:3] - np.asarray(target_m))),
        "touchdown_speed_mps": None,
    }
    contacts = np.flatnonzero(on_ground[1:] & ~on_ground[:-1]) + 1
    if contacts.size and on_ground[-1]:
        before = contacts[-1] - 1
        result["touchdown_speed_mps"] = float(np.linalg.norm(state[before, 3:6]))
    return result


def saturation_pct(gamma: np.ndarray, gamma_min: float, gamma_max: float) -> float:
    """Share of rotor commands (all rotors, all samples) at a limit, in %."""
    gamma = np.asarray(gamma)
    at_limit = (gamma <= gamma_min + 1e-12) | (gamma >= gamma_max - 1e-12)
    return float(100.0 * np.mean(at_limit))
