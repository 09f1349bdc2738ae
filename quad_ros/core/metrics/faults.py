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

"""How the estimate fares through a sensor fault and after it (``metrics.json``: ``faults``).

For each fault window of a run (:mod:`quad_ros.core.sensors.faults`): the largest
position error in the window and in the seconds after it, whether the
filter's 3σ band (per axis, from the covariance diagonal) holds the true
position at every sample, how the position σ grew, and how long after the
window the error takes to be back under a band and stay there. Plain arrays
in, as :mod:`quad_ros.core.metrics`, so the no-ROS loop and the recorded
messages of the graph get the same figures.
"""

from __future__ import annotations

from typing import Any, Mapping

import numpy as np

from quad_ros.core import sensors
from quad_ros.core.sensors.faults import Window, faults_from_params
from quad_ros.core.params.files import node_parameters

#: Seconds after a window over which recovery is judged, s.
RECOVERY_WINDOW_S = 5.0
#: Position error the estimate must be back under after a fault, m.
RECOVERY_BAND_M = 0.2
#: Width of the band, in standard deviations per axis, that must hold the truth.
SIGMA_BOUND = 3.0


def _stamps_ns(time_s: np.ndarray) -> np.ndarray:
    # Whole nanoseconds, as the windows match samples (Window.contains_ns).
    return np.round(np.asarray(time_s, dtype=float) * 1e9).astype(np.int64)


def window_metrics(time_s: np.ndarray, state: np.ndarray, estimate: np.ndarray,
                   covariance: np.ndarray, window: Window, *,
                   after_s: float = RECOVERY_WINDOW_S, band_m: float = RECOVERY_BAND_M,
                   sigmas: float = SIGMA_BOUND) -> dict[str, Any]:
    """The estimate's position over ``window`` and the ``after_s`` seconds after it.

    Parameters
    ----------
    time_s : (N,) sim time of each sample, s.
    state, estimate : (N, 12) true and estimated states.
    covariance : (N, 12, 12) the estimate's covariance.
    window : the fault's window ``[start, end)``.

    Returns
    -------
    dict
        ``window_s`` [start, end]; ``samples`` in the window;
        ``max_error_m`` (largest ``|p̂ − p|`` in the window) and
        ``max_error_after_m`` (in ``[end, end + after_s)``);
        ``max_sigma_ratio`` (largest ``|p̂_i − p_i|/σ_i`` over the axes and the
        samples of the window) and ``inside_3sigma`` (it is ≤ ``sigmas``), the
        same after the window in ``max_sigma_ratio_after`` and
        ``inside_3sigma_after``; ``sigma_start_m`` and ``sigma_end_m``, the
        largest per-axis position σ at the window's first and last sample;
        ``recovery_s``, the time from ``end`` to the sample from which the error
        stays under ``band_m`` through ``end + after_s`` (0 when it never left
        it), ``None`` when it is not back under by then. Figures of samples the
        run did not reach are ``None``.
    """
    stamps = _stamps_ns(time_s)
    start_ns, end_ns = round(window.start_s * 1e9), round(window.end_s * 1e9)
    after_ns = end_ns + round(after_s * 1e9)
    during = (stamps >= start_ns) & (stamps < end_ns)
    after = (stamps >= end_ns) & (stamps < after_ns)
    error = np.asarray(estimate, dtype=float)[:, 0:3] - np.asarray(state, dtype=float)[:, 0:3]
    distance = np.linalg.norm(error, axis=1)
    variance = np.diagonal(np.asarray(covariance, dtype=float), axis1=1, axis2=2)[:, 0:3]
    sigma = np.sqrt(np.maximum(variance, 0.0))
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.max(np.abs(error) / sigma, axis=1)
    ratio = np.where(np.isnan(ratio), np.inf, ratio)  # a NaN estimate holds nothing

    def largest(values: np.ndarray, mask: np.ndarray) -> float | None:
        return float(np.max(values[mask])) if mask.any() else None

    result: dict[str, Any] = {
        "window_s": [window.start_s, window.end_s],
        "samples": int(np.count_nonzero(during)),
        "max_error_m": largest(distance, during),
        "max_error_after_m": largest(distance, after),
        "max_sigma_ratio": largest(ratio, during),
        "inside_3sigma": None,
        "max_sigma_ratio_after": largest(ratio, after),
        "inside_3sigma_after": None,
        "sigma_start_m": None,
        "sigma_end_m": None,
        "recovery_s": None,
    }
    if result["max_sigma_ratio"] is not None:
        result["inside_3sigma"] = result["max_sigma_ratio"] <= sigmas
        inside = np.flatnonzero(during)
        result["sigma_start_m"] = float(np.max(sigma[inside[0]]))
        result["sigma_end_m"] = float(np.max(sigma[inside[-1]]))
    if result["max_sigma_ratio_after"] is not None:
        result["inside_3sigma_after"] = result["max_sigma_ratio_after"] <= sigmas
        indices = np.flatnonzero(after)
        outside = np.flatnonzero(~(distance[indices] < band_m))
        if outside.size == 0:
            result["recovery_s"] = 0.0
        elif outside[-1] + 1 < indices.size:
            back = indices[outside[-1] + 1]
            result["recovery_s"] = float((stamps[back] - end_ns) * 1e-9)
    return result


def fault_spans(sections: Mapping[str, Mapping[str, Any]]) -> list[tuple[float, float]]:
    """The sim-time spans :func:`fault_figures` reads: each fault window with the
    :data:`RECOVERY_WINDOW_S` after it, ``[start, end)`` in s."""
    return [(window.start_s, window.end_s + RECOVERY_WINDOW_S)
            for sensor in sensors.NAMES
            for window in faults_from_params(sensor, node_parameters(sections, sensor))
            .windows.values()]


def fault_figures(sections: Mapping[str, Mapping[str, Any]], result: Any) -> dict[str, Any]:
    """``{"faults": {sensor: {kind: window_metrics}}}`` for the faults of a run's
    parameters, or ``{}`` when it has none.

    ``result`` holds ``time_s``, ``state``, ``estimate`` and ``covariance`` of
    every tick in :func:`fault_spans` at least: a
    :class:`quad_ros.core.closed_loop.SimulationResult` of the core loop, or the
    ``kept`` columns of a run read from its bag. Without an estimate each entry
    holds the window only.
    """
    figures: dict[str, Any] = {}
    for sensor in sensors.NAMES:
        faults = faults_from_params(sensor, node_parameters(sections, sensor))
        for kind, window in faults.windows.items():
            if result is not None and result.estimate is not None and len(result.time_s):
                entry = window_metrics(result.time_s, result.state, result.estimate,
                                       result.covariance, window)
            else:
                entry = {"window_s": [window.start_s, window.end_s]}
            figures.setdefault(sensor, {})[kind] = entry
    return {"faults": figures} if figures else {}
