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

"""Tests of the control design (Q3): ZOH, reachability, LQR, pole placement, parameters."""

from __future__ import annotations

import re

import numpy as np
import pytest
from scipy.linalg import expm, solve_discrete_are

from quad_ros.core.control.design import (UnreachableSystemError, check_reachable,
                                          closed_loop_eigenvalues, design_from_params, discretize,
                                          lqr_gain, place_gain, reachability_matrix,
                                          reachability_rank)
from quad_ros.core.vehicle.linearize import hover_jacobians
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.params.files import load_profile

POLES = [0.90, 0.905, 0.91, 0.915, 0.92, 0.925, 0.93, 0.935, 0.94, 0.945, 0.95, 0.955]


@pytest.fixture(scope="module")
def params() -> VehicleParams:
    """The vehicle of the default parameter file."""
    return VehicleParams.from_params(load_profile("default"))


@pytest.fixture(scope="module")
def controller_values() -> dict:
    """Flat parameters of the controller node in the default profile."""
    return load_profile("default", "controller")


@pytest.fixture(scope="module")
def hover(params):
    """Continuous hover model (A, B)."""
    return hover_jacobians(params)


@pytest.mark.parametrize("dt", [0.001, 0.01, 0.1])
def test_zoh_matches_augmented_exponential(hover, dt):
    A, B = hover
    Ad, Bd = discretize(A, B, dt)
    # exp([[A, B], [0, 0]]·dt) = [[Ad, Bd], [0, I]].
    augmented = np.zeros((16, 16))
    augmented[:12, :12] = A
    augmented[:12, 12:] = B
    phi = expm(augmented * dt)
    np.testing.assert_allclose(Ad, phi[:12, :12], atol=1e-13)
    np.testing.assert_allclose(Bd, phi[:12, 12:], atol=1e-13)


def test_zoh_of_the_velocity_drag_is_exponential(hover):
    # Velocity rows decay as e^{−(k_d/m)t} and the position integrates them.
    A, B = hover
    dt = 0.1
    Ad, _ = discretize(A, B, dt)
    a = 0.2 / 0.3
    assert Ad[3, 3] == pytest.approx(np.exp(-a * dt), rel=1e-13)
    assert Ad[0, 3] == pytest.approx((1 - np.exp(-a * dt)) / a, rel=1e-12)


def test_discretize_rejects_bad_period(hover):
    for dt in (0.0, -0.01, float("nan")):
        with pytest.raises(ValueError):
            discretize(*hover, dt)


def test_reachability(hover):
    Ad, Bd = discretize(*hover, 0.01)
    W = reachability_matrix(Ad, Bd)
    assert W.shape == (12, 48)
    blocks = [np.linalg.matrix_power(Ad, k) @ Bd for k in range(12)]
    np.testing.assert_allclose(W, np.hstack(blocks), atol=1e-12)
    assert reachability_rank(Ad, Bd) == 12
    assert check_reachable(Ad, Bd) == 12


@pytest.mark.parametrize("dt", [0.001, 0.1, 1.0])
def test_hover_model_is_reachable_at_any_period(hover, dt):
    assert reachability_rank(*discretize(*hover, dt)) == 12


def test_unreachable_system_is_reported(hover):
    Ad, Bd = discretize(*hover, 0.01)
    # Rotor 1 alone: one input cannot steer 12 states (x and y cannot be driven
    # independently of the roll it creates, and yaw is tied to roll).
    assert reachability_rank(Ad, Bd[:, :1]) < 12
    # A decoupled state with no input.
    Ad2 = np.diag([0.5, 0.9])
    Bd2 = np.array([[1.0], [0.0]])
    assert reachability_rank(Ad2, Bd2) == 1
    with pytest.raises(UnreachableSystemError, match="rank 1 < 2"):
        check_reachable(Ad2, Bd2)
    assert issubclass(UnreachableSystemError, ParameterError)


def test_lqr_gain_matches_riccati_solution(hover, controller_values):
    Ad, Bd = discretize(*hover, 0.01)
    Q = np.diag(controller_values["q_diag"])
    R = np.diag(controller_values["r_diag"])
    K = lqr_gain(Ad, Bd, Q, R)
    P = solve_discrete_are(Ad, Bd, Q, R)
    expected = np.linalg.solve(R + Bd.T @ P @ Bd, Bd.T @ P @ Ad)
    assert K.shape == (4, 12)
    np.testing.assert_allclose(K, expected, rtol=1e-8, atol=1e-9)
    # Diagonal given as vectors is the same design.
    np.testing.assert_allclose(lqr_gain(Ad, Bd, np.diag(Q), np.diag(R)), K, rtol=1e-12)


def test_lqr_cost_equals_riccati_quadratic_form(hover):
    # J = Σ xᵀQx + uᵀRu under u = −Kx equals x0ᵀ P x0 (P from scipy).
    Ad, Bd = discretize(*hover, 0.1)
    Q, R = np.eye(12), 0.5 * np.eye(4)
    K = lqr_gain(Ad, Bd, Q, R)
    P = solve_discrete_are(Ad, Bd, Q, R)
    x = np.random.default_rng(4).normal(size=12)
    expected = x @ P @ x
    cost = 0.0
    for _ in range(5000):
        u = -K @ x
        cost += x @ Q @ x + u @ R @ u
        x = Ad @ x + Bd @ u
    assert cost == pytest.approx(expected, rel=1e-8)


@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_lqr_closed_loop_is_stable(hover, controller_values, dt):
    Ad, Bd = discretize(*hover, dt)
    K = lqr_gain(Ad, Bd, controller_values["q_diag"], controller_values["r_diag"])
    eig = closed_loop_eigenvalues(Ad, Bd, K)
    assert eig.shape == (12,)
    assert np.max(np.abs(eig)) < 1.0
    # Same spectrum as numpy on the explicit closed-loop matrix, sorted.
    np.testing.assert_allclose(np.sort_complex(eig),
                               np.sort_complex(np.linalg.eigvals(Ad - Bd @ K)), atol=1e-12)


@pytest.mark.parametrize("dt", [0.01, 0.1])
def test_place_gives_requested_poles(hover, dt):
    Ad, Bd = discretize(*hover, dt)
    K = place_gain(Ad, Bd, POLES)
    eig = np.sort(closed_loop_eigenvalues(Ad, Bd, K).real)
    np.testing.assert_allclose(eig, POLES, atol=1e-8)


def test_place_accepts_a_complex_pair(hover):
    Ad, Bd = discretize(*hover, 0.1)
    poles = [0.6 + 0.2j, 0.6 - 0.2j] + POLES[:10]
    K = place_gain(Ad, Bd, poles)
    eig = closed_loop_eigenvalues(Ad, Bd, K)
    for pole in poles:
        assert np.min(np.abs(eig - pole)) < 1e-8


def test_design_from_default_parameters(params, controller_values):
    design = design_from_params(params, controller_values, 0.01)
    assert design.method == "lqr" and design.dt_s == 0.01
    assert design.K.shape == (4, 12) and design.Ad.shape == (12, 12) and design.Bd.shape == (12, 4)
    assert design.rank == 12
    assert 0.9 < design.spectral_radius < 1.0
    np.testing.assert_allclose(design.u0, [0.735] * 4, rtol=1e-15)
    Q, R = np.diag(controller_values["q_diag"]), np.diag(controller_values["r_diag"])
    P = solve_discrete_are(design.Ad, design.Bd, Q, R)
    expected = np.linalg.solve(R + design.Bd.T @ P @ design.Bd, design.Bd.T @ P @ design.Ad)
    np.testing.assert_allclose(design.K, expected, rtol=1e-8, atol=1e-9)
    assert "rank 12/12" in design.summary()
    with pytest.raises(ValueError):
        design.K[0, 0] = 1.0  # the design is read-only


def test_design_with_place(params, controller_values):
    design = design_from_params(params, {**controller_values, "method": "place"}, 0.1)
    np.testing.assert_allclose(np.sort(design.eigenvalues.real), POLES, atol=1e-8)
    np.testing.assert_allclose(design.eigenvalues.imag, 0.0, atol=1e-8)


@pytest.mark.parametrize("change, key", [
    ({"method": "pid"}, "method"),
    ({"q_diag": [1.0] * 11}, "q_diag"),
    ({"q_diag": [1.0] * 11 + [-1.0]}, "q_diag[11]"),
    ({"q_diag": [1.0] * 11 + [float("nan")]}, "q_diag[11]"),
    ({"q_diag": [0.0] * 12}, "q_diag"),          # no weight on the state: no stabilising gain
    ({"r_diag": [1.0, 1.0, 0.0, 1.0]}, "r_diag[2]"),
    ({"r_diag": [1.0] * 5}, "r_diag"),
    ({"r_diag": "1 1 1 1"}, "r_diag"),
])
def test_bad_lqr_parameters_name_the_key(params, controller_values, change, key):
    with pytest.raises(ParameterError, match=re.escape(f"'{key}'")):
        design_from_params(params, {**controller_values, **change}, 0.01)


@pytest.mark.parametrize("poles, key", [
    (POLES[:11], "poles"),
    (POLES[:11] + [1.0], "poles[11]"),
    ([-1.2] + POLES[1:], "poles[0]"),
    ([0.9] * 5 + POLES[5:], "poles"),           # more repeats than inputs
])
def test_bad_poles_name_the_key(params, controller_values, poles, key):
    values = {**controller_values, "method": "place", "poles": poles}
    with pytest.raises(ParameterError, match=re.escape(f"'{key}'")):
        design_from_params(params, values, 0.01)


def test_missing_key_and_bad_period(params, controller_values):
    values = dict(controller_values)
    del values["q_diag"]
    with pytest.raises(ParameterError, match="'q_diag' is missing"):
        design_from_params(params, values, 0.01)
    for dt in (0.0, -1.0, float("inf")):
        with pytest.raises(ParameterError, match="control period"):
            design_from_params(params, controller_values, dt)


@pytest.mark.parametrize("dt", [0.001, 0.01, 0.1])
def test_zoh_reachability_and_lqr_agree_with_python_control(hover, controller_values, dt):
    import control  # the independent reference the design was first written on

    A, B = hover
    Ad, Bd = discretize(A, B, dt)
    sampled = control.c2d(control.ss(A, B, np.eye(12), np.zeros((12, 4))), dt, method="zoh")
    np.testing.assert_allclose(Ad, sampled.A, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(Bd, sampled.B, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(reachability_matrix(Ad, Bd), control.ctrb(Ad, Bd), rtol=1e-13,
                               atol=1e-15)
    Q, R = np.diag(controller_values["q_diag"]), np.diag(controller_values["r_diag"])
    expected, _, _ = control.dlqr(Ad, Bd, Q, R)
    np.testing.assert_allclose(lqr_gain(Ad, Bd, Q, R), expected, rtol=1e-12, atol=1e-12)
