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

"""Tests of the linearisation (Q2): trim, analytic Jacobians, the linear plant model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_ros.core.vehicle.linearize import (LinearModel, hover_jacobians, hover_trim, jacobians,
                                             linear_dynamics)
from quad_ros.core.vehicle.model import Quadcopter, derivative, rk4_step
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.params.files import load_profile

DT = 1e-3
#: Central-difference step; truncation ~h²·f''' and rounding ~1e-16·|f|/h, both < 1e-8 here.
FD_STEP = 1e-6
FD_TOLERANCE = 1e-7


@pytest.fixture(scope="module")
def params() -> VehicleParams:
    """The vehicle of the default parameter file."""
    return VehicleParams.from_params(load_profile("default"))


def finite_difference_jacobians(params, x0, u0, wind):
    """``∂f/∂x`` and ``∂f/∂γ`` of the nonlinear model by central differences."""
    def f(x, u):
        return np.array(derivative(list(x), list(u), params, wind))

    A = np.zeros((12, 12))
    B = np.zeros((12, 4))
    for j in range(12):
        e = np.zeros(12)
        e[j] = FD_STEP
        A[:, j] = (f(x0 + e, u0) - f(x0 - e, u0)) / (2 * FD_STEP)
    for j in range(4):
        e = np.zeros(4)
        e[j] = FD_STEP
        B[:, j] = (f(x0, u0 + e) - f(x0, u0 - e)) / (2 * FD_STEP)
    return A, B


def test_hover_trim(params):
    x0, u0 = hover_trim(params, (1.0, 2.0, 5.0), yaw_rad=0.4)
    assert x0.shape == (12,) and u0.shape == (4,)
    np.testing.assert_array_equal(x0, [1, 2, 5, 0, 0, 0, 0, 0, 0.4, 0, 0, 0])
    # γ_i = mg/(4k) = 0.3·9.8/4, not the seed's 0 (docs/model.md, "Corrections to the
    # source", 1).
    np.testing.assert_allclose(u0, [0.735] * 4, rtol=1e-15)
    assert np.max(np.abs(derivative(x0, u0, params))) < 1e-14


def test_hover_jacobians_match_finite_differences(params):
    x0, u0 = hover_trim(params, (0.0, 0.0, 5.0))
    A, B = jacobians(params, x0, u0)
    A_fd, B_fd = finite_difference_jacobians(params, x0, u0, (0.0, 0.0, 0.0))
    np.testing.assert_allclose(A, A_fd, atol=FD_TOLERANCE)
    np.testing.assert_allclose(B, B_fd, atol=FD_TOLERANCE)


@pytest.mark.parametrize("seed", range(6))
def test_jacobians_match_finite_differences_away_from_hover(params, seed):
    rng = np.random.default_rng(seed)
    x0 = np.concatenate([rng.uniform(-5, 5, 3), rng.uniform(-2, 2, 3),
                         rng.uniform(-0.7, 0.7, 2), rng.uniform(-math.pi, math.pi, 1),
                         rng.uniform(-1.5, 1.5, 3)])
    u0 = rng.uniform(0.2, 1.4, 4)
    wind = tuple(rng.uniform(-3, 3, 3))
    A, B = jacobians(params, x0, u0, wind)
    A_fd, B_fd = finite_difference_jacobians(params, x0, u0, wind)
    np.testing.assert_allclose(A, A_fd, atol=FD_TOLERANCE)
    np.testing.assert_allclose(B, B_fd, atol=FD_TOLERANCE)
    # Every term family is exercised: thrust tilt, Euler kinematics, gyroscopic, wind.
    assert np.all(A[3:6, 6:8] != 0.0) and np.all(A[6:9, 6] != 0.0)
    assert A[9, 10] != 0.0 and A[3, 4] != 0.0


def test_hover_a_has_the_seed_structure(params):
    A, B = hover_jacobians(params)
    g, kd_m = 9.8, 0.2 / 0.3
    expected = np.zeros((12, 12))
    expected[0:3, 3:6] = np.eye(3)
    expected[3:6, 3:6] = -kd_m * np.eye(3)
    expected[3:6, 6:9] = [[0, g, 0], [-g, 0, 0], [0, 0, 0]]
    expected[6:9, 9:12] = np.eye(3)
    np.testing.assert_allclose(A, expected, atol=1e-15)
    # B from the thrust and the torque map τ = [Lk(γ1−γ3), Lk(γ2−γ4), b(γ1−γ2+γ3−γ4)].
    expected_b = np.zeros((12, 4))
    expected_b[5, :] = 1.0 / 0.3
    expected_b[9, :] = [0.25, 0, -0.25, 0]
    expected_b[10, :] = [0, 0.25, 0, -0.25]
    expected_b[11, :] = [0.5, -0.5, 0.5, -0.5]
    np.testing.assert_allclose(B, expected_b, atol=1e-15)


def test_hover_tilt_coupling_turns_with_yaw(params):
    psi = 0.9
    A, _ = hover_jacobians(params, yaw_rad=psi)
    g = 9.8
    c, s = math.cos(psi), math.sin(psi)
    np.testing.assert_allclose(A[3:6, 6:9], [[g * s, g * c, 0], [-g * c, g * s, 0], [0, 0, 0]],
                               atol=1e-14)


def test_linear_model_equals_its_matrices(params):
    rng = np.random.default_rng(21)
    x0 = np.concatenate([[1, 2, 3], rng.uniform(-1, 1, 3), rng.uniform(-0.4, 0.4, 3),
                         rng.uniform(-1, 1, 3)])
    u0 = rng.uniform(0.5, 1.0, 4)
    model = linear_dynamics(params, x0, u0)
    A, B = jacobians(params, x0, u0)
    f0 = np.array(derivative(x0, u0, params))
    for _ in range(10):
        x = x0 + rng.normal(0, 0.3, 12)
        u = u0 + rng.normal(0, 0.1, 4)
        expected = f0 + A @ (x - x0) + B @ (u - u0)
        np.testing.assert_allclose(model(list(x), list(u), (0.0, 0.0, 0.0)), expected, atol=1e-12)


def test_linear_model_wind_is_the_drag_at_trim_velocity(params):
    model = LinearModel(params)
    x0, u0 = hover_trim(params)
    wind = (1.5, -0.5, 0.2)
    calm = np.array(model(list(x0), list(u0)))
    windy = np.array(model(list(x0), list(u0), wind))
    w = np.array(wind)
    force = 0.5 * 1.225 * 0.08 * 0.1 * np.linalg.norm(w) * w
    np.testing.assert_allclose(windy - calm, np.r_[0, 0, 0, force / 0.3, 0, 0, 0, 0, 0, 0],
                               atol=1e-15)
    # At the operating point it is the nonlinear model's wind force exactly.
    np.testing.assert_allclose(windy, derivative(list(x0), list(u0), params, wind), atol=1e-15)


def test_linear_model_error_is_second_order(params):
    # ‖f(x0 + εd) − f_lin(x0 + εd)‖ = O(ε²): halving ε divides it by about 4.
    x0, u0 = hover_trim(params, (0, 0, 5))
    model = linear_dynamics(params, x0, u0)
    rng = np.random.default_rng(2)
    dx, du = rng.normal(size=12), rng.normal(size=4)

    def gap(eps):
        x, u = list(x0 + eps * dx), list(u0 + eps * du)
        return np.linalg.norm(np.array(derivative(x, u, params)) - model(x, u))

    for eps in (0.1, 0.01):
        assert 3.5 < gap(eps) / gap(eps / 2) < 4.5
    assert gap(1e-3) < 1e-4


def fly_both(params, gamma_error, seconds):
    """Nonlinear and linear states after ``seconds`` from hover at 5 m, with γ1 off by the error."""
    x0, u0 = hover_trim(params, (0.0, 0.0, 5.0))
    gamma = list(u0)
    gamma[0] += gamma_error
    nonlinear = Quadcopter(params, x0)
    linear = Quadcopter(params, x0, dynamics=linear_dynamics(params, x0, u0))
    for _ in range(round(seconds / DT)):
        a = nonlinear.step(gamma, DT)
        b = linear.step(gamma, DT)
    return np.array(a), np.array(b), x0


def test_linear_plant_holds_hover(params):
    x0, u0 = hover_trim(params, (0.0, 0.0, 5.0), yaw_rad=0.3)
    quad = Quadcopter(params, x0, dynamics=linear_dynamics(params, x0, u0))
    for _ in range(1000):
        x = quad.step(list(u0), DT)
    np.testing.assert_allclose(x, x0, atol=1e-12)


def test_linear_and_nonlinear_agree_for_small_error_and_part_for_large(params):
    # Q2: an error of 0.01 and of 0.5 on γ1, 3 s from hover. The relative gap is
    # ‖x_nl − x_lin‖ / ‖x_nl − x0‖ (measured 0.45 % and 23 %).
    nl, lin, x0 = fly_both(params, 0.01, 3.0)
    small_gap = np.linalg.norm(nl - lin) / np.linalg.norm(nl - x0)
    nl, lin, x0 = fly_both(params, 0.5, 3.0)
    large_gap = np.linalg.norm(nl - lin) / np.linalg.norm(nl - x0)
    assert small_gap < 0.01
    assert large_gap > 0.15
    # The large case parts in position by decimetres, not round-off.
    assert np.linalg.norm(nl[:3] - lin[:3]) > 0.3


def test_linear_model_integrates_like_the_exact_linear_solution(params):
    # For ẋ = A δx + B δu with constant δu, δx(t) = ∫ e^{As} ds B δu: compare RK4 with expm.
    from scipy.linalg import expm

    x0, u0 = hover_trim(params)
    model = linear_dynamics(params, x0, u0)
    du = np.array([0.02, -0.01, 0.0, 0.01])
    x = list(x0)
    for _ in range(2000):
        x = rk4_step(model, x, list(u0 + du), DT)
    A, B = hover_jacobians(params)
    augmented = np.zeros((16, 16))
    augmented[:12, :12] = A
    augmented[:12, 12:] = B
    phi = expm(augmented * 2.0)
    np.testing.assert_allclose(np.array(x) - x0, phi[:12, 12:] @ du, atol=1e-10)


def test_jacobians_reject_wrong_shapes(params):
    with pytest.raises(ValueError):
        jacobians(params, np.zeros(11), np.zeros(4))
    with pytest.raises(ValueError):
        hover_trim(params, (0.0, 0.0))
