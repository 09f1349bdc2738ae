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

"""The run-time control law and its feed-forward inversion of the translational model."""

import numpy as np
import pytest

from quad_ros.core.controller import TrackingController, feed_forward
from quad_ros.core.model import derivative
from quad_ros.core.params import VehicleParams

VEHICLE = VehicleParams()


@pytest.mark.parametrize("seed", range(5))
def test_feed_forward_attitude_and_thrust_reproduce_the_acceleration(seed):
    rng = np.random.default_rng(seed)
    velocity = rng.uniform(-1, 1, 3)
    acceleration = rng.uniform(-0.5, 0.5, 3)
    yaw = rng.uniform(-np.pi, np.pi)
    thrust, roll, pitch = feed_forward(VEHICLE, velocity, acceleration, yaw)
    state = [0, 0, 5, *velocity, roll, pitch, yaw, 0, 0, 0]
    gamma = [thrust / (4 * VEHICLE.thrust_coefficient)] * 4
    # The model (wind-free) must give back the requested acceleration.
    xdot = derivative(state, gamma, VEHICLE)
    np.testing.assert_allclose(xdot[3:6], acceleration, atol=1e-12)


def test_feed_forward_at_hover_is_the_hover_trim():
    thrust, roll, pitch = feed_forward(VEHICLE, [0, 0, 0], [0, 0, 0], 0.3)
    assert thrust == pytest.approx(VEHICLE.mass_kg * VEHICLE.gravity_mps2)
    assert roll == pytest.approx(0.0, abs=1e-15) and pitch == pytest.approx(0.0, abs=1e-15)


def gain(seed=0):
    return np.random.default_rng(seed).normal(size=(4, 12))


def test_command_is_feed_forward_minus_gain_times_error():
    controller = TrackingController(VEHICLE, gain())
    r, gamma_ff = controller.reference([0, 0, 5], [0.2, 0, 0], [0, 0.1, 0], 0.0)
    x = np.array(r) + np.random.default_rng(1).normal(scale=0.01, size=12)
    expected = np.clip(gamma_ff - gain() @ (x - np.array(r)), 0.0, 1.5)
    np.testing.assert_allclose(controller.command(list(x), r, gamma_ff), expected, atol=1e-12)


def test_command_is_clamped_and_wraps_yaw():
    controller = TrackingController(VEHICLE, gain())
    r, gamma_ff = controller.reference([0, 0, 5], [0, 0, 0], [0, 0, 0], np.pi - 0.01)
    x = list(r)
    x[2] -= 100.0  # huge error saturates
    assert all(VEHICLE.gamma_min <= g <= VEHICLE.gamma_max for g in controller.command(x, r, gamma_ff))
    y = list(r)
    y[8] = -np.pi + 0.01  # 0.02 rad away across the ±π seam, not 2π − 0.02
    k = np.zeros((4, 12))
    k[:, 8] = 1.0
    out = TrackingController(VEHICLE, k).command(y, r, gamma_ff)
    assert out[0] == pytest.approx(gamma_ff - 0.02, abs=1e-9)


def test_without_feed_forward_the_reference_is_level_hover():
    controller = TrackingController(VEHICLE, gain(), use_feed_forward=False)
    r, gamma_ff = controller.reference([1, 2, 3], [0.5, 0, 0], [0.3, 0, 0], 0.0)
    assert gamma_ff == VEHICLE.hover_gamma and r[6] == r[7] == 0.0


def test_gain_shape_is_checked():
    with pytest.raises(ValueError, match="4x12"):
        TrackingController(VEHICLE, np.zeros((4, 11)))
