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

"""Figures of merit of a flight, computed from time series (``metrics.json``, docs/interface.md).

Everything here takes plain arrays sampled at the control rate, so the same
functions serve the no-ROS closed loop and the recorded messages of the graph.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.stats import chi2

from quad_ros.core.vehicle.frames import wrap_angle

#: The tracking band of the quality targets, m.
TRACKING_BAND_M = 0.15

#: Degrees of freedom of the full-state NEES (the 12-state vector).
STATE_DOF = 12

#: Confidence of the NEES bands of the quality targets.
NEES_CONFIDENCE = 0.95

#: Euler angles (φ, θ, ψ) of the 12-state vector: their errors are wrapped.
ATTITUDE_INDEX = np.array([6, 7, 8])
#: Pose (p, Θ) and twist (ṗ, ω) entries of the 12-state vector: the two blocks of
#: the covariance a ``nav_msgs/Odometry`` carries, without the cross terms between.
POSE_INDEX = np.array([0, 1, 2, 6, 7, 8])
TWIST_INDEX = np.array([3, 4, 5, 9, 10, 11])
for _index in (ATTITUDE_INDEX, POSE_INDEX, TWIST_INDEX):
    _index.flags.writeable = False

#: Window of the integrated autocorrelation time, in multiples of itself (Sokal's c).
AUTOCORRELATION_WINDOW = 5.0

#: A landing starts when the vehicle was last this high, m: contacts after it
#: belong to the final landing, hops of a resting vehicle included.
LANDING_CLEARANCE_M = 0.1


def nees_band(dof: int, confidence: float = NEES_CONFIDENCE, samples: int = 1
              ) -> tuple[float, float]:
    """Two-sided χ² band of the mean of ``samples`` independent NEES values.

    For a consistent filter each NEES value is χ²-distributed with ``dof``
    degrees of freedom, so the sum of ``samples`` independent ones is χ² with
    ``dof·samples``, and their mean lies in the returned band with probability
    ``confidence``, equal tails.

    Parameters
    ----------
    dof : int
        Degrees of freedom of one NEES value (12 for the full state), ≥ 1.
    confidence : float
        In (0, 1).
    samples : int
        Number of independent values averaged, ≥ 1.

    Returns
    -------
    (low, high) : tuple of float
        ``χ²⁻¹(tail; dof·samples)/samples`` and ``χ²⁻¹(1 − tail; dof·samples)/samples``
        with ``tail = (1 − confidence)/2``: (4.404, 23.337) for 12 dof at 95 %.

    Notes
    -----
    **Which band judges what.** ``samples=1`` is the band of one NEES value:
    a consistent filter puts about ``100·confidence`` % of its samples in it
    (:func:`nees_inside_pct`). It is not a test of a run's time average: the
    samples of one run are correlated (the estimation error keeps its sign for
    seconds while the filter runs at 100 Hz), and a mean of 10⁴ of them can
    hardly leave [4.40, 23.34] even when the covariance is off by a factor of
    two. Nor is ``samples=N`` for the N samples of a run: that assumes them
    independent, and [11.90, 12.10] for 10⁴ samples would reject consistent
    filters. Independent runs (seeds) are independent draws: the mean over M
    runs at one instant (ANEES) goes with ``samples=M`` ([8.10, 16.66] for
    5 runs). One run's time average goes with ``samples`` = its effective
    number of independent samples, N/τ (:func:`effective_sample_count`):
    :func:`nees_consistency`.
    """
    if isinstance(dof, bool) or int(dof) != dof or dof < 1:
        raise ValueError(f"dof must be a whole number >= 1, got {dof!r}")
    if isinstance(samples, bool) or int(samples) != samples or samples < 1:
        raise ValueError(f"samples must be a whole number >= 1, got {samples!r}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence!r}")
    tail = 0.5 * (1.0 - confidence)
    total = int(dof) * int(samples)
    return (float(chi2.ppf(tail, total)) / samples, float(chi2.ppf(1.0 - tail, total)) / samples)


def nees_series(state: np.ndarray, estimate: np.ndarray, covariance: np.ndarray,
                index: np.ndarray | None = None, *, singular_as_nan: bool = False
                ) -> np.ndarray:
    """NEES ``eᵀP⁻¹e`` of every sample, ``e = x̂ − x`` with the Euler-angle errors wrapped.

    The one NEES of the package: metrics.json, the report and the tests use it.

    Parameters
    ----------
    state, estimate : (N, 12) arrays
        True and estimated 12-state vectors; the errors of φ, θ, ψ are wrapped
        to (−π, π] (:func:`quad_ros.core.vehicle.frames.wrap_angle`), so a yaw of π − ε
        against −π + ε is an error of 2ε.
    covariance : (N, 12, 12) array
        Covariance of each estimate.
    index : array of int, optional
        Entries of the state to judge (e.g. :data:`POSE_INDEX`): the error and the
        marginal covariance of those entries, ``len(index)`` degrees of freedom.
        All 12 by default.
    singular_as_nan : bool
        A sample whose covariance is singular has no NEES: NaN for it, instead of
        ``numpy.linalg.LinAlgError`` for the whole series.

    Returns
    -------
    (N,) array
        χ²-distributed with ``len(index)`` degrees of freedom for a consistent filter.
    """
    error = np.asarray(estimate, dtype=float) - np.asarray(state, dtype=float)
    covariance = np.asarray(covariance, dtype=float)
    if error.ndim != 2 or error.shape[1] != 12 or covariance.shape != (len(error), 12, 12):
        raise ValueError(f"need (N, 12) states and (N, 12, 12) covariances, got "
                         f"{error.shape} and {covariance.shape}")
    error[:, ATTITUDE_INDEX] = wrap_angle(error[:, ATTITUDE_INDEX])
    if index is not None:
        index = np.asarray(index)
        error = error[:, index]
        covariance = covariance[:, index[:, None], index[None, :]]
    try:
        solved = np.linalg.solve(covariance, error[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        if not singular_as_nan:
            raise
        # One sample at a time, to find those whose covariance is singular.
        solved = np.full(error.shape, np.nan)
        for i, (sample_covariance, sample_error) in enumerate(zip(covariance, error)):
            with contextlib.suppress(np.linalg.LinAlgError):
                solved[i] = np.linalg.solve(sample_covariance, sample_error)
    return np.einsum("ni,ni->n", error, solved)


def nees_inside_pct(nees: np.ndarray, dof: int = STATE_DOF,
                    confidence: float = NEES_CONFIDENCE) -> float:
    """Share of NEES values inside the one-sample band ``nees_band(dof, confidence)``, in %.

    About ``100·confidence`` for a consistent filter; below it when the
    covariance is too large (values under the band) or too small (over it).
    """
    low, high = nees_band(dof, confidence)
    nees = np.asarray(nees, dtype=float)
    return float(100.0 * np.mean((nees >= low) & (nees <= high)))


def integrated_autocorrelation_time(series: np.ndarray,
                                    window: float = AUTOCORRELATION_WINDOW) -> float:
    """Integrated autocorrelation time ``τ = 1 + 2 Σ_{k≥1} ρ_k`` of a series, in samples.

    The variance of the mean of N correlated samples is ``τ·σ²/N``: the series
    carries as much information as N/τ independent samples. ``ρ_k`` is the
    sample autocorrelation at lag k (by FFT); the sum runs to the first lag M
    with ``M ≥ window·τ(M)`` (Sokal's automatic window), where the noise of the
    far lags would outgrow their contribution. 1 for an uncorrelated series,
    ``(1 + a)/(1 − a)`` for an AR(1) process ``x_k = a·x_{k−1} + w_k``; a
    constant series gives 1.
    """
    x = np.asarray(series, dtype=float)
    if x.ndim != 1 or x.size < 2:
        raise ValueError(f"need a 1-D series of at least 2 samples, got shape {x.shape}")
    n = x.size
    x = x - x.mean()
    spectrum = np.fft.rfft(x, 2 * n)  # zero-padded: a linear, not circular, correlation
    autocovariance = np.fft.irfft(spectrum * np.conj(spectrum), 2 * n)[:n]
    if not autocovariance[0] > 0.0:
        return 1.0
    tau = 2.0 * np.cumsum(autocovariance / autocovariance[0]) - 1.0  # τ(M), M = 0 … n − 1
    reached = np.flatnonzero(np.arange(n) >= window * tau)
    return float(tau[reached[0]] if reached.size else tau[-1])


def effective_sample_count(series: np.ndarray, tau: float | None = None) -> int:
    """Number of independent samples a correlated series is worth: N/τ rounded down, in [1, N].

    ``tau``: the series' :func:`integrated_autocorrelation_time`, when already known.
    """
    n = len(series)
    tau = integrated_autocorrelation_time(series) if tau is None else tau
    return int(min(n, max(1, n // tau)))


@dataclass(frozen=True)
class NeesConsistency:
    """The consistency check of one run's NEES series (:func:`nees_consistency`).

    Attributes
    ----------
    dof : int
        Degrees of freedom of one NEES value.
    samples : int
        Length of the series.
    mean : float
        Time average of the NEES; ``dof`` for a consistent filter.
    autocorrelation_time_samples : float
        :func:`integrated_autocorrelation_time` of the series.
    effective_samples : int
        :func:`effective_sample_count`: independent samples the series is worth.
    mean_band : (float, float)
        ``nees_band(dof, confidence, effective_samples)``: where the time
        average of a consistent filter lies with probability ``confidence``.
    inside_pct, below_pct, above_pct : float
        Shares of the samples inside, under and over the one-sample band
        ``nees_band(dof, confidence)``; about ``100·confidence`` inside for a
        consistent filter.
    verdict : str
        ``consistent`` (mean inside ``mean_band``), ``cautious`` (under it: the
        covariance is larger than the errors) or ``overconfident`` (over it).
    """

    dof: int
    samples: int
    mean: float
    autocorrelation_time_samples: float
    effective_samples: int
    mean_band: tuple[float, float]
    inside_pct: float
    below_pct: float
    above_pct: float
    verdict: str

    @property
    def covariance_ratio(self) -> float:
        """``dof / mean``: about how many times too large the covariance is (1 if consistent)."""
        return self.dof / self.mean if self.mean > 0.0 else float("inf")


def nees_consistency(nees: np.ndarray, dof: int = STATE_DOF,
                     confidence: float = NEES_CONFIDENCE) -> NeesConsistency:
    """Judge one run's NEES series: its time average against the band of its effective samples.

    The criterion: the time average lies in ``nees_band(dof, confidence,
    samples=N/τ)``, τ the series' integrated autocorrelation time; the band of
    a mean of ``N/τ`` independent χ²(dof) values, which has the variance
    ``2·dof·τ/N`` of the correlated time average. The share of samples inside
    the one-sample band comes with it (about ``100·confidence`` % for a
    consistent filter). See :func:`nees_band` for why neither the one-sample
    band nor the band of all N samples judges a time average.
    """
    nees = np.asarray(nees, dtype=float)
    low, high = nees_band(dof, confidence)
    tau = integrated_autocorrelation_time(nees)
    effective = effective_sample_count(nees, tau)
    band = nees_band(dof, confidence, samples=effective)
    mean = float(nees.mean())
    verdict = "cautious" if mean < band[0] else "overconfident" if mean > band[1] else "consistent"
    return NeesConsistency(
        dof=int(dof), samples=int(nees.size), mean=mean, autocorrelation_time_samples=tau,
        effective_samples=effective, mean_band=band,
        inside_pct=float(100.0 * np.mean((nees >= low) & (nees <= high))),
        below_pct=float(100.0 * np.mean(nees < low)),
        above_pct=float(100.0 * np.mean(nees > high)), verdict=verdict)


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
    """Position and velocity estimate RMSE, and the full-state NEES (``None`` without estimator).

    ``estimation_nees_mean`` is the time average of the 12-dof NEES, 12 for a
    consistent filter (:func:`nees_consistency` judges it against the band of
    its effective samples). ``nees_inside_pct`` is the share of samples inside
    the one-sample band ``nees_band(12)`` = [4.404, 23.337], about 95 % for a
    consistent filter.

    Parameters
    ----------
    state, estimate : (N, 12) arrays
    covariance : (N, 12, 12) array
    """
    if estimate is None:
        return {"estimation_rmse_m": None, "velocity_estimation_rmse_mps": None,
                "estimation_nees_mean": None, "nees_inside_pct": None}
    error = np.asarray(estimate) - np.asarray(state)  # position and velocity: nothing to wrap
    result: dict[str, Any] = {
        "estimation_rmse_m": float(np.sqrt(np.mean(np.sum(error[:, 0:3] ** 2, axis=1)))),
        "velocity_estimation_rmse_mps": float(np.sqrt(np.mean(np.sum(error[:, 3:6] ** 2, axis=1)))),
        "estimation_nees_mean": None,
        "nees_inside_pct": None,
    }
    if covariance is not None:
        nees = nees_series(state, estimate, covariance)
        result["estimation_nees_mean"] = float(np.mean(nees))
        result["nees_inside_pct"] = nees_inside_pct(nees, STATE_DOF)
    return result


def landing_metrics(time_s: np.ndarray, state: np.ndarray, target_m: np.ndarray,
                    contacts: np.ndarray | None = None) -> dict[str, float | None]:
    """Landing error from the target, and the touchdown: the impact of the final landing.

    The touchdown is the first contact with the ground after the vehicle was last
    higher than :data:`LANDING_CLEARANCE_M` (0.1 m): the final descent's impact,
    not a contact at take-off (a mission starts on the ground) nor anything after
    it. ``contacts`` (N, 4), the plant's contacts at physics resolution: row ``i``
    the first after sample ``i − 1`` and by sample ``i``, as (time s, world
    velocity m/s), NaN where there was none. Without them the contact is found in
    the samples: the first sample at z = 0 after one above it, at the speed of the
    sample before (up to a control period before the impact: a free fall from 5 m
    meets the ground at 7.81 m/s, its last 100 Hz sample shows 7.78).

    - ``touchdown_speed_mps``, ``touchdown_time_s``: its speed and instant; ``None``
      when the vehicle does not end on the ground, or never flew above the clearance.
    - ``first_touchdown_speed_mps``: its speed, whether or not the vehicle ends on
      the ground.
    """
    z = state[:, 2]
    on_ground = z <= 1e-9
    result: dict[str, float | None] = {
        "landing_error_m": float(np.linalg.norm(state[-1, 0:3] - np.asarray(target_m))),
        "touchdown_speed_mps": None,
        "touchdown_time_s": None,
        "first_touchdown_speed_mps": None,
    }
    if contacts is not None:
        contacts = np.asarray(contacts, dtype=float)
        found = np.flatnonzero(np.isfinite(contacts[:, 0]))
        times, velocities = contacts[found, 0], contacts[found, 1:4]
    else:
        found = np.flatnonzero(on_ground[1:] & ~on_ground[:-1]) + 1
        times, velocities = np.asarray(time_s)[found], state[found - 1, 3:6]
    high = np.flatnonzero(z > LANDING_CLEARANCE_M)
    if not high.size:
        return result
    after = np.flatnonzero(found > high[-1])
    if after.size:
        speed = float(np.linalg.norm(velocities[after[0]]))
        result["first_touchdown_speed_mps"] = speed
        if on_ground[-1]:
            result["touchdown_speed_mps"] = speed
            result["touchdown_time_s"] = float(times[after[0]])
    return result


def saturation_pct(gamma: np.ndarray, gamma_min: float, gamma_max: float,
                   height_m: np.ndarray | None = None) -> float:
    """Share of rotor commands (all rotors, all samples) at a limit, in %.

    With the vehicle's height ``height_m`` (N,), the ticks whose rotors all idle
    (at ``γ_min``) while it rests on the ground (z = 0) are left out: a landed
    vehicle's idle rotors are not saturated ones. 0 when no tick is left.
    """
    gamma = np.asarray(gamma)
    at_min = gamma <= gamma_min + 1e-12
    at_limit = at_min | (gamma >= gamma_max - 1e-12)
    if height_m is not None:
        flying = ~(np.all(at_min, axis=1) & (np.asarray(height_m) <= 1e-9))
        at_limit = at_limit[flying]
    return float(100.0 * np.mean(at_limit)) if at_limit.size else 0.0
