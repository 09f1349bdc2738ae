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

Both estimate the full 12-state ``x`` of :mod:`quad_ros.core.vehicle.model` in absolute
coordinates from partial, noisy measurements. The measurement model is the
seed's 9×12 ``C`` (:data:`MEASUREMENT_MATRIX`): position (GPS), Euler angles
(IMU orientation) and body rates (gyro); velocity is never measured. The
sensors run at different rates, so each has its own update on its rows of
``C``; all three in one step give the same result as one update with the
stacked ``C``. The state update is ``x̂ ← x̂⁻ + L(y − C x̂⁻)`` with one matrix
``C`` in the gain as well (the seed's mix of ``H`` and ``C`` is correction 4 of docs/model.md).

The IMU's specific force is an optional fourth measurement. With linear drag,
``f = Rᵀ(p̈ + g ẑ) = [0, 0, kΣγ/m] − (k_d/m)·Rᵀṗ + Rᵀ F_wind/m``: gravity and
the thrust tilt cancel, and what is left is the drag, a direct reading of the
velocity (``σ_f·m/k_d`` ≈ 0.075 m/s per sample with the defaults).

Measurement covariances are arguments of each update, because in the running
system they arrive with every message.

Ground contact (``ground_height_m``). The plant holds a vehicle at rest on the
ground (docs/model.md, "The vehicle": height, velocity, roll, pitch and rates at zero) while its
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
in standard deviations: each update takes its threshold), or ``S`` is not positive
definite, the update is skipped and the state and covariance stay as they
were: the filter predicts through it, its covariance growing. Each update
returns :data:`ACCEPTED` or the reason it was skipped. The values themselves
(finite, of the right length, a covariance that is one) are the caller's to
check: :mod:`quad_ros.core.estimation.fusion` does, for every sensor message.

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
from typing import Any, Callable

import numpy as np
from scipy.linalg import expm

from quad_ros.core.estimation.gates import ACCEPTED, INNOVATION, INVALID_COVARIANCE
from quad_ros.core.estimation.specific_force import (STILL_AIR, hover_specific_force_model,
                                                     resting_specific_force,
                                                     resting_specific_force_jacobian,
                                                     specific_force, specific_force_jacobian)
from quad_ros.core.vehicle.frames import wrap_angle
from quad_ros.core.vehicle.linearize import jacobians
from quad_ros.core.vehicle.model import (ATTITUDE, INPUT_SIZE, POSITION, RATES, STATE_SIZE,
                                         clamp_inputs, nonlinear_rk4)
from quad_ros.core.vehicle.params import VehicleParams


_ROWS: dict[tuple[int, int, int], np.ndarray] = {}


def _block_rows(block: slice) -> np.ndarray:
    """The rows of ``C`` that select the state entries ``block`` (read-only, made once)."""
    key = block.indices(STATE_SIZE)  # a slice is not hashable before Python 3.12
    rows = _ROWS.get(key)
    if rows is None:
        rows = _ROWS[key] = np.eye(STATE_SIZE)[block].copy()
        rows.flags.writeable = False
    return rows


#: Rows of ``C`` of the seed's three sensors, shape (3, 12) each.
POSITION_ROWS = _block_rows(POSITION)
ATTITUDE_ROWS = _block_rows(ATTITUDE)
RATE_ROWS = _block_rows(RATES)

#: The seed's measurement matrix, shape (9, 12): ``y = [p, Θ, ω] = C x``.
MEASUREMENT_MATRIX = np.vstack([POSITION_ROWS, ATTITUDE_ROWS, RATE_ROWS])
MEASUREMENT_MATRIX.flags.writeable = False


def _inverse(S: np.ndarray) -> np.ndarray | None:
    """``S⁻¹`` of an innovation covariance (m, m), or ``None`` when ``S`` is not
    positive definite (or not finite): then no update can use it.

    1×1 by its reciprocal; 3×3, the size of most sensors' updates, by cofactors
    on floats: half the time of ``numpy.linalg.inv``, and as accurate for a
    well-conditioned positive definite ``S``; its leading minors tell whether it
    is one (Sylvester). Other sizes go through a Cholesky factorisation for the
    test, then ``numpy.linalg.inv``.
    """
    if S.shape == (1, 1):
        s = float(S[0, 0])
        return np.array([[1.0 / s]]) if s > 0.0 and math.isfinite(s) else None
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


#: The states the ground holds at zero while the vehicle rests (docs/model.md): height,
#: velocity, roll, pitch and body rates; the horizontal position and the yaw stay.
GROUND_HELD = np.array([2, 3, 4, 5, 6, 7, 9, 10, 11])

#: A rotor command this close to ``γ_min`` (relative to the hover input) idles:
#: the rotor speeds' round trip (√γ, squared again) can move γ in its last bits.
_IDLE_TOLERANCE = 1e-9


def _all_finite(elements: list[float]) -> bool:
    """Whether every float is finite. Their sum is finite only if each one is; only
    a sum that overflowed needs the element-wise look."""
    return math.isfinite(sum(elements)) or all(map(math.isfinite, elements))


def finite_vector(value: Any, length: int, name: str) -> np.ndarray:
    array = np.asarray(value, dtype=float).reshape(-1)
    if array.shape != (length,) or not _all_finite(array.tolist()):
        raise ValueError(f"{name} must be {length} finite numbers, got {np.shape(value)}")
    return array


def finite_covariance(value: Any, size: int, name: str = "R") -> np.ndarray:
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


class _KalmanEstimator:
    """Measurement updates shared by the two filters.

    The state is ``self._x`` (12, 1), a column as filterpy keeps it, and its
    covariance ``self._P`` (12, 12); every step makes new arrays, so what
    :meth:`reset` was given and what :attr:`x` and :attr:`P` returned are never
    written to. Subclasses provide :meth:`predict` and :meth:`update_specific_force`.
    """

    def __init__(self, Q: Any, P0: Any, x0: Any, vehicle: VehicleParams | None,
                 clamp_to_ground: bool, ground_height_m: float | None = None) -> None:
        if ground_height_m is not None and (vehicle is None or not ground_height_m >= 0.0):
            raise ValueError("the ground contact needs the vehicle parameters and a height >= 0, "
                             f"got {ground_height_m!r}")
        self._Q = finite_covariance(Q, STATE_SIZE, "Q").copy()
        self._I = np.eye(STATE_SIZE)
        self._nis = 0.0  # of the last update (none yet)
        self.reset(x0, P0)
        self.vehicle = vehicle
        #: Whether the estimate is kept at or above the ground z = 0 (docs/model.md).
        self.clamp_to_ground = bool(clamp_to_ground)
        #: Estimated height at or below which idle rotors mean the vehicle rests on
        #: the ground, m; ``None``: the filter knows no ground contact.
        self.ground_height_m = ground_height_m
        #: Whether the filter holds the vehicle at rest on the ground (module docstring):
        #: from the start when the prior is on the ground.
        self.on_ground = ground_height_m is not None and float(self._x[2, 0]) <= 0.0

    def reset(self, x0: Any, P0: Any) -> None:
        """Restart from state ``x0`` (12,) with covariance ``P0`` (12, 12)."""
        self._x = finite_vector(x0, STATE_SIZE, "x0")[:, None].copy()
        self._P = finite_covariance(P0, STATE_SIZE, "P0").copy()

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
        gamma = finite_vector(gamma, INPUT_SIZE, "gamma")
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

    def _update_resting_specific_force(self, f: np.ndarray, R: Any, gate: float) -> str:
        """The accelerometer at rest: the ground's support (:func:`resting_specific_force`)."""
        x = self._x[:, 0]
        H = resting_specific_force_jacobian(x, self.vehicle)
        return self._correct(f - resting_specific_force(x, self.vehicle), H,
                             finite_covariance(R, 3), gate=gate)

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

    def update(self, z: Any, C_rows: Any, R: Any, gate: float = math.inf) -> str:
        """Generic linear update ``y = C_rows x + v``, ``v ~ N(0, R)``.

        Parameters
        ----------
        z : array_like, shape (m,)
            Measurement.
        C_rows : array_like, shape (m, 12)
            Its rows of the measurement matrix (any rows, e.g. :data:`MEASUREMENT_MATRIX`).
        R : array_like, shape (m, m) or (m·m,)
            Measurement noise covariance.
        gate : float
            The largest normalised innovation squared fused (:func:`gate_threshold`
            of the gate in standard deviations and ``m``); ``inf``: no gate.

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
        z = finite_vector(z, H.shape[0], "z")
        return self._correct(z - H @ self._x[:, 0], H, finite_covariance(R, H.shape[0]), gate=gate)

    def update_block(self, z: Any, block: slice, R: Any, gate: float = math.inf) -> str:
        """A direct measurement of the state entries ``block`` (``z`` of their size,
        ``R`` its covariance), as :meth:`update` with the rows of ``C`` that select
        them: ``P Hᵀ`` and ``H P Hᵀ`` are then slices of ``P``."""
        rows = _block_rows(block)
        size = rows.shape[0]
        z = finite_vector(z, size, "z")
        return self._correct(z - self._x[block, 0], rows, finite_covariance(R, size), block, gate)

    def update_position(self, p_enu_m: Any, R: Any, gate: float = math.inf) -> str:
        """GPS update: position (3,) in m, world ENU; ``R`` (3, 3) in m². Returns
        :data:`ACCEPTED` or why it was skipped."""
        return self.update_block(p_enu_m, POSITION, R, gate)

    def update_attitude(self, euler_rad: Any, R: Any, gate: float = math.inf) -> str:
        """AHRS update: ZYX Euler angles (3,) in rad; ``R`` (3, 3) in rad². Returns
        :data:`ACCEPTED` or why it was skipped.

        The innovation is wrapped to (−π, π]: a yaw measured at −π + ε with the
        estimate at π − ε is an innovation of 2ε. The state itself is not
        wrapped, so the yaw estimate stays continuous for the controller.
        Every attitude has two ZYX triples, (φ, θ, ψ) and (φ + π, π − θ, ψ + π);
        a quaternion converted back gives the one with |θ| ≤ π/2, which under
        large noise (the ``seed`` profile's 1 rad) may be the far one from the
        estimate. The innovation uses whichever is nearer.
        """
        roll, pitch, yaw = finite_vector(euler_rad, 3, "euler_rad").tolist()
        roll0, pitch0, yaw0 = self._x[ATTITUDE, 0].tolist()
        # On three floats: numpy's per-call cost would be most of the time here.
        near = (wrap_angle(roll - roll0), wrap_angle(pitch - pitch0), wrap_angle(yaw - yaw0))
        far = (wrap_angle(roll + math.pi - roll0),
               wrap_angle(pitch + (math.pi - 2.0 * pitch) - pitch0),
               wrap_angle(yaw + math.pi - yaw0))
        nearer = far if sum(v * v for v in far) < sum(v * v for v in near) else near
        return self._correct(np.array(nearer), ATTITUDE_ROWS, finite_covariance(R, 3), ATTITUDE,
                             gate)

    def update_rates(self, rates_radps: Any, R: Any, gate: float = math.inf) -> str:
        """Gyro update: body rates (3,) in rad/s; ``R`` (3, 3) in (rad/s)². Returns
        :data:`ACCEPTED` or why it was skipped."""
        return self.update_block(rates_radps, RATES, R, gate)

    def update_specific_force(self, f_body_mps2: Any, gamma: Any, R: Any,
                              gate: float = math.inf) -> str:
        """Accelerometer update: specific force (3,) in m/s², body frame, at inputs γ (4,).

        ``R`` (3, 3) in (m/s²)². Returns :data:`ACCEPTED` or why it was skipped.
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
    clamp_to_ground : bool
        Keep the estimate at z ≥ 0 (and not descending when on the ground).
    ground_height_m : float, optional
        Know the ground contact (module docstring; needs ``vehicle``): idle rotors
        at an estimated height at most this, m, mean the vehicle rests. ``None``
        (the default): the filter always assumes flight.
    """

    def __init__(self, Ad: Any, Bd: Any, u0: Any, Q: Any, P0: Any, x0: Any, *,
                 vehicle: VehicleParams | None = None, clamp_to_ground: bool = False,
                 ground_height_m: float | None = None) -> None:
        super().__init__(Q, P0, x0, vehicle, clamp_to_ground, ground_height_m)
        Ad = np.asarray(Ad, dtype=float)
        Bd = np.asarray(Bd, dtype=float)
        if Ad.shape != (STATE_SIZE, STATE_SIZE) or Bd.shape != (STATE_SIZE, INPUT_SIZE):
            raise ValueError(f"Ad must be 12x12 and Bd 12x4, got {Ad.shape} and {Bd.shape}")
        self._F = Ad.copy()
        self._B = Bd.copy()
        self.u0 = finite_vector(u0, INPUT_SIZE, "u0")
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

    def update_specific_force(self, f_body_mps2: Any, gamma: Any, R: Any,
                              gate: float = math.inf) -> str:
        """Accelerometer update on the hover-linearised model (:func:`hover_specific_force_model`).

        ``f_body_mps2`` (3,) m/s², body frame; ``gamma`` (4,) the inputs applied;
        ``R`` (3, 3) in (m/s²)².
        """
        self._require_vehicle()
        f = finite_vector(f_body_mps2, 3, "f_body_mps2")
        if self.on_ground:
            return self._update_resting_specific_force(f, R, gate)
        C_f, D_f, f_hover = self._force_model
        predicted = C_f.dot(self._x[:, 0]) + D_f.dot(self._gamma(gamma) - self.u0) + f_hover
        return self._correct(f - predicted, C_f, finite_covariance(R, 3), gate=gate)


Jacobian = Callable[[VehicleParams, np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


def _model_jacobians(params: VehicleParams, x: np.ndarray, gamma: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
    return jacobians(params, x, gamma, STILL_AIR)


class ExtendedKalmanFilter(_KalmanEstimator):
    """Extended Kalman filter on the nonlinear model of :mod:`quad_ros.core.vehicle.model`.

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
        Continuous Jacobians; default :func:`quad_ros.core.vehicle.linearize.jacobians`
        in still air.
    clamp_to_ground, ground_height_m
        As for :class:`HoverKalmanFilter`.
    """

    def __init__(self, vehicle: VehicleParams, dt_s: float, Q: Any, P0: Any, x0: Any, *,
                 jacobian: Jacobian | None = None, clamp_to_ground: bool = False,
                 ground_height_m: float | None = None) -> None:
        super().__init__(Q, P0, x0, vehicle, clamp_to_ground, ground_height_m)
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

    def update_specific_force(self, f_body_mps2: Any, gamma: Any, R: Any,
                              gate: float = math.inf) -> str:
        """Accelerometer update on the nonlinear ``f = Rᵀ(p̈ + g ẑ)`` (:func:`specific_force`).

        ``f_body_mps2`` (3,) m/s², body frame; ``gamma`` (4,) the inputs applied;
        ``R`` (3, 3) in (m/s²)².
        """
        vehicle = self._require_vehicle()
        f = finite_vector(f_body_mps2, 3, "f_body_mps2")
        gamma = self._gamma(gamma)
        if self.on_ground:
            return self._update_resting_specific_force(f, R, gate)
        x = self._x[:, 0]
        H = specific_force_jacobian(x, gamma, vehicle)
        return self._correct(f - specific_force(x, gamma, vehicle), H, finite_covariance(R, 3),
                             gate=gate)
