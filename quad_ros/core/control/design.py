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

"""Discrete control design on the hover model (Q3): ZOH, reachability, LQR, pole placement.

The functions take and return plain numpy arrays, in the manner of
python-control; :func:`design_from_params` does the whole design from the
``controller`` section of a parameter file and validates it.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np
import scipy.linalg

from quad_ros.core.vehicle.linearize import hover_jacobians, hover_trim
from quad_ros.core.vehicle.model import INPUT_SIZE, STATE_SIZE
from quad_ros.core.params.getters import ParameterError, get_str, get_vector
from quad_ros.core.vehicle.params import VehicleParams

#: Design methods accepted by the ``method`` parameter.
METHODS = ("lqr", "place")


class UnreachableSystemError(ParameterError):
    """The discretised model is not reachable, so no feedback gain can place all its poles."""


def discretize(A: Any, B: Any, dt_s: float) -> tuple[np.ndarray, np.ndarray]:
    """Zero-order-hold discretisation of ``ẋ = A x + B u``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        Continuous state matrix, 1/s.
    B : array_like, shape (n, m)
        Continuous input matrix.
    dt_s : float
        Sampling period, s (> 0).

    Returns
    -------
    Ad : ndarray, shape (n, n)
        ``exp(A·dt)``.
    Bd : ndarray, shape (n, m)
        ``∫₀^dt exp(A·s) ds · B``.
    """
    A = np.atleast_2d(np.asarray(A, dtype=float))
    B = np.atleast_2d(np.asarray(B, dtype=float))
    if not np.isfinite(dt_s) or dt_s <= 0.0:
        raise ValueError(f"sampling period dt_s = {dt_s} must be a finite number > 0")
    n, m = B.shape
    # exp([[A, B], [0, 0]]·dt) = [[Ad, Bd], [0, I]] (what control.c2d(..., "zoh") computes).
    augmented = np.zeros((n + m, n + m))
    augmented[:n, :n], augmented[:n, n:] = A, B
    exponential = scipy.linalg.expm(dt_s * augmented)[:n, :]
    return exponential[:, :n], exponential[:, n:]


def reachability_matrix(Ad: Any, Bd: Any) -> np.ndarray:
    """``W_r = [Bd, Ad·Bd, …, Ad^(n−1)·Bd]``, shape (n, n·m)."""
    Ad = np.atleast_2d(np.asarray(Ad, dtype=float))
    Bd = np.asarray(Bd, dtype=float).reshape(Ad.shape[0], -1)
    n, m = Bd.shape
    wr = np.zeros((n, n * m))
    wr[:, :m] = Bd
    for k in range(1, n):
        wr[:, k * m:(k + 1) * m] = Ad @ wr[:, (k - 1) * m:k * m]
    return wr


def reachability_rank(Ad: Any, Bd: Any) -> int:
    """Numerical rank of the reachability matrix; ``n`` means reachable.

    The rows of ``W_r`` differ in scale by powers of ``dt`` (the chain
    ``u → ω → Θ → v → p`` has four integrators), so each row (one state) is
    scaled to unit norm before the SVD rank test. The rank does not change, and
    the condition number falls from about 1e9 to 1e2 at ``dt = 1 ms``, far from
    where rounding could hide a direction.
    """
    wr = reachability_matrix(Ad, Bd)
    norms = np.linalg.norm(wr, axis=1, keepdims=True)
    norms[norms == 0.0] = 1.0
    return int(np.linalg.matrix_rank(wr / norms))


def check_reachable(Ad: Any, Bd: Any) -> int:
    """Rank of the reachability matrix; raise :class:`UnreachableSystemError` below ``n``."""
    n = np.asarray(Ad).shape[0]
    rank = reachability_rank(Ad, Bd)
    if rank < n:
        raise UnreachableSystemError(
            f"the discretised model is not reachable: reachability matrix rank {rank} < {n}")
    return rank


def _weight(values: Any, size: int, name: str) -> np.ndarray:
    """A weight given as a full (size, size) matrix or as its diagonal (size,)."""
    array = np.asarray(values, dtype=float)
    if array.ndim == 1:
        array = np.diag(array)
    if array.shape != (size, size):
        raise ValueError(f"{name} must have shape ({size}, {size}) or ({size},), got {array.shape}")
    return array


def lqr_gain(Ad: Any, Bd: Any, Q: Any, R: Any) -> np.ndarray:
    """Discrete LQR gain, as :func:`control.dlqr` computes it.

    Minimises ``Σ x[k]ᵀ Q x[k] + u[k]ᵀ R u[k]`` for ``x[k+1] = Ad x[k] + Bd u[k]``
    under ``u = −K x``.

    Parameters
    ----------
    Ad : array_like, shape (n, n)
    Bd : array_like, shape (n, m)
    Q : array_like, shape (n, n) or (n,)
        State weight (positive semi-definite), or its diagonal.
    R : array_like, shape (m, m) or (m,)
        Input weight (positive definite), or its diagonal.

    Returns
    -------
    K : ndarray, shape (m, n)
    """
    Ad = np.asarray(Ad, dtype=float)
    Bd = np.asarray(Bd, dtype=float)
    n, m = Bd.shape
    Q, R = _weight(Q, n, "Q"), _weight(R, m, "R")
    # The stabilising solution X of the discrete Riccati equation, then
    # K = (Bdᵀ X Bd + R)⁻¹ Bdᵀ X Ad: python-control's dlqr without slycot, here
    # so that a node needs no python-control (and its seconds of imports).
    X = scipy.linalg.solve_discrete_are(Ad, Bd, Q, R, s=np.zeros((n, m)))
    return np.linalg.solve(Bd.T @ X @ Bd + R, Bd.T @ X @ Ad)


def place_gain(Ad: Any, Bd: Any, poles: Sequence[complex]) -> np.ndarray:
    """Gain that puts the eigenvalues of ``Ad − Bd K`` at ``poles``, by :func:`control.place`.

    Parameters
    ----------
    Ad : array_like, shape (n, n)
    Bd : array_like, shape (n, m)
    poles : sequence of n complex
        Discrete (z-plane) poles; complex ones in conjugate pairs, none repeated
        more than ``rank(Bd)`` times.

    Returns
    -------
    K : ndarray, shape (m, n)

    Raises
    ------
    ValueError
        The poles cannot be placed, or the achieved eigenvalues miss them by
        more than ``1e-6`` (relative).

    Notes
    -----
    :func:`control.place` runs the Tits–Yang method, which after placing the
    poles keeps iterating to make them robust and warns when that refinement
    does not converge (it does not for the default poles at 10 ms). The warning
    says nothing about the poles themselves, so it is silenced here and the
    eigenvalues of ``Ad − Bd K`` are checked instead.
    """
    Ad = np.asarray(Ad, dtype=float)
    Bd = np.asarray(Bd, dtype=float)
    wanted = np.asarray(poles, dtype=complex)
    import control  # noqa: PLC0415  (seconds to import: only pole placement needs it)

    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message="Convergence was not reached")
        try:
            K = np.asarray(control.place(Ad, Bd, wanted), dtype=float)
        except control.ControlArgument as error:  # poles python-control cannot place
            raise ValueError(str(error)) from error
    miss = _spectrum_distance(closed_loop_eigenvalues(Ad, Bd, K), wanted)
    if not miss <= 1e-6:
        raise ValueError(f"the placed eigenvalues miss the requested poles by up to {miss:.3g}: "
                         "the gain is too ill-conditioned at this sampling period")
    return K


def _spectrum_distance(a: np.ndarray, b: np.ndarray) -> float:
    """Largest relative gap between eigenvalue sets, each ``a`` paired with its nearest ``b``."""
    remaining = list(b)
    worst = 0.0
    for value in a:
        distances = [abs(value - other) / max(1.0, abs(other)) for other in remaining]
        index = int(np.argmin(distances))
        worst = max(worst, distances[index])
        remaining.pop(index)
    return worst


def closed_loop_eigenvalues(Ad: Any, Bd: Any, K: Any) -> np.ndarray:
    """Eigenvalues of ``Ad − Bd K``, shape (n,), complex; stable when all ``|z| < 1``."""
    return np.linalg.eigvals(np.asarray(Ad, dtype=float)
                             - np.asarray(Bd, dtype=float) @ np.asarray(K, dtype=float))


@dataclass(frozen=True)
class ControllerDesign:
    """A feedback design on the ZOH hover model.

    Attributes
    ----------
    method : str
        ``"lqr"`` or ``"place"``.
    dt_s : float
        Control period, s.
    x0 : ndarray, shape (12,)
        Hover trim state (origin, zero yaw) the model is linearised at.
    u0 : ndarray, shape (4,)
        Hover input, γ_i = mg/(4k).
    A, B : ndarray, shapes (12, 12), (12, 4)
        Continuous Jacobians at hover.
    Ad, Bd : ndarray, shapes (12, 12), (12, 4)
        ZOH discretisation at ``dt_s``.
    K : ndarray, shape (4, 12)
        Gain of ``γ = u0 − K (x − r)``.
    eigenvalues : ndarray, shape (12,)
        Eigenvalues of ``Ad − Bd K``.
    rank : int
        Rank of the reachability matrix ``[Bd, Ad Bd, …, Ad¹¹ Bd]`` (12: reachable).
    """

    method: str
    dt_s: float
    x0: np.ndarray
    u0: np.ndarray
    A: np.ndarray
    B: np.ndarray
    Ad: np.ndarray
    Bd: np.ndarray
    K: np.ndarray
    eigenvalues: np.ndarray
    rank: int

    @property
    def spectral_radius(self) -> float:
        """Largest ``|z|`` of the closed-loop eigenvalues."""
        return float(np.max(np.abs(self.eigenvalues)))

    def summary(self) -> str:
        """One line for a start-up log: method, period, reachability, spectral radius."""
        return (f"{self.method} gain at dt {self.dt_s:g} s: reachability rank "
                f"{self.rank}/{STATE_SIZE}, closed-loop spectral radius "
                f"{self.spectral_radius:.4f}")


def design_from_params(vehicle: VehicleParams, controller_values: Mapping[str, Any],
                       dt_s: float) -> ControllerDesign:
    """Design the feedback gain from the ``controller`` parameters.

    Parameters
    ----------
    vehicle : VehicleParams
    controller_values : mapping
        Flat parameters of the controller node. Read: ``method`` (``lqr`` or
        ``place``); for ``lqr``, ``q_diag`` (12 weights ≥ 0) and ``r_diag``
        (4 weights > 0); for ``place``, ``poles`` (12 real z-plane poles with
        ``|z| < 1``, none repeated more than 4 times).
    dt_s : float
        Control period, s (> 0).

    Returns
    -------
    ControllerDesign

    Raises
    ------
    ParameterError
        A value is missing, of the wrong length or out of range, or the design
        fails or is not stable; the message names the key.
    UnreachableSystemError
        The discretised hover model is not reachable (a :class:`ParameterError`).
    """
    if isinstance(dt_s, bool) or not isinstance(dt_s, (int, float)) or not np.isfinite(dt_s) \
            or dt_s <= 0.0:
        raise ParameterError(f"control period {dt_s!r} s must be a finite number > 0 "
                             "(check 'control_rate_hz')")
    method = get_str(controller_values, "method", choices=METHODS)
    x0, u0 = hover_trim(vehicle)
    A, B = hover_jacobians(vehicle)
    Ad, Bd = discretize(A, B, float(dt_s))
    rank = check_reachable(Ad, Bd)

    if method == "lqr":
        q_diag = get_vector(controller_values, "q_diag", STATE_SIZE, minimum=0.0)
        r_diag = get_vector(controller_values, "r_diag", INPUT_SIZE, minimum=0.0,
                            exclusive_minimum=True)
        try:
            K = lqr_gain(Ad, Bd, q_diag, r_diag)
        except (ValueError, np.linalg.LinAlgError) as error:
            raise ParameterError(f"parameter 'q_diag': LQR design failed ({error})") from None
        key = "q_diag"
    else:
        poles = get_vector(controller_values, "poles", STATE_SIZE)
        for index, pole in enumerate(poles):
            if not abs(pole) < 1.0:
                raise ParameterError(f"parameter 'poles[{index}]' = {pole} must lie inside "
                                     "the unit circle (|z| < 1)")
        rank_b = np.linalg.matrix_rank(Bd)
        for pole in set(poles):
            if poles.count(pole) > rank_b:
                raise ParameterError(
                    f"parameter 'poles': {pole} is repeated {poles.count(pole)} times, "
                    f"at most {rank_b} (the number of inputs) are placeable")
        try:
            K = place_gain(Ad, Bd, poles)
        except (ValueError, np.linalg.LinAlgError) as error:
            raise ParameterError(f"parameter 'poles': pole placement failed ({error})") from None
        key = "poles"

    eigenvalues = closed_loop_eigenvalues(Ad, Bd, K)
    if not np.all(np.isfinite(K)) or not np.max(np.abs(eigenvalues)) < 1.0:
        raise ParameterError(f"parameter '{key}': the closed loop is not stable "
                             f"(spectral radius {np.max(np.abs(eigenvalues)):.6g})")
    arrays = (x0, u0, A, B, Ad, Bd, K, eigenvalues)
    for array in arrays:
        array.flags.writeable = False
    return ControllerDesign(method=method, dt_s=float(dt_s), x0=x0, u0=u0, A=A, B=B, Ad=Ad, Bd=Bd,
                            K=K, eigenvalues=eigenvalues, rank=rank)
