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

"""The Kalman filter on the hover model, the EKF, and their consistency (Q4).

Consistency is judged the Bar-Shalom way: over N seeded Monte-Carlo runs, the
mean NEES at a step is χ²(12N)/N-distributed for a consistent filter, so it
lies in ``[χ²₀.₀₂₅(12N), χ²₀.₉₇₅(12N)]/N`` at 95 % of the steps. The linear
model used here is built independently of the package's linearisation:
central differences of the nonlinear model at hover and a ZOH by matrix
exponential.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from filterpy.kalman import KalmanFilter
from scipy.integrate import quad_vec
from scipy.linalg import expm
from scipy.stats import chi2

from quad_ros.core.estimation.filters import (ATTITUDE_ROWS, ExtendedKalmanFilter,
                                              HoverKalmanFilter, MEASUREMENT_MATRIX, POSITION_ROWS,
                                              RATE_ROWS, finite_covariance, finite_vector)
from quad_ros.core.estimation.config import estimator_config
from quad_ros.core.estimation.gates import ACCEPTED, INNOVATION, INVALID_COVARIANCE, gate_threshold
from quad_ros.core.estimation.noise import (INITIAL_SIGMA_KEYS, discrete_process_noise,
                                            initial_covariance, process_noise_density)
from quad_ros.core.estimation.settings import estimator_from_params
from quad_ros.core.estimation.specific_force import (hover_specific_force_model,
                                                     resting_specific_force,
                                                     resting_specific_force_jacobian,
                                                     specific_force, specific_force_jacobian)
from quad_ros.core.vehicle.frames import rotation_matrix, wrap_angle
from quad_ros.core.metrics.flight import nees_series
from quad_ros.core.vehicle.model import derivative, rk4_step
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.params.files import load_profile

STILL_AIR = (0.0, 0.0, 0.0)

VEHICLE = VehicleParams()
DT = 0.01  # estimator period of the default profile, s
U0 = np.full(4, VEHICLE.hover_gamma)
ESTIMATOR_VALUES = load_profile("default", "estimator")
GPS_VALUES = load_profile("default", "gps")
IMU_VALUES = load_profile("default", "imu")
GYRO_VALUES = load_profile("default", "gyro")

R_POSITION = np.diag(np.square(GPS_VALUES["sigma_m"]))
R_ATTITUDE = np.eye(3) * IMU_VALUES["orientation_sigma_rad"] ** 2
R_FORCE = np.eye(3) * IMU_VALUES["specific_force_sigma_mps2"] ** 2
R_RATES = np.eye(3) * GYRO_VALUES["sigma_radps"] ** 2


def finite_difference_jacobians(x0, u0, step=1e-6):
    """A = ∂f/∂x, B = ∂f/∂γ of the nonlinear model by central differences."""
    x0 = np.asarray(x0, dtype=float)
    u0 = np.asarray(u0, dtype=float)
    A = np.zeros((12, 12))
    B = np.zeros((12, 4))
    for j in range(12):
        dx = np.zeros(12)
        dx[j] = step
        A[:, j] = (np.array(derivative(x0 + dx, u0, VEHICLE, STILL_AIR))
                   - np.array(derivative(x0 - dx, u0, VEHICLE, STILL_AIR))) / (2 * step)
    for j in range(4):
        du = np.zeros(4)
        du[j] = step
        B[:, j] = (np.array(derivative(x0, u0 + du, VEHICLE, STILL_AIR))
                   - np.array(derivative(x0, u0 - du, VEHICLE, STILL_AIR))) / (2 * step)
    return A, B


def zoh(A, B, dt):
    block = np.zeros((16, 16))
    block[:12, :12] = A
    block[:12, 12:] = B
    exponential = expm(block * dt)
    return exponential[:12, :12], exponential[:12, 12:]


A_HOVER, B_HOVER = finite_difference_jacobians(np.zeros(12), U0)
AD, BD = zoh(A_HOVER, B_HOVER, DT)
QC = process_noise_density(ESTIMATOR_VALUES)
_, Q = discrete_process_noise(A_HOVER, QC, DT)
P0 = initial_covariance(ESTIMATOR_VALUES)


def hand_update(x, P, y, C, R):
    """The textbook update with one matrix C: x⁺ = x⁻ + L(y − Cx⁻), P⁺ = (I − LC)P⁻."""
    L = P @ C.T @ np.linalg.inv(C @ P @ C.T + R)
    return x + L @ (y - C @ x), (np.eye(len(x)) - L @ C) @ P


def random_prior(seed):
    rng = np.random.default_rng(seed)
    root = rng.normal(size=(12, 12))
    return rng.normal(size=12) * 0.3, root @ root.T / 12 + 0.01 * np.eye(12)


def random_covariance(rng, size, scale):
    root = rng.normal(size=(size, size))
    return scale * (root @ root.T / size + 0.2 * np.eye(size))


def nees_of(x_true, x_est, P):
    """The package's NEES of one 12-state estimate."""
    return float(nees_series(np.asarray(x_true)[None], np.asarray(x_est)[None],
                             np.asarray(P)[None])[0])


def mean_nees_band(dof, runs, probability=0.95):
    """Band of the mean of `runs` NEES values of `dof` degrees of freedom."""
    tail = (1 - probability) / 2
    return chi2.ppf(tail, dof * runs) / runs, chi2.ppf(1 - tail, dof * runs) / runs


def accelerometer(x, gamma):
    """Specific force written from the physics, not through the model.

    f = [0, 0, kΣγ/m] − (k_d/m)Rᵀv + Rᵀ F_wind/m, in still air.
    """
    m = VEHICLE.mass_kg
    v = np.asarray(x[3:6], dtype=float)
    wind_force = -VEHICLE.wind_drag_factor * np.linalg.norm(v) * v  # still air: v_rel = −v
    rotation_t = np.array(rotation_matrix(*x[6:9])).T
    thrust = np.array([0.0, 0.0, VEHICLE.thrust_coefficient * np.sum(gamma) / m])
    return thrust + rotation_t @ (-(VEHICLE.linear_drag_nspm / m) * v + wind_force / m)


# --- building blocks -------------------------------------------------------------------


def test_measurement_matrix_is_position_attitude_rates_and_never_velocity():
    x = np.arange(12.0) + 1
    C = MEASUREMENT_MATRIX
    assert C.shape == (9, 12)
    np.testing.assert_array_equal(C @ x, np.r_[x[0:3], x[6:9], x[9:12]])
    assert not C[:, 3:6].any()
    np.testing.assert_array_equal(
        np.vstack([POSITION_ROWS, ATTITUDE_ROWS, RATE_ROWS]), C)


def test_van_loan_process_noise_equals_the_integral():
    dt = 0.1  # long enough for the cross terms to matter
    Ad, Qd = discrete_process_noise(A_HOVER, QC, dt)
    integral, _ = quad_vec(lambda t: expm(A_HOVER * t) @ QC @ expm(A_HOVER * t).T, 0.0, dt,
                           epsabs=1e-14)
    np.testing.assert_allclose(Ad, expm(A_HOVER * dt), atol=1e-12)
    np.testing.assert_allclose(Qd, integral, rtol=1e-9, atol=1e-14)
    # Velocity noise leaks into position. For v̇ = −a v + w, ṗ = v (a = k_d/m) the
    # cross term is σ²∫(1 − e^{−aτ})e^{−aτ}/a dτ (σ²dt²/2 without drag). The
    # attitude noise adds its own part through the tilt, so the closed form is
    # checked on the velocity noise alone (the attitude does not depend on v).
    velocity_only = np.zeros_like(QC)
    velocity_only[3:6, 3:6] = QC[3:6, 3:6]
    _, Qv = discrete_process_noise(A_HOVER, velocity_only, dt)
    a = VEHICLE.linear_drag_nspm / VEHICLE.mass_kg
    cross = ((1 - math.exp(-a * dt)) / a - (1 - math.exp(-2 * a * dt)) / (2 * a)) / a
    assert Qv[0, 3] == pytest.approx(QC[3, 3] * cross, rel=1e-9)
    assert Qd[0, 3] > Qv[0, 3]  # and the tilt's part adds to it
    assert np.all(np.linalg.eigvalsh(Qd) > 0)


def test_nees_known_value_and_wrapped_yaw():
    P = np.diag(np.full(12, 4.0))
    x_est = np.zeros(12)
    x_true = np.zeros(12)
    x_true[3] = 1.0
    assert nees_of(x_true, x_est, P) == pytest.approx(0.25)
    x_true[8], x_est[8] = math.pi - 0.01, -math.pi + 0.01  # 0.02 rad apart across ±π
    assert nees_of(x_true, x_est, P) == pytest.approx(0.25 + 0.02 ** 2 / 4)


def test_predict_is_the_discrete_model_with_clamped_inputs():
    x, P = random_prior(0)
    kf = HoverKalmanFilter(AD, BD, U0, Q, P, x, vehicle=VEHICLE)
    gamma = np.array([0.8, 0.7, 2.0, 0.6])  # 2.0 is above gamma_max = 1.5
    kf.predict(gamma)
    applied = np.array([0.8, 0.7, 1.5, 0.6])
    np.testing.assert_allclose(kf.x, AD @ x + BD @ (applied - U0), atol=1e-13)
    np.testing.assert_allclose(kf.P, AD @ P @ AD.T + Q, atol=1e-13)


def test_per_sensor_updates_equal_one_stacked_update():
    rng = np.random.default_rng(3)
    x, P = random_prior(1)
    blocks = [random_covariance(rng, 3, s) for s in (0.25, 1e-4, 2.5e-5)]
    R = np.zeros((9, 9))
    for i, block in enumerate(blocks):
        R[3 * i:3 * i + 3, 3 * i:3 * i + 3] = block
    y = MEASUREMENT_MATRIX @ x + rng.normal(scale=0.1, size=9)
    expected_x, expected_P = hand_update(x, P, y, MEASUREMENT_MATRIX, R)

    sequential = HoverKalmanFilter(AD, BD, U0, Q, P, x)
    sequential.update_position(y[0:3], blocks[0])
    sequential.update_attitude(y[3:6], blocks[1])
    sequential.update_rates(y[6:9], blocks[2].reshape(9))  # a ROS covariance field
    np.testing.assert_allclose(sequential.x, expected_x, atol=1e-10)
    np.testing.assert_allclose(sequential.P, expected_P, atol=1e-10)

    stacked = HoverKalmanFilter(AD, BD, U0, Q, P, x)
    stacked.update(y, MEASUREMENT_MATRIX, R)
    np.testing.assert_allclose(stacked.x, expected_x, atol=1e-10)
    np.testing.assert_allclose(stacked.P, expected_P, atol=1e-10)


def test_attitude_update_wraps_the_yaw_innovation():
    x, P = random_prior(2)
    x[8] = math.pi - 0.02
    measured = x[6:9] + np.array([0.001, -0.002, 0.03])
    measured[2] -= 2 * math.pi  # the AHRS reports yaw in [−π, π): −π + 0.01
    kf = HoverKalmanFilter(AD, BD, U0, Q, P, x)
    kf.update_attitude(measured, R_ATTITUDE)
    expected_x, expected_P = hand_update(x, P, x[6:9] + np.array([0.001, -0.002, 0.03]),
                                         ATTITUDE_ROWS, R_ATTITUDE)
    np.testing.assert_allclose(kf.x, expected_x, atol=1e-10)
    np.testing.assert_allclose(kf.P, expected_P, atol=1e-10)
    assert kf.x[8] > math.pi - 0.02  # moved towards +π, continuously, not by −2π


def test_specific_force_linearisation_matches_finite_differences():
    C_f, D_f, f_hover = hover_specific_force_model(VEHICLE)
    hover = np.zeros(12)
    np.testing.assert_allclose(accelerometer(hover, U0), f_hover, atol=1e-12)
    np.testing.assert_allclose(f_hover, [0, 0, VEHICLE.gravity_mps2])
    h = 1e-6
    for j in range(12):
        dx = np.zeros(12)
        dx[j] = h
        column = (accelerometer(hover + dx, U0) - accelerometer(hover - dx, U0)) / (2 * h)
        np.testing.assert_allclose(C_f[:, j], column, atol=1e-8, err_msg=f"column {j}")
    for j in range(4):
        du = np.zeros(4)
        du[j] = h
        column = (accelerometer(hover, U0 + du) - accelerometer(hover, U0 - du)) / (2 * h)
        np.testing.assert_allclose(D_f[:, j], column, atol=1e-8)
    drag = VEHICLE.linear_drag_nspm / VEHICLE.mass_kg
    np.testing.assert_allclose(np.diag(C_f[:, 3:6]), [-drag] * 3)
    # The EKF's Jacobian at hover (zero speed) is the same matrix.
    np.testing.assert_allclose(specific_force_jacobian(hover, U0, VEHICLE), C_f, atol=1e-15)


@pytest.mark.parametrize("seed", range(3))
def test_nonlinear_specific_force_and_its_jacobian(seed):
    rng = np.random.default_rng(seed)
    x = np.r_[rng.normal(size=3), rng.uniform(-2, 2, 3), rng.uniform(-0.5, 0.5, 3),
              rng.normal(size=3)]
    gamma = U0 + rng.uniform(-0.2, 0.2, 4)
    # The model's p̈ rotated into the body frame equals the physics written out.
    np.testing.assert_allclose(specific_force(x, gamma, VEHICLE), accelerometer(x, gamma),
                               atol=1e-12)
    h = 1e-5
    expected = np.zeros((3, 12))
    for j in range(12):
        dx = np.zeros(12)
        dx[j] = h
        expected[:, j] = (accelerometer(x + dx, gamma) - accelerometer(x - dx, gamma)) / (2 * h)
    np.testing.assert_allclose(specific_force_jacobian(x, gamma, VEHICLE), expected, atol=1e-7)


def test_specific_force_update_is_the_hand_written_update():
    x, P = random_prior(4)
    gamma = U0 + np.array([0.05, -0.02, 0.01, 0.03])
    f = np.array([0.1, -0.2, 9.9])
    drag = VEHICLE.linear_drag_nspm / VEHICLE.mass_kg
    C_f = np.zeros((3, 12))
    C_f[:, 3:6] = -drag * np.eye(3)
    offset = np.array([0, 0, VEHICLE.gravity_mps2
                       + VEHICLE.thrust_coefficient / VEHICLE.mass_kg * np.sum(gamma - U0)])
    # f − offset = C_f x + v is a linear measurement of the velocity.
    expected_x, expected_P = hand_update(x, P, f - offset, C_f, R_FORCE)
    kf = HoverKalmanFilter(AD, BD, U0, Q, P, x, vehicle=VEHICLE)
    kf.update_specific_force(f, gamma, R_FORCE)
    np.testing.assert_allclose(kf.x, expected_x, atol=1e-10)
    np.testing.assert_allclose(kf.P, expected_P, atol=1e-10)


def filterpy_reference(x, P):
    """filterpy's KalmanFilter on the hover model: the independent reference."""
    ref = KalmanFilter(dim_x=12, dim_z=9, dim_u=4)
    ref.F, ref.B, ref.Q = AD.copy(), BD.copy(), Q.copy()
    ref.x, ref.P = np.array(x, dtype=float)[:, None], np.array(P, dtype=float)
    return ref


def assert_same_estimate(kf, ref):
    scale = np.abs(ref.P).max()
    np.testing.assert_allclose(kf.x, ref.x[:, 0], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(kf.P, ref.P, rtol=1e-9, atol=1e-12 * scale)


@pytest.mark.parametrize("seed", range(3))
def test_filter_is_filterpy_on_a_random_sequence(seed):
    # Predicts and every kind of update in random order, with full (correlated)
    # measurement covariances, the yaw near ±π and inputs beyond the limits.
    rng = np.random.default_rng(100 + seed)
    x, P = random_prior(seed)
    x[8] = math.pi - 0.05
    kf = HoverKalmanFilter(AD, BD, U0, Q, P, x, vehicle=VEHICLE)
    ref = filterpy_reference(x, P)
    C_f, D_f, f_hover = hover_specific_force_model(VEHICLE)
    for _ in range(300):
        kind = rng.integers(6)
        R = random_covariance(rng, 3, float(rng.choice([0.25, 1e-4, 2.5e-5, 1.0])))
        if kind == 0:
            gamma = rng.uniform(-0.2, 1.8, 4)
            kf.predict(gamma)
            ref.predict(u=(np.clip(gamma, 0.0, 1.5) - U0)[:, None])
        elif kind in (1, 2):
            update, rows = ((kf.update_position, POSITION_ROWS),
                            (kf.update_rates, RATE_ROWS))[kind - 1]
            z = rows @ ref.x[:, 0] + rng.normal(scale=0.3, size=3)
            update(z, R.reshape(9))  # a ROS covariance field
            ref.update(z[:, None], R=R, H=rows)
        elif kind == 3:
            # Reported in (−π, π] as an AHRS does; the innovation is the wrapped difference.
            innovation = rng.normal(scale=0.05, size=3)
            z = wrap_angle(ref.x[6:9, 0] + innovation)
            kf.update_attitude(z, R)
            ref.update((ref.x[6:9, 0] + wrap_angle(z - ref.x[6:9, 0]))[:, None], R=R,
                       H=ATTITUDE_ROWS)
        elif kind == 4:
            gamma = rng.uniform(0.5, 1.0, 4)
            f = f_hover + rng.normal(scale=0.2, size=3)
            kf.update_specific_force(f, gamma, R)
            ref.update((f - D_f @ (gamma - U0) - f_hover)[:, None], R=R, H=C_f)
        else:
            R9 = random_covariance(rng, 9, 0.01)
            z = MEASUREMENT_MATRIX @ ref.x[:, 0] + rng.normal(scale=0.1, size=9)
            kf.update(z, MEASUREMENT_MATRIX, R9)
            ref.update(z[:, None], R=R9, H=MEASUREMENT_MATRIX)
        assert_same_estimate(kf, ref)
        if kind:
            assert kf.last_nis == pytest.approx((ref.y.T @ ref.SI @ ref.y).item(), rel=1e-9)
    assert abs(kf.x[8]) > 2.0  # the yaw stayed near ±π: the wrap was exercised


def test_ekf_updates_are_filterpy_updates():
    # The EKF shares the measurement updates; its specific force uses the
    # nonlinear h with its Jacobian at the estimate: z = y + H x⁻ for filterpy.
    rng = np.random.default_rng(7)
    x, P = random_prior(6)
    x[3:6] = [1.0, -0.5, 0.3]
    ekf = ExtendedKalmanFilter(VEHICLE, DT, Q, P, x)
    ref = filterpy_reference(x, P)
    for step in range(60):
        gamma = U0 + rng.uniform(-0.1, 0.1, 4)
        prior = ref.x[:, 0].copy()
        H = specific_force_jacobian(prior, gamma, VEHICLE)
        f = specific_force(prior, gamma, VEHICLE) + rng.normal(scale=0.05, size=3)
        ekf.update_specific_force(f, gamma, R_FORCE)
        ref.update((f - specific_force(prior, gamma, VEHICLE) + H @ prior)[:, None],
                   R=R_FORCE, H=H)
        z = ref.x[0:3, 0] + rng.normal(scale=0.5, size=3)
        ekf.update_position(z, R_POSITION)
        ref.update(z[:, None], R=R_POSITION, H=POSITION_ROWS)
        assert_same_estimate(ekf, ref)


def test_an_innovation_covariance_that_is_not_positive_definite_skips_the_update():
    x, P = random_prior(8)
    P[0:3, :] = P[:, 0:3] = 0.0  # position known exactly, and no measurement noise
    kf = HoverKalmanFilter(AD, BD, U0, Q, P, x)
    assert kf.update_position(x[0:3] + 1.0, np.zeros((3, 3))) == INVALID_COVARIANCE
    # S = R of a variance that is negative along (1, −1, 0) though each diagonal is 1.
    indefinite = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    indefinite[0][1] = indefinite[1][0] = 1.5
    assert kf.update_position(x[0:3] + 1.0, indefinite) == INVALID_COVARIANCE
    assert math.isnan(kf.last_nis)
    nine = HoverKalmanFilter(AD, BD, U0, Q, P, x)  # the generic update: 9 rows
    assert nine.update(MEASUREMENT_MATRIX @ x, MEASUREMENT_MATRIX,
                       np.zeros((9, 9))) == INVALID_COVARIANCE
    for f in (kf, nine):
        np.testing.assert_array_equal(f.x, x)
        np.testing.assert_array_equal(f.P, P)


def test_bad_measurements_raise_and_leave_the_state_alone():
    x, P = random_prior(5)
    kf = HoverKalmanFilter(AD, BD, U0, Q, P, x)
    with pytest.raises(ValueError, match="finite"):
        kf.update_position([0.0, math.nan, 1.0], R_POSITION)
    with pytest.raises(ValueError, match="3 finite"):
        kf.update_rates([0.0, 1.0], R_RATES)
    with pytest.raises(ValueError, match="unknown"):  # REP-145: element 0 = −1
        kf.update_attitude([0.0, 0.0, 0.0], [-1.0, 0, 0, 0, 0, 0, 0, 0, 0])
    with pytest.raises(ValueError, match="finite"):
        kf.predict([0.7, 0.7, math.inf, 0.7])
    np.testing.assert_array_equal(kf.x, x)
    np.testing.assert_array_equal(kf.P, P)


def test_argument_checks_reject_exactly_the_non_finite():
    # The checks sum the elements first; a sum that overflows is not an error.
    huge = [1e308, 1e308, 1.0]
    np.testing.assert_array_equal(finite_vector(huge, 3, "z"), huge)
    assert finite_covariance(np.diag(huge), 3).shape == (3, 3)
    for bad in ([1e308, 1e308, math.inf], [math.inf, -math.inf, 0.0], [0.0, math.nan, 0.0]):
        with pytest.raises(ValueError, match="finite"):
            finite_vector(bad, 3, "z")
        with pytest.raises(ValueError, match="finite"):
            finite_covariance(np.diag(bad), 3)


def test_estimate_stays_above_the_ground():
    x = np.zeros(12)
    clamped = HoverKalmanFilter(AD, BD, U0, Q, P0, x, vehicle=VEHICLE, clamp_to_ground=True)
    free = HoverKalmanFilter(AD, BD, U0, Q, P0, x, vehicle=VEHICLE)
    for _ in range(20):  # rotors off on the ground
        clamped.predict(np.zeros(4))
        free.predict(np.zeros(4))
    assert free.x[2] < -0.01 and free.x[5] < -0.1
    assert clamped.x[2] == 0.0 and clamped.x[5] == 0.0


# --- ground contact ---------------------------------------------------------------------------

HELD = [2, 3, 4, 5, 6, 7, 9, 10, 11]  # height, velocity, roll, pitch, rates
GROUND_HEIGHT_M = 0.1
WEIGHT_GAMMA = VEHICLE.mass_kg * VEHICLE.gravity_mps2 / VEHICLE.thrust_coefficient / 4


def ground_aware(kind, x0, P=P0):
    if kind == "kf":
        return HoverKalmanFilter(AD, BD, U0, Q, P, x0, vehicle=VEHICLE, clamp_to_ground=True,
                                     ground_height_m=GROUND_HEIGHT_M)
    return ExtendedKalmanFilter(VEHICLE, DT, Q, P, x0, clamp_to_ground=True,
                                    ground_height_m=GROUND_HEIGHT_M)


@pytest.mark.parametrize("kind", ["kf", "ekf"])
def test_on_the_ground_the_filter_holds_the_rest_until_the_thrust_exceeds_the_weight(kind):
    # Starting on the ground (the prior's height is 0), with rotors that do not lift
    # the vehicle, the plant holds it at rest: so does the filter.
    x0 = np.r_[1.0, 2.0, 0.0, 0.3, 0.0, -0.2, 0.05, -0.05, 0.4, 0.1, 0.1, 0.1]
    f = ground_aware(kind, x0)
    assert f.on_ground
    for _ in range(50):
        f.predict(np.full(4, 0.99 * WEIGHT_GAMMA))
    x, P = f.x, f.P
    assert f.on_ground and np.all(x[HELD] == 0.0)
    np.testing.assert_array_equal(x[[0, 1, 8]], x0[[0, 1, 8]])
    # The held states are known to one period's process noise, the rest grows with it.
    np.testing.assert_allclose(P[np.ix_(HELD, HELD)], Q[np.ix_(HELD, HELD)], rtol=1e-12)
    np.testing.assert_allclose(P[0, 0], P0[0, 0] + 50 * Q[0, 0], rtol=1e-9)
    # A thrust above the weight lifts it: the flight model from there.
    gamma = np.full(4, 1.01 * WEIGHT_GAMMA)
    f.predict(gamma)
    assert not f.on_ground
    if kind == "kf":
        np.testing.assert_allclose(f.x, AD @ x + BD @ (gamma - U0), atol=1e-12)
    assert f.x[5] > 0.0  # climbing


@pytest.mark.parametrize("kind", ["kf", "ekf"])
def test_idle_rotors_near_the_ground_mean_landed_and_high_up_a_fall(kind):
    near = ground_aware(kind, np.r_[0.0, 0.0, 0.05, 0.0, 0.0, -0.1, np.zeros(6)])
    high = ground_aware(kind, np.r_[0.0, 0.0, 2.0, np.zeros(9)])
    assert not near.on_ground and not high.on_ground
    for f in (near, high):
        f.predict(np.full(4, WEIGHT_GAMMA))  # not idle: nothing changes
        assert not f.on_ground
        f.predict(np.zeros(4))
    assert near.on_ground and near.x[2] == 0.0 and near.x[5] == 0.0
    assert not high.on_ground and high.x[5] < -0.09  # falling at g
    off = HoverKalmanFilter(AD, BD, U0, Q, P0, np.zeros(12), vehicle=VEHICLE)
    assert not off.on_ground  # without ground_height_m the filter always assumes flight


@pytest.mark.parametrize("kind", ["kf", "ekf"])
def test_at_rest_the_accelerometer_reads_the_grounds_support(kind):
    # Rotors idle: in flight the model would predict no specific force at all; at
    # rest the accelerometer reads g, up.
    gate = gate_threshold(5.0, 3)
    resting = HoverKalmanFilter(AD, BD, U0, Q, P0, np.zeros(12), vehicle=VEHICLE,
                                ground_height_m=GROUND_HEIGHT_M) \
        if kind == "kf" else ExtendedKalmanFilter(VEHICLE, DT, Q, P0, np.zeros(12),
                                                  ground_height_m=GROUND_HEIGHT_M)
    flying = HoverKalmanFilter(AD, BD, U0, Q, P0, np.zeros(12), vehicle=VEHICLE)
    resting.predict(np.zeros(4))
    flying.predict(np.zeros(4))
    reading = np.array([0.01, -0.02, VEHICLE.gravity_mps2 + 0.03])
    # h = g·[−θ, φ, 1] at level: S = R + g²·[[P_θθ, −P_θφ, 0], [−P_φθ, P_φφ, 0], [0, 0, 0]].
    P = resting.P
    S = R_FORCE + 9.8 ** 2 * np.array([[P[7, 7], -P[7, 6], 0], [-P[6, 7], P[6, 6], 0], [0, 0, 0]])
    innovation = reading - [0, 0, VEHICLE.gravity_mps2]
    assert resting.update_specific_force(reading, np.zeros(4), R_FORCE, gate) == ACCEPTED
    assert resting.last_nis == pytest.approx(float(innovation @ np.linalg.solve(S, innovation)),
                                             rel=1e-9)
    assert flying.update_specific_force(reading, np.zeros(4), R_FORCE, gate) == INNOVATION


def test_resting_specific_force_jacobian_matches_finite_differences():
    x = np.r_[np.zeros(6), 0.3, -0.2, 1.0, np.zeros(3)]
    jacobian = resting_specific_force_jacobian(x, VEHICLE)
    for i in range(12):
        step = np.zeros(12)
        step[i] = 1e-6
        column = (resting_specific_force(x + step, VEHICLE)
                  - resting_specific_force(x - step, VEHICLE)) / 2e-6
        np.testing.assert_allclose(jacobian[:, i], column, atol=1e-8)
    level = resting_specific_force(np.zeros(12), VEHICLE)
    np.testing.assert_array_equal(level, [0.0, 0.0, VEHICLE.gravity_mps2])


# --- consistency on the linear system -------------------------------------------------------

RUNS = 40
STEPS = 300  # 3 s at 100 Hz
GPS_EVERY = 10  # GPS at 10 Hz, IMU and gyro at every 100 Hz step


def input_profile(k):
    """Known inputs around hover: a small climb and a roll/pitch doublet."""
    t = k * DT
    return U0 + np.array([0.02 * math.sin(2 * t), 0.01, -0.02 * math.sin(2 * t),
                          0.01 * math.cos(3 * t)])


def run_linear_monte_carlo(use_specific_force, seed=10):
    """Truth from the same Ad, Bd with process noise from Q; multi-rate noisy measurements."""
    rng = np.random.default_rng(seed)
    C_f, D_f, f_hover = hover_specific_force_model(VEHICLE)
    noise_root = np.linalg.cholesky(Q)
    roots = {name: np.linalg.cholesky(R) for name, R in
             (("p", R_POSITION), ("a", R_ATTITUDE), ("w", R_RATES), ("f", R_FORCE))}
    prior = np.r_[0, 0, 5, np.zeros(9)]
    nees = np.empty((RUNS, STEPS))
    velocity_nees = np.empty((RUNS, STEPS))
    velocity_error = np.empty((RUNS, STEPS, 3))
    for run in range(RUNS):
        truth = prior + np.linalg.cholesky(P0) @ rng.standard_normal(12)
        kf = HoverKalmanFilter(AD, BD, U0, Q, P0, prior, vehicle=VEHICLE)
        for k in range(STEPS):
            gamma = input_profile(k)
            truth = AD @ truth + BD @ (gamma - U0) + noise_root @ rng.standard_normal(12)
            kf.predict(gamma)
            if (k + 1) % GPS_EVERY == 0:
                kf.update_position(truth[0:3] + roots["p"] @ rng.standard_normal(3), R_POSITION)
            kf.update_attitude(truth[6:9] + roots["a"] @ rng.standard_normal(3), R_ATTITUDE)
            kf.update_rates(truth[9:12] + roots["w"] @ rng.standard_normal(3), R_RATES)
            if use_specific_force:
                f = C_f @ truth + D_f @ (gamma - U0) + f_hover + roots["f"] @ rng.standard_normal(3)
                kf.update_specific_force(f, gamma, R_FORCE)
            x, P = kf.x, kf.P
            nees[run, k] = nees_of(truth, x, P)
            error = truth[3:6] - x[3:6]
            velocity_error[run, k] = error
            velocity_nees[run, k] = error @ np.linalg.solve(P[3:6, 3:6], error)
    return nees, velocity_nees, velocity_error


@pytest.fixture(scope="module")
def linear_runs():
    return {flag: run_linear_monte_carlo(flag) for flag in (False, True)}


@pytest.mark.parametrize("use_specific_force", [False, True])
def test_linear_filter_nees_is_in_the_chi_square_band(linear_runs, use_specific_force):
    nees, _, _ = linear_runs[use_specific_force]
    low, high = mean_nees_band(12, RUNS)  # [10.53, 13.56] for 40 runs
    mean_per_step = nees.mean(axis=0)
    inside = np.mean((mean_per_step >= low) & (mean_per_step <= high))
    assert inside >= 0.85, f"only {inside:.0%} of the steps in [{low:.2f}, {high:.2f}]"
    assert low <= mean_per_step[-1] <= high
    # Averaged over all steps, a consistent filter gives 12 (steps are correlated:
    # the tolerance is a few standard errors of the per-step mean, 0.77).
    assert abs(nees.mean() - 12.0) < 1.2


@pytest.mark.parametrize("use_specific_force", [False, True])
def test_unmeasured_velocity_converges_and_is_consistent(linear_runs, use_specific_force):
    _, velocity_nees, velocity_error = linear_runs[use_specific_force]
    rms = np.sqrt(np.mean(velocity_error ** 2, axis=(0, 2)))
    assert rms[-1] < 0.5 * rms[0]
    assert rms[-1] < 0.3 * ESTIMATOR_VALUES["initial_sigma.velocity_mps"]
    low, high = mean_nees_band(3, RUNS)
    assert low <= velocity_nees[:, -1].mean() <= high
    mean_per_step = velocity_nees.mean(axis=0)
    assert np.mean((mean_per_step >= low) & (mean_per_step <= high)) >= 0.85


def test_specific_force_sharpens_the_velocity(linear_runs):
    def final_rms(flag):
        error = linear_runs[flag][2][:, -50:]
        return np.sqrt(np.mean(error ** 2))

    assert final_rms(True) < 0.6 * final_rms(False)


# --- the EKF on the nonlinear model --------------------------------------------------------

EKF_RUNS = 12
EKF_STEPS = 300
PHYSICS_PER_STEP = 5  # truth at 500 Hz


def manoeuvre(k):
    """Climb, then a pitch doublet (γ2 − γ4) and a roll doublet (γ1 − γ3).

    With the initial spread of P0 (0.1 rad, 0.1 rad/s) the runs reach tilts of
    0.4 to 1 rad: far from the hover point, where linearisation error shows.
    """
    t = k * DT
    gamma = U0 + 0.02
    pitch = 0.4 if 0.5 <= t < 1.5 else -0.4 if 1.5 <= t < 2.5 else 0.0
    roll = 0.2 if 1.0 <= t < 1.5 else -0.2 if 1.5 <= t < 2.0 else 0.0
    gamma += np.array([roll, pitch, -roll, -pitch]) / 2
    return gamma


def run_nonlinear_monte_carlo(seed=20):
    """Yawed at 1.2 rad and moving: the nonlinear truth with process noise drawn from Q."""
    rng = np.random.default_rng(seed)
    noise_root = np.linalg.cholesky(Q)
    roots = {name: np.linalg.cholesky(R) for name, R in
             (("p", R_POSITION), ("a", R_ATTITUDE), ("w", R_RATES), ("f", R_FORCE))}
    start = np.r_[0, 0, 5, 0.5, -0.3, 0.2, 0.0, 0.0, 1.2, 0, 0, 0]
    ekf_nees = np.empty((EKF_RUNS, EKF_STEPS))
    kf_nees = np.empty((EKF_RUNS, EKF_STEPS))
    attitude_peak = 0.0
    for run in range(EKF_RUNS):
        truth = start + np.linalg.cholesky(P0) @ rng.standard_normal(12)
        filters = (ExtendedKalmanFilter(VEHICLE, DT, Q, P0, start),
                   HoverKalmanFilter(AD, BD, U0, Q, P0, start, vehicle=VEHICLE))
        for k in range(EKF_STEPS):
            gamma = manoeuvre(k)
            for _ in range(PHYSICS_PER_STEP):
                truth = np.array(rk4_step(lambda x, u, w: derivative(x, u, VEHICLE, w),
                                          truth.tolist(), gamma.tolist(), DT / PHYSICS_PER_STEP,
                                          STILL_AIR))
            truth = truth + noise_root @ rng.standard_normal(12)
            attitude_peak = max(attitude_peak, float(np.max(np.abs(truth[6:8]))))
            measurements = [
                ("attitude", truth[6:9] + roots["a"] @ rng.standard_normal(3), R_ATTITUDE),
                ("rates", truth[9:12] + roots["w"] @ rng.standard_normal(3), R_RATES),
                ("force", accelerometer(truth, gamma) + roots["f"] @ rng.standard_normal(3),
                 R_FORCE),
            ]
            if (k + 1) % GPS_EVERY == 0:
                measurements.append(("position", truth[0:3] + roots["p"] @ rng.standard_normal(3),
                                     R_POSITION))
            for f in filters:
                f.predict(gamma)
                for name, z, R in measurements:
                    if name == "force":
                        f.update_specific_force(z, gamma, R)
                    else:
                        getattr(f, f"update_{name}")(z, R)
            ekf_nees[run, k] = nees_of(truth, filters[0].x, filters[0].P)
            kf_nees[run, k] = nees_of(truth, filters[1].x, filters[1].P)
    return ekf_nees, kf_nees, attitude_peak


@pytest.fixture(scope="module")
def nonlinear_runs():
    return run_nonlinear_monte_carlo()


def test_ekf_is_consistent_through_a_yawed_manoeuvre(nonlinear_runs):
    ekf_nees, _, attitude_peak = nonlinear_runs
    assert attitude_peak > 0.3  # the runs do leave the hover point
    low, high = mean_nees_band(12, EKF_RUNS)  # [9.4, 14.9] for 12 runs
    mean_per_step = ekf_nees.mean(axis=0)
    inside = np.mean((mean_per_step >= low) & (mean_per_step <= high))
    assert inside >= 0.8, f"only {inside:.0%} of the steps in [{low:.2f}, {high:.2f}]"
    assert abs(ekf_nees.mean() - 12.0) < 1.5


def test_hover_filter_is_not_consistent_there(nonlinear_runs):
    # At a yaw of 1.2 rad the hover model sends the pitch acceleration along x,
    # the vehicle goes mostly along y: the linear filter's NEES leaves the band.
    ekf_nees, kf_nees, _ = nonlinear_runs
    _, high = mean_nees_band(12, EKF_RUNS)
    assert kf_nees[:, -100:].mean() > 3 * high
    assert kf_nees.mean() > 3 * ekf_nees.mean()


def test_ekf_predict_is_the_model_step_and_the_exponential_jacobian():
    x = np.r_[1, 2, 3, 0.4, -0.2, 0.1, 0.1, -0.05, 0.7, 0.2, -0.1, 0.3]
    gamma = U0 + np.array([0.03, -0.01, 0.02, 0.0])
    ekf = ExtendedKalmanFilter(VEHICLE, DT, Q, P0, x)
    ekf.predict(gamma)
    A, _ = finite_difference_jacobians(x, gamma)
    F = expm(A * DT)
    expected_x = rk4_step(lambda s, u, w: derivative(s, u, VEHICLE, w), x.tolist(), gamma.tolist(),
                          DT, STILL_AIR)
    np.testing.assert_allclose(ekf.x, expected_x, atol=1e-14)
    np.testing.assert_allclose(ekf.P, F @ P0 @ F.T + Q, atol=1e-8)


# --- from parameters -----------------------------------------------------------------------


def test_default_profile_builds_the_hover_filter():
    start = np.r_[0, 0, 5, np.zeros(9)]
    kf = estimator_from_params(VEHICLE, ESTIMATOR_VALUES, DT, start)
    assert isinstance(kf, HoverKalmanFilter)
    np.testing.assert_allclose(kf.Q, Q, rtol=1e-6, atol=1e-14)
    sigmas = [ESTIMATOR_VALUES[f"initial_sigma.{key}"] for key in INITIAL_SIGMA_KEYS]
    np.testing.assert_allclose(np.sqrt(np.diag(kf.P))[[0, 3, 6, 9]], sigmas)
    np.testing.assert_array_equal(kf.x, start)
    gamma = input_profile(7)
    kf.predict(gamma)
    np.testing.assert_allclose(kf.x, AD @ start + BD @ (gamma - U0), atol=1e-9)

    ekf = estimator_from_params(VEHICLE, {**ESTIMATOR_VALUES, "filter": "ekf"}, DT, start)
    assert isinstance(ekf, ExtendedKalmanFilter)
    np.testing.assert_allclose(ekf.Q, Q, rtol=1e-6, atol=1e-14)


@pytest.mark.parametrize("key, value", [
    ("filter", "ukf"),
    ("use_specific_force", "yes"),
    ("clamp_to_ground", 1),
    ("process_sigma.velocity_mps2", -0.1),
    ("process_sigma.rate_radps2", float("nan")),
    ("initial_sigma.position_m", 0.0),
    ("initial_sigma.attitude_rad", None),  # missing
    ("ground_contact.enabled", "yes"),
    ("ground_contact.height_m", -0.1),
])
@pytest.mark.parametrize("kind", ["kf", "ekf"])
def test_bad_parameters_raise_naming_the_key(key, value, kind):
    values = {**ESTIMATOR_VALUES, "filter": kind}
    if value is None:
        del values[key]
    else:
        values[key] = value
    with pytest.raises(ParameterError, match=key.replace(".", r"\.")):
        estimator_config(values)  # the filter, and what it fuses


def test_bad_period_and_initial_state_raise():
    with pytest.raises(ParameterError, match="dt_s"):
        estimator_from_params(VEHICLE, ESTIMATOR_VALUES, 0.0, np.zeros(12))
    with pytest.raises(ParameterError, match="initial_state"):
        estimator_from_params(VEHICLE, ESTIMATOR_VALUES, DT, np.zeros(11))
