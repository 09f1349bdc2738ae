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

"""State estimation (Q4): a Kalman filter on the hover model, and an EKF on the nonlinear one.

Both estimate the full 12-state ``x`` of :mod:`quad_ros.core.model` in absolute
coordinates from partial, noisy measurements. The measurement model is the
seed's 9×12 ``C`` (:data:`MEASUREMENT_MATRIX`): position (GPS), Euler angles
(IMU orientation) and body rates (gyro); velocity is never measured. The
sensors run at different rates, so each has its own update on its rows of
``C``; all three in one step give the same result as one update with the
stacked ``C``. The state update is ``x̂ ← x̂⁻ + L(y − C x̂⁻)`` with one matrix
``C`` in the gain as well (the seed's mix of ``H`` and ``C`` is SPEC §2 item 4).

The IMU's specific force is an optional fourth measurement. With linear drag,
``f = Rᵀ(p̈ + g ẑ) = [0, 0, kΣγ/m] − (k_d/m)·Rᵀṗ + Rᵀ F_wind/m``: gravity and
the thrust tilt cancel, and what is left is the drag, a direct reading of the
velocity (``σ_f·m/k_d`` ≈ 0.075 m/s per sample with the defaults).

Measurement covariances are arguments of each update, because in the running
system they arrive with every message.

Ground contact (``ground_height_m``). The plant holds a vehicle at rest on the
ground (SPEC §2: height, velocity, roll, pitch and rates at zero) while its
thrust cannot lift it, and there its accelerometer reads the ground's support,
``f = Rᵀ g ẑ``, not the thrust and drag of flight. The filter knows it is
there (:attr:`on_ground`) from the start when the prior is on the ground, and
from a period whose rotors all idle at ``γ_min`` while the estimate is at most
``ground_height_m`` high, until a period whose thrust exceeds the weight (the
plant's own rule for lifting off). On the ground the prediction holds those
states at zero, with one period's process noise as their covariance, and the
specific force is that of a vehicle at rest (:func:`resting_specific_force`).

Each update can be gated on its innovation, as flight estimators gate each
fusion: when the normalised innovation squared ``yᵀS⁻¹y`` exceeds the χ²
quantile of the measurement's dimension (:func:`gate_threshold`, from a gate
in standard deviations, :class:`InnovationGates`), or ``S`` is not positive
definite, the update is skipped and the state and covariance stay as they
were: the filter predicts through it, its covariance growing. Each update
returns :data:`ACCEPTED` or the reason it was skipped. The values themselves
(finite, of the right length, a covariance that is one) are the caller's to
check: :mod:`quad_ros.core.fusion` does, for every sensor message.

The filter equations are filterpy's ``KalmanFilter`` (``predict``, and ``update``
with the Joseph form), written out here on plain arrays without its per-call
bookkeeping: at 100 Hz with three or four updates per period that bookkeeping
was most of the estimator's time. Each sensor's rows of ``C`` select state
entries, so ``P Cᵀ`` and ``C P Cᵀ`` are slices of ``P``. The tests keep filterpy
as the independent reference.
"""

from __future__ import annotations

import math
import operator
from dataclasses import dataclass
from typing import Any, Callable, Mapping, Sequence

import numpy as np
from scipy.linalg import expm

from quad_ros.core.frames import rotation_matrix, world_to_body, wrap_angle
from quad_ros.core.model import INPUT_SIZE, STATE_SIZE, clamp_inputs, derivative, nonlinear_rk4
from quad_ros.core.params import ParameterError, VehicleParams, get_bool, get_float, get_str

#: Values of the ``filter`` parameter.
FILTER_CHOICES = ("kf", "ekf")

#: State groups, in the order of the state vector, with their ``process_sigma.*``
#: keys (white-noise densities, unit/√s) and ``initial_sigma.*`` keys (unit).
PROCESS_SIGMA_KEYS = ("position_mps", "velocity_mps2", "attitude_radps", "rate_radps2")
INITIAL_SIGMA_KEYS = ("position_m", "velocity_mps", "attitude_rad", "rate_radps")

#: The air the nonlinear filters assume: still, so the model keeps the quadratic
#: drag of moving through it (``½ρC_D A|ṗ|ṗ``) but knows no wind.
STILL_AIR = (0.0, 0.0, 0.0)

POSITION = slice(0, 3)
VELOCITY = slice(3, 6)
ATTITUDE = slice(6, 9)
RATES = slice(9, 12)

#: What an update did: fused the measurement, or skipped it because its
#: normalised innovation failed the gate, or because its innovation covariance
#: ``S = H P Hᵀ + R`` is not positive definite (then no Kalman gain exists).
ACCEPTED = "accepted"
INNOVATION = "innovation"
INVALID_COVARIANCE = "invalid_covariance"


def _rows(block: slice) -> np.ndarray:
    rows = np.eye(STATE_SIZE)[block].copy()
    rows.flags.writeable = False
    return rows


#: Rows of ``C`` for each sensor, shape (3, 12) each.
POSITION_ROWS = _rows(POSITION)
ATTITUDE_ROWS = _rows(ATTITUDE)
RATE_ROWS = _rows(RATES)

#: The seed's measurement matrix, shape (9, 12): ``y = [p, Θ, ω] = C x``.
MEASUREMENT_MATRIX = np.vstack([POSITION_ROWS, ATTITUDE_ROWS, RATE_ROWS])
MEASUREMENT_MATRIX.flags.writeable = False


def _inverse(S: np.ndarray) -> np.ndarray | None:
    """``S⁻¹`` of an innovation covariance (m, m), or ``None`` when ``S`` is not
    positive definite (or not finite): then no update can use it.

    3×3, the size of every sensor's update, by cofactors on floats: half the
    time of ``numpy.linalg.inv``, and as accurate for a well-conditioned
    positive definite ``S``; its leading minors tell whether it is one
    (Sylvester). Other sizes go through a Cholesky factorisation for the test,
    then ``numpy.linalg.inv``.
    """
    if S.shape == (3, 3):
        (a, b, c), (d, e, f), (g, h, i) = S.tolist()
        c00, c01, c02 = e * i - f * h, f * g - d * i, d * h - e * g
        det = a * c00 + b * c01 + c * c02
        if not (a > 0.0 and a * e - b * d > 0.0 and det > 0.0 and math.isfinite(det)):
            return None
        return np.array([[c00, c * h - b * i, b * f - c * e],
                         [c01, a * i - c * g, c * d - a * f],
                         [c02, b * g - a * h, a * e - b * d]]) / det
    try:
        np.linalg.cholesky(S)
        return np.linalg.inv(S)
    except np.linalg.LinAlgError:
        return None


# --- innovation gates --------------------------------------------------------------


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


# --- process noise -----------------------------------------------------------------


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


# --- specific force ------------------------------------------------------------------


def specific_force(x: Sequence[float], gamma: Sequence[float], params: VehicleParams) -> np.ndarray:
    """What an ideal accelerometer reads in :data:`STILL_AIR`: ``f = Rᵀ(p̈ + g ẑ)``, body frame.

    Parameters
    ----------
    x : sequence of 12 floats
        State.
    gamma : sequence of 4 floats
        Inputs applied, squared rotor speeds.
    params : VehicleParams

    Returns
    -------
    ndarray, shape (3,)
        Specific force, m/s² (``[0, 0, g]`` at hover).
    """
    xdot = derivative(x, gamma, params, STILL_AIR)
    rotation = rotation_matrix(x[6], x[7], x[8])
    return np.array(world_to_body(rotation, (xdot[3], xdot[4], xdot[5] + params.gravity_mps2)))


def specific_force_jacobian(x: Sequence[float], gamma: Sequence[float],
                            params: VehicleParams) -> np.ndarray:
    """``∂f/∂x`` of :func:`specific_force`, shape (3, 12), analytic.

    With ``a(v) = −(k_d/m)v − (c/m)|v|v`` the drag acceleration in still air
    (``c = ½ρC_D A``), ``f = [0, 0, kΣγ/m] + Rᵀ a``: it depends on velocity
    and attitude only, so the position and rate columns are zero. ``γ`` enters
    only the thrust term, which has no state derivative.
    """
    m = params.mass_kg
    v = np.asarray(x[3:6], dtype=float)
    phi, theta, psi = float(x[6]), float(x[7]), float(x[8])
    speed = math.sqrt(float(v @ v))
    c = params.wind_drag_factor / m
    drag = -(params.linear_drag_nspm / m + c * speed) * v
    d_drag = -(params.linear_drag_nspm / m + c * speed) * np.eye(3)
    if speed > 0.0:
        d_drag -= (c / speed) * np.outer(v, v)
    # Rᵀ = Rx(φ)ᵀ Ry(θ)ᵀ Rz(ψ)ᵀ and the derivative of each factor.
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    cp, sp = math.cos(psi), math.sin(psi)
    rx_t = np.array([[1.0, 0.0, 0.0], [0.0, cf, sf], [0.0, -sf, cf]])
    ry_t = np.array([[ct, 0.0, -st], [0.0, 1.0, 0.0], [st, 0.0, ct]])
    rz_t = np.array([[cp, sp, 0.0], [-sp, cp, 0.0], [0.0, 0.0, 1.0]])
    d_rx_t = np.array([[0.0, 0.0, 0.0], [0.0, -sf, cf], [0.0, -cf, -sf]])
    d_ry_t = np.array([[-st, 0.0, -ct], [0.0, 0.0, 0.0], [ct, 0.0, -st]])
    d_rz_t = np.array([[-sp, cp, 0.0], [-cp, -sp, 0.0], [0.0, 0.0, 0.0]])
    drag_yawed = rz_t @ drag
    drag_level = ry_t @ drag_yawed
    jacobian = np.zeros((3, STATE_SIZE))
    jacobian[:, VELOCITY] = rx_t @ ry_t @ rz_t @ d_drag
    jacobian[:, 6] = d_rx_t @ drag_level
    jacobian[:, 7] = rx_t @ (d_ry_t @ drag_yawed)
    jacobian[:, 8] = rx_t @ (ry_t @ (d_rz_t @ drag))
    return jacobian


def hover_specific_force_model(params: VehicleParams) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The specific force linearised at hover: ``f ≈ C_f x + D_f (γ − u0) + f_hover``.

    From ``f = [0, 0, kΣγ/m] − (k_d/m)·Rᵀṗ + Rᵀ F_wind/m`` at ``ṗ = 0``, ``Θ = 0``:
    ``∂f/∂ṗ = −(k_d/m) I`` (the quadratic wind drag has zero slope there), the
    attitude enters only through ``Rᵀṗ`` and so drops out, and ``∂f_z/∂γ_i = k/m``.

    Returns
    -------
    C_f : ndarray, shape (3, 12)
        ``−k_d/m`` on the three velocity columns, 1/s.
    D_f : ndarray, shape (3, 4)
        ``k/m`` on the z row, m/s² per unit γ.
    f_hover : ndarray, shape (3,)
        ``[0, 0, g]``, m/s².
    """
    drag = params.linear_drag_nspm / params.mass_kg
    C_f = np.zeros((3, STATE_SIZE))
    C_f[:, VELOCITY] = -drag * np.eye(3)
    D_f = np.zeros((3, INPUT_SIZE))
    D_f[2, :] = params.thrust_coefficient / params.mass_kg
    return C_f, D_f, np.array([0.0, 0.0, params.gravity_mps2])


#: The states the ground holds at zero while the vehicle rests (SPEC §2): height,
#: velocity, roll, pitch and body rates; the horizontal position and the yaw stay.
GROUND_HELD = np.array([2, 3, 4, 5, 6, 7, 9, 10, 11])

#: A rotor command this close to ``γ_min`` (relative to the hover input) idles:
#: the rotor speeds' round trip (√γ, squared again) can move γ in its last bits.
_IDLE_TOLERANCE = 1e-9


def resting_specific_force(x: Sequence[float], params: VehicleParams) -> np.ndarray:
    """What an ideal accelerometer reads on a vehicle at rest: ``f = Rᵀ g ẑ``, body frame.

    ``g·[−sin θ, cos θ sin φ, cos θ cos φ]``, m/s² (``[0, 0, g]`` level): the
    ground's support, whatever the rotors do.
    """
    phi, theta = float(x[6]), float(x[7])
    g = params.gravity_mps2
    ct = math.cos(theta)
    return np.array([-g * math.sin(theta), g * ct * math.sin(phi), g * ct * math.cos(phi)])


def resting_specific_force_jacobian(x: Sequence[float], params: VehicleParams) -> np.ndarray:
    """``∂f/∂x`` of :func:`resting_specific_force`, shape (3, 12): roll and pitch only."""
    phi, theta = float(x[6]), float(x[7])
    g = params.gravity_mps2
    cf, sf = math.cos(phi), math.sin(phi)
    ct, st = math.cos(theta), math.sin(theta)
    jacobian = np.zeros((3, STATE_SIZE))
    jacobian[:, 6] = [0.0, g * ct * cf, -g * ct * sf]
    jacobian[:, 7] = [-g * ct, -g * st * sf, -g * st * cf]
    return jacobian


# --- argument checks -----------------------------------------------------------------


# Every update checks its arguments; on 3 to 12 numbers numpy's per-call cost is
# most of that, so the checks run on the elements as floats.


def _all_finite(elements: list[float]) -> bool:
    """Whether every float is finite. Their sum is finite only if each one is; only
    a sum that overflowed needs the element-wise look."""
    return math.isfinite(sum(elements)) or all(map(math.isfinite, elements))


def _vector(value: Any, length: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (length,) or not _all_finite(array.tolist()):
        raise ValueError(f"{name} must be {length} finite numbers, got {np.shape(value)}")
    return array


def _covariance(value: Any, size: int, name: str = "R") -> np.ndarray:
    """An (m, m) covariance from (m, m) or its m·m row-major elements (a ROS covariance field)."""
    array = np.asarray(value, dtype=float)
    if array.size != size * size:
        raise ValueError(f"{name} must be {size}x{size}, got shape {array.shape}")
    elements = array.reshape(-1).tolist()
    if not _all_finite(elements):
        raise ValueError(f"{name} must be finite")
    # A negative diagonal is REP-145's "unknown" mark (element 0 = −1), not a covariance.
    if min(elements[::size + 1]) < 0.0:
        raise ValueError(f"{name} has a negative variance: the field is marked unknown")
    return array.reshape(size, size)


# --- the filters ---------------------------------------------------------------------


class _KalmanEstimator:
    """Measurement updates shared by the two filters.

    The state is ``self._x`` (12, 1), a column as filterpy keeps it, and its
    covariance ``self._P`` (12, 12); every step makes new arrays, so what
    :meth:`reset` was given and what :attr:`x` and :attr:`P` returned are never
    written to. Subclasses provide :meth:`predict` and :meth:`update_specific_force`.
    """

    def __init__(self, Q: Any, P0: Any, x0: Any, vehicle: VehicleParams | None,
                 use_specific_force: bool, clamp_to_ground: bool,
                 gates: InnovationGates = NO_GATES,
                 ground_height_m: float | None = None) -> None:
        if ground_height_m is not None and (vehicle is None or not ground_height_m >= 0.0):
            raise ValueError("the ground contact needs the vehicle parameters and a height >= 0, "
                             f"got {ground_height_m!r}")
        self._Q = _covariance(Q, STATE_SIZE, "Q").copy()
        self._I = np.eye(STATE_SIZE)
        self._nis = 0.0  # of the last update (none yet)
        #: The gates in standard deviations, and the NIS each sensor's update passes.
        self.gates = gates
        self.nis_gates = gates.thresholds(3)
        self.reset(x0, P0)
        self.vehicle = vehicle
        #: Whether the IMU's specific force should be fed to :meth:`update_specific_force`.
        self.use_specific_force = bool(use_specific_force)
        #: Whether the estimate is kept at or above the ground z = 0 (SPEC §2).
        self.clamp_to_ground = bool(clamp_to_ground)
        #: Estimated height at or below which idle rotors mean the vehicle rests on
        #: the ground, m; ``None``: the filter knows no ground contact.
        self.ground_height_m = ground_height_m
        #: Whether the filter holds the vehicle at rest on the ground (module docstring):
        #: from the start when the prior is on the ground.
        self.on_ground = ground_height_m is not None and float(self._x[2, 0]) <= 0.0

    def reset(self, x0: Any, P0: Any) -> None:
        """Restart from state ``x0`` (12,) with covariance ``P0`` (12, 12)."""
        self._x = _vector(x0, STATE_SIZE, "x0")[:, None].copy()
        self._P = _covariance(P0, STATE_SIZE, "P0").copy()

    @property
    def x(self) -> np.ndarray:
        """State estimate, shape (12,) (a copy)."""
        return self._x[:, 0].copy()

    @property
    def P(self) -> np.ndarray:
        """Covariance of the estimate, shape (12, 12) (a copy)."""
        return self._P.copy()

    @property
    def Q(self) -> np.ndarray:
        """Discrete process noise added per predict, shape (12, 12) (a copy)."""
        return self._Q.copy()

    @property
    def last_nis(self) -> float:
        """Normalised innovation squared ``yᵀS⁻¹y`` of the last update, fused or
        rejected (χ², m dof; ``nan`` when its ``S`` was not positive definite)."""
        return self._nis

    def _gamma(self, gamma: Any) -> np.ndarray:
        """γ as the plant applies it: clamped to the vehicle's limits."""
        gamma = _vector(gamma, INPUT_SIZE, "gamma")
        if self.vehicle is not None:
            gamma = np.array(clamp_inputs(gamma.tolist(), self.vehicle))
        return gamma

    def _rests_over(self, gamma: np.ndarray) -> bool:
        """Whether the vehicle rests on the ground over a period with inputs γ (clamped),
        updating :attr:`on_ground`: it stays there until the thrust exceeds the
        weight, and comes to rest when every rotor idles near the ground."""
        if self.ground_height_m is None:
            return False
        p = self.vehicle
        if self.on_ground:
            self.on_ground = p.thrust_coefficient * float(gamma.sum()) <= p.mass_kg * p.gravity_mps2
        else:
            idle = p.gamma_min + _IDLE_TOLERANCE * p.hover_gamma
            self.on_ground = (float(gamma.max()) <= idle
                              and float(self._x[2, 0]) <= self.ground_height_m)
        return self.on_ground

    def _predict_at_rest(self) -> None:
        """One period on the ground: the held states at zero, their covariance one
        period's process noise; the horizontal position and yaw carry on."""
        x = self._x.copy()
        x[GROUND_HELD, 0] = 0.0
        P = self._P.copy()
        P[GROUND_HELD, :] = 0.0
        P[:, GROUND_HELD] = 0.0
        self._x = x
        self._P = P + self._Q

    def _update_resting_specific_force(self, f: np.ndarray, R: Any) -> str:
        """The accelerometer at rest: the ground's support (:func:`resting_specific_force`)."""
        x = self._x[:, 0]
        H = resting_specific_force_jacobian(x, self.vehicle)
        return self._correct(f - resting_specific_force(x, self.vehicle), H, _covariance(R, 3),
                             gate=self.nis_gates["specific_force"])

    def _correct(self, innovation: np.ndarray, H: np.ndarray, R: np.ndarray,
                 rows: slice | None = None, gate: float = math.inf) -> str:
        """Kalman update with innovation ``y`` (m,), Jacobian ``H`` (m, 12) and ``R`` (m, m).

        The innovation is given, so it can be a wrapped angle or come from a
        nonlinear ``h``. ``rows``: the state entries ``H`` selects, when it is
        such a selection (then ``P Hᵀ`` and ``H P Hᵀ`` are slices of ``P``, the
        same numbers as the products). The covariance update is the Joseph form
        ``(I − KH) P (I − KH)ᵀ + K R Kᵀ``, as filterpy's, which stays symmetric
        and positive.

        ``gate``: the largest normalised innovation squared ``yᵀS⁻¹y`` fused
        (:func:`gate_threshold`). Above it, or with an ``S`` that is not
        positive definite, nothing changes. Returns :data:`ACCEPTED`,
        :data:`INNOVATION` or :data:`INVALID_COVARIANCE`.
        """
        # ndarray.dot, not @: the same BLAS products (filterpy's), with half the call cost.
        P = self._P
        if rows is None:
            PHT = P.dot(H.T)
            S = H.dot(PHT) + R
        else:
            PHT = P[:, rows]
            S = P[rows, rows] + R
        SI = _inverse(S)
        if SI is None:
            self._nis = math.nan
            return INVALID_COVARIANCE
        y = innovation[:, None]
        # On floats: an innovation too large to square gives inf (or nan) without
        # numpy's overflow warnings, and fails the gate below.
        values = innovation.tolist()
        if len(values) == 3:
            y0, y1, y2 = values
            (s00, s01, s02), (s10, s11, s12), (s20, s21, s22) = SI.tolist()
            nis = (y0 * (s00 * y0 + s01 * y1 + s02 * y2) + y1 * (s10 * y0 + s11 * y1 + s12 * y2)
                   + y2 * (s20 * y0 + s21 * y1 + s22 * y2))
        else:
            nis = sum(value * sum(map(operator.mul, row, values))
                      for row, value in zip(SI.tolist(), values))
        self._nis = nis
        # Not `nis > gate`: a NaN (an innovation so large its square overflows) fails too.
        if not nis <= gate:
            return INNOVATION
        K = PHT.dot(SI)
        self._x = self._x + K.dot(y)
        I_KH = self._I - K.dot(H)
        self._P = I_KH.dot(P).dot(I_KH.T) + K.dot(R).dot(K.T)
        self._project_on_ground()
        return ACCEPTED

    def _project_on_ground(self) -> None:
        # The vehicle cannot be below the ground, nor move into it when there.
        x = self._x
        if self.clamp_to_ground and x[2, 0] < 0.0:
            x[2, 0] = 0.0
            x[5, 0] = max(x[5, 0], 0.0)

    def update(self, z: Any, C_rows: Any, R: Any, gate_sd: float = math.inf) -> str:
        """Generic linear update ``y = C_rows x + v``, ``v ~ N(0, R)``.

        Parameters
        ----------
        z : array_like, shape (m,)
            Measurement.
        C_rows : array_like, shape (m, 12)
            Its rows of the measurement matrix (any rows, e.g. :data:`MEASUREMENT_MATRIX`).
        R : array_like, shape (m, m) or (m·m,)
            Measurement noise covariance.
        gate_sd : float
            Gate in standard deviations (:func:`gate_threshold`); ``inf``: none.

        Returns
        -------
        str
            :data:`ACCEPTED`, or why the update was skipped (:meth:`_correct`).

        Every update raises ``ValueError`` for arguments of the wrong shape or
        not finite, and ``R`` marked unknown (REP-145), leaving the state alone.
        """
        H = np.asarray(C_rows, dtype=float)
        if H.ndim != 2 or H.shape[1] != STATE_SIZE:
            raise ValueError(f"C_rows must be m x {STATE_SIZE}, got shape {H.shape}")
        z = _vector(z, H.shape[0], "z")
        gate = math.inf if gate_sd == math.inf else gate_threshold(gate_sd, H.shape[0])
        return self._correct(z - H @ self._x[:, 0], H, _covariance(R, H.shape[0]), gate=gate)

    def _update_block(self, z: Any, block: slice, H: np.ndarray, R: Any, name: str,
                      gate: float) -> str:
        """:meth:`update` for the rows ``H`` of ``C`` that measure the state entries ``block``."""
        z = _vector(z, 3, name)
        return self._correct(z - self._x[block, 0], H, _covariance(R, 3), block, gate)

    def update_position(self, p_enu_m: Any, R: Any) -> str:
        """GPS update: position (3,) in m, world ENU; ``R`` (3, 3) in m². Returns
        :data:`ACCEPTED` or why it was skipped (``gates.position_sd``)."""
        return self._update_block(p_enu_m, POSITION, POSITION_ROWS, R, "p_enu_m",
                                  self.nis_gates["position"])

    def update_attitude(self, euler_rad: Any, R: Any) -> str:
        """AHRS update: ZYX Euler angles (3,) in rad; ``R`` (3, 3) in rad². Returns
        :data:`ACCEPTED` or why it was skipped (``gates.attitude_sd``).

        The innovation is wrapped to (−π, π]: a yaw measured at −π + ε with the
        estimate at π − ε is an innovation of 2ε. The state itself is not
        wrapped, so the yaw estimate stays continuous for the controller.
        Every attitude has two ZYX triples, (φ, θ, ψ) and (φ + π, π − θ, ψ + π);
        a quaternion converted back gives the one with |θ| ≤ π/2, which under
        large noise (the ``seed`` profile's 1 rad) may be the far one from the
        estimate. The innovation uses whichever is nearer.
        """
        roll, pitch, yaw = _vector(euler_rad, 3, "euler_rad").tolist()
        roll0, pitch0, yaw0 = self._x[ATTITUDE, 0].tolist()
        # On three floats: numpy's per-call cost would be most of the time here.
        near = (wrap_angle(roll - roll0), wrap_angle(pitch - pitch0), wrap_angle(yaw - yaw0))
        far = (wrap_angle(roll + math.pi - roll0),
               wrap_angle(pitch + (math.pi - 2.0 * pitch) - pitch0),
               wrap_angle(yaw + math.pi - yaw0))
        nearer = far if sum(v * v for v in far) < sum(v * v for v in near) else near
        return self._correct(np.array(nearer), ATTITUDE_ROWS, _covariance(R, 3), ATTITUDE,
                             self.nis_gates["attitude"])

    def update_rates(self, rates_radps: Any, R: Any) -> str:
        """Gyro update: body rates (3,) in rad/s; ``R`` (3, 3) in (rad/s)². Returns
        :data:`ACCEPTED` or why it was skipped (``gates.rates_sd``)."""
        return self._update_block(rates_radps, RATES, RATE_ROWS, R, "rates_radps",
                                  self.nis_gates["rates"])

    def update_specific_force(self, f_body_mps2: Any, gamma: Any, R: Any) -> str:
        """Accelerometer update: specific force (3,) in m/s², body frame, at inputs γ (4,).

        ``R`` (3, 3) in (m/s²)². Callers feed it when :attr:`use_specific_force` is set.
        Returns :data:`ACCEPTED` or why it was skipped (``gates.specific_force_sd``).
        """
        raise NotImplementedError

    def _require_vehicle(self) -> VehicleParams:
        if self.vehicle is None:
            raise ValueError("the specific-force update needs the vehicle parameters")
        return self.vehicle


class HoverKalmanFilter(_KalmanEstimator):
    """Linear Kalman filter on the ZOH-discretised hover model (the seed's Q4).

    Predicts ``x⁻ = Ad·x + Bd·(γ − u0)`` on the absolute state: ``A`` does not
    depend on the position and the hover point has zero velocity, attitude and
    rates, so the deviation from hover and the state differ only by a position
    that ``Ad`` carries unchanged. Valid near hover at a yaw close to the one
    ``A`` was taken at (the hover ``A`` maps pitch to x and roll to y
    accelerations; at a yaw of 90° that is wrong, and the EKF is the option).

    Parameters
    ----------
    Ad : array_like, shape (12, 12)
    Bd : array_like, shape (12, 4)
        ZOH model over the filter period.
    u0 : array_like, shape (4,)
        Hover input γ.
    Q : array_like, shape (12, 12)
        Discrete process noise per period.
    P0 : array_like, shape (12, 12)
        Initial covariance.
    x0 : array_like, shape (12,)
        Initial state.
    vehicle : VehicleParams, optional
        Needed for the specific-force update and to clamp γ to the input limits
        as the plant does.
    use_specific_force : bool
        Flag for callers: whether to feed the IMU's specific force.
    clamp_to_ground : bool
        Keep the estimate at z ≥ 0 (and not descending when on the ground).
    gates : InnovationGates
        Gate of each sensor's update; none by default.
    ground_height_m : float, optional
        Know the ground contact (module docstring; needs ``vehicle``): idle rotors
        at an estimated height at most this, m, mean the vehicle rests. ``None``
        (the default): the filter always assumes flight.
    """

    def __init__(self, Ad: Any, Bd: Any, u0: Any, Q: Any, P0: Any, x0: Any, *,
                 vehicle: VehicleParams | None = None, use_specific_force: bool = False,
                 clamp_to_ground: bool = False, gates: InnovationGates = NO_GATES,
                 ground_height_m: float | None = None) -> None:
        super().__init__(Q, P0, x0, vehicle, use_specific_force, clamp_to_ground, gates,
                         ground_height_m)
        Ad = np.asarray(Ad, dtype=float)
        Bd = np.asarray(Bd, dtype=float)
        if Ad.shape != (STATE_SIZE, STATE_SIZE) or Bd.shape != (STATE_SIZE, INPUT_SIZE):
            raise ValueError(f"Ad must be 12x12 and Bd 12x4, got {Ad.shape} and {Bd.shape}")
        self._F = Ad.copy()
        self._B = Bd.copy()
        self.u0 = _vector(u0, INPUT_SIZE, "u0")
        if vehicle is not None:
            self._force_model = hover_specific_force_model(vehicle)

    def predict(self, gamma: Any) -> None:
        """Propagate one period with the inputs ``γ`` (4,) applied over it."""
        gamma = self._gamma(gamma)
        if self._rests_over(gamma):
            self._predict_at_rest()
            return
        u = (gamma - self.u0)[:, None]
        F = self._F
        self._x = F.dot(self._x) + self._B.dot(u)
        self._P = F.dot(self._P).dot(F.T) + self._Q
        self._project_on_ground()

    def update_specific_force(self, f_body_mps2: Any, gamma: Any, R: Any) -> None:
        """Accelerometer update on the hover-linearised model (:func:`hover_specific_force_model`).

        ``f_body_mps2`` (3,) m/s², body frame; ``gamma`` (4,) the inputs applied;
        ``R`` (3, 3) in (m/s²)².
        """
        self._require_vehicle()
        f = _vector(f_body_mps2, 3, "f_body_mps2")
        if self.on_ground:
            return self._update_resting_specific_force(f, R)
        C_f, D_f, f_hover = self._force_model
        predicted = C_f.dot(self._x[:, 0]) + D_f.dot(self._gamma(gamma) - self.u0) + f_hover
        return self._correct(f - predicted, C_f, _covariance(R, 3),
                             gate=self.nis_gates["specific_force"])


Jacobian = Callable[[VehicleParams, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def _model_jacobians(params: VehicleParams, x: np.ndarray, gamma: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    from quad_ros.core.linearize import jacobians  # noqa: PLC0415 (written alongside; imported on use)

    return jacobians(params, x, gamma, STILL_AIR)


class ExtendedKalmanFilter(_KalmanEstimator):
    """Extended Kalman filter on the nonlinear model of :mod:`quad_ros.core.model`.

    Predict: the state by one RK4 step of the model over the period (inputs held,
    in :data:`STILL_AIR`: the filter does not know the wind), the covariance with
    ``F = e^{A(x, γ)·dt}``, ``A`` the model's Jacobian at the current estimate.
    The updates are those of the linear filter; the specific force uses the
    nonlinear ``h`` and its Jacobian at the estimate.

    Parameters
    ----------
    vehicle : VehicleParams
    dt_s : float
        Filter period, s.
    Q : array_like, shape (12, 12)
        Discrete process noise per period (the hover one serves: the noise
        intensities are small and ``A`` changes little with attitude).
    P0 : array_like, shape (12, 12)
    x0 : array_like, shape (12,)
    jacobian : callable ``(params, x, γ) -> (A, B)``, optional
        Continuous Jacobians; default :func:`quad_ros.core.linearize.jacobians` in still air.
    use_specific_force, clamp_to_ground, gates, ground_height_m
        As for :class:`HoverKalmanFilter`.
    """

    def __init__(self, vehicle: VehicleParams, dt_s: float, Q: Any, P0: Any, x0: Any, *,
                 jacobian: Jacobian | None = None, use_specific_force: bool = False,
                 clamp_to_ground: bool = False, gates: InnovationGates = NO_GATES,
                 ground_height_m: float | None = None) -> None:
        super().__init__(Q, P0, x0, vehicle, use_specific_force, clamp_to_ground, gates,
                         ground_height_m)
        if not dt_s > 0.0 or not math.isfinite(dt_s):
            raise ValueError(f"dt_s must be a finite number > 0, got {dt_s}")
        self.dt_s = float(dt_s)
        self._jacobian = jacobian or _model_jacobians
        self._rk4 = nonlinear_rk4(vehicle)

    def predict(self, gamma: Any) -> None:
        """Propagate one period with the inputs ``γ`` (4,) applied over it."""
        gamma = self._gamma(gamma)
        if self._rests_over(gamma):
            self._predict_at_rest()
            return
        x = self._x[:, 0]
        A, _ = self._jacobian(self.vehicle, x, gamma)
        F = expm(np.asarray(A) * self.dt_s)
        x_next = self._rk4(x.tolist(), gamma.tolist(), self.dt_s, STILL_AIR)
        self._x = np.array(x_next)[:, None]
        self._P = F.dot(self._P).dot(F.T) + self._Q
        self._project_on_ground()

    def update_specific_force(self, f_body_mps2: Any, gamma: Any, R: Any) -> None:
        """Accelerometer update on the nonlinear ``f = Rᵀ(p̈ + g ẑ)`` (:func:`specific_force`).

        ``f_body_mps2`` (3,) m/s², body frame; ``gamma`` (4,) the inputs applied;
        ``R`` (3, 3) in (m/s²)².
        """
        vehicle = self._require_vehicle()
        f = _vector(f_body_mps2, 3, "f_body_mps2")
        gamma = self._gamma(gamma)
        if self.on_ground:
            return self._update_resting_specific_force(f, R)
        x = self._x[:, 0]
        H = specific_force_jacobian(x, gamma, vehicle)
        return self._correct(f - specific_force(x, gamma, vehicle), H, _covariance(R, 3),
                             gate=self.nis_gates["specific_force"])


# --- from parameters -----------------------------------------------------------------


class EstimatorSettings:
    """The validated ``estimator`` section.

    Attributes
    ----------
    filter : str, ``kf`` or ``ekf``.
    use_specific_force, clamp_to_ground : bool.
    ground_height_m : float or None, from ``ground_contact.*`` (None: not enabled).
    noise_density : (12, 12) ``Q_c`` (see :func:`process_noise_density`).
    P0 : (12, 12) initial covariance.
    gates : InnovationGates, from ``innovation_gate.*`` (standard deviations, ≥ 1).
    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        self.filter = get_str(values, "filter", choices=FILTER_CHOICES)
        self.use_specific_force = get_bool(values, "use_specific_force")
        self.clamp_to_ground = get_bool(values, "clamp_to_ground")
        height = get_float(values, "ground_contact.height_m", minimum=0.0)
        self.ground_height_m = height if get_bool(values, "ground_contact.enabled") else None
        self.noise_density = process_noise_density(values)
        self.P0 = initial_covariance(values)
        self.gates = innovation_gates(values)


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


def _checked_setup(estimator_values: Mapping[str, Any], dt_s: float,
                   initial_state: Any) -> tuple[EstimatorSettings, np.ndarray]:
    settings = EstimatorSettings(estimator_values)
    if isinstance(dt_s, bool) or not isinstance(dt_s, (int, float)) or not (
            math.isfinite(dt_s) and dt_s > 0.0):
        raise ParameterError(f"estimator period dt_s = {dt_s!r} must be a finite number > 0")
    try:
        x0 = _vector(initial_state, STATE_SIZE, "initial_state")
    except ValueError:
        raise ParameterError(
            f"parameter 'initial_state' must be {STATE_SIZE} finite numbers") from None
    return settings, x0


def _hover_model(vehicle: VehicleParams, settings: EstimatorSettings, dt_s: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(Ad, Bd, u0, Q)`` of the hover model over one period; ``Q`` by Van Loan."""
    from quad_ros.core.design import discretize  # noqa: PLC0415 (written alongside; imported on use)
    from quad_ros.core.linearize import hover_jacobians, hover_trim  # noqa: PLC0415

    _, u0 = hover_trim(vehicle)
    A, B = hover_jacobians(vehicle)
    Ad, Bd = discretize(A, B, dt_s)
    _, Q = discrete_process_noise(A, settings.noise_density, dt_s)
    return Ad, Bd, u0, Q


def kalman_filter_from_params(vehicle: VehicleParams, estimator_values: Mapping[str, Any],
                              dt_s: float, initial_state: Sequence[float]) -> HoverKalmanFilter:
    """The linear hover filter from the ``estimator`` parameters (``filter`` is not read).

    Parameters
    ----------
    vehicle : VehicleParams
    estimator_values : mapping
        Flat parameters of the estimator node (``process_sigma.*``,
        ``initial_sigma.*``, ``innovation_gate.*``, ``use_specific_force``,
        ``clamp_to_ground``, ``ground_contact.*``, ``filter``).
    dt_s : float
        Filter period, s (the control period).
    initial_state : sequence of 12 floats
        Prior mean; ``P0`` from ``initial_sigma.*`` is its covariance.

    Raises
    ------
    ParameterError
        Naming the key that is missing or out of range.
    """
    settings, x0 = _checked_setup(estimator_values, dt_s, initial_state)
    Ad, Bd, u0, Q = _hover_model(vehicle, settings, dt_s)
    return HoverKalmanFilter(Ad, Bd, u0, Q, settings.P0, x0, vehicle=vehicle,
                             use_specific_force=settings.use_specific_force,
                             clamp_to_ground=settings.clamp_to_ground, gates=settings.gates,
                             ground_height_m=settings.ground_height_m)


def extended_kalman_filter_from_params(vehicle: VehicleParams,
                                       estimator_values: Mapping[str, Any], dt_s: float,
                                       initial_state: Sequence[float]) -> ExtendedKalmanFilter:
    """The EKF from the ``estimator`` parameters; arguments as :func:`kalman_filter_from_params`."""
    settings, x0 = _checked_setup(estimator_values, dt_s, initial_state)
    _, _, _, Q = _hover_model(vehicle, settings, dt_s)
    return ExtendedKalmanFilter(vehicle, dt_s, Q, settings.P0, x0,
                                use_specific_force=settings.use_specific_force,
                                clamp_to_ground=settings.clamp_to_ground, gates=settings.gates,
                             ground_height_m=settings.ground_height_m)


def estimator_from_params(vehicle: VehicleParams, estimator_values: Mapping[str, Any],
                          dt_s: float, initial_state: Sequence[float]
                          ) -> HoverKalmanFilter | ExtendedKalmanFilter:
    """The filter the ``filter`` parameter selects (``kf`` or ``ekf``), built from parameters."""
    kind = get_str(estimator_values, "filter", choices=FILTER_CHOICES)
    build = kalman_filter_from_params if kind == "kf" else extended_kalman_filter_from_params
    return build(vehicle, estimator_values, dt_s, initial_state)
