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

"""The LQR law, its feed-forward inversion of the translational model, and the landing."""

import numpy as np
import pytest

from quad_ros.core.control.landing import DESCENT, FLYING, ON_GROUND, Landing, LandingSettings
from quad_ros.core.control.law import feed_forward
from quad_ros.core.control.lqr import LqrLaw
from quad_ros.core.trajectory import Setpoint
from quad_ros.core.vehicle.model import derivative
from quad_ros.core.vehicle.params import VehicleParams

VEHICLE = VehicleParams()


def at(position, velocity=(0, 0, 0), acceleration=(0, 0, 0), yaw=0.0) -> Setpoint:
    return Setpoint(tuple(position), tuple(velocity), tuple(acceleration), yaw)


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
    controller = LqrLaw(VEHICLE, gain())
    r, gamma_ff = controller.reference_and_feed_forward(at([0, 0, 5], [0.2, 0, 0], [0, 0.1, 0]))
    x = np.array(r) + np.random.default_rng(1).normal(scale=0.01, size=12)
    expected = np.clip(gamma_ff - gain() @ (x - np.array(r)), 0.0, 1.5)
    np.testing.assert_allclose(controller.command(list(x), r, gamma_ff), expected, atol=1e-12)


def test_command_is_clamped_and_wraps_yaw():
    controller = LqrLaw(VEHICLE, gain())
    r, gamma_ff = controller.reference_and_feed_forward(at([0, 0, 5], yaw=np.pi - 0.01))
    x = list(r)
    x[2] -= 100.0  # huge error saturates
    commands = controller.command(x, r, gamma_ff)
    assert all(VEHICLE.gamma_min <= g <= VEHICLE.gamma_max for g in commands)
    y = list(r)
    y[8] = -np.pi + 0.01  # 0.02 rad away across the ±π seam, not 2π − 0.02
    k = np.zeros((4, 12))
    k[:, 8] = 1.0
    out = LqrLaw(VEHICLE, k).command(y, r, gamma_ff)
    assert out[0] == pytest.approx(gamma_ff - 0.02, abs=1e-9)


def test_without_feed_forward_the_reference_is_level_hover():
    controller = LqrLaw(VEHICLE, gain(), use_feed_forward=False)
    r, gamma_ff = controller.reference_and_feed_forward(at([1, 2, 3], [0.5, 0, 0], [0.3, 0, 0]))
    assert gamma_ff == VEHICLE.hover_gamma and r[6] == r[7] == 0.0


def test_gain_shape_is_checked():
    with pytest.raises(ValueError, match="4x12"):
        LqrLaw(VEHICLE, np.zeros((4, 11)))


# --- landing ------------------------------------------------------------------------------

WEIGHT_N = VEHICLE.mass_kg * VEHICLE.gravity_mps2
LANDING = LandingSettings(press_m=0.05, descent_height_m=0.3, max_descent_speed_mps=0.12,
                          touchdown_height_m=0.05, touchdown_speed_mps=0.1, touchdown_hold_s=0.5)
ON_THE_GROUND = at([2.5, 2.5, 0.0])


def test_landing_defaults_are_the_shipped_parameters():
    # LandingSettings() (a Landing built without settings) must land as
    # the nodes do: its defaults are config/default.yaml's landing.*, kept equal here.
    from quad_ros.core.control.config import landing_settings
    from quad_ros.core.params.files import load_profile

    assert landing_settings(load_profile("default", "controller")) == LandingSettings()


def lander(k=None):
    """The LQR at 10 Hz, in the landing, with height and vertical-speed gains, and a
    roll gain that differs between rotors 1 and 3 (a roll torque)."""
    if k is None:
        k = np.zeros((4, 12))
        k[:, 2] = k[:, 5] = 0.1
        k[0, 6], k[2, 6] = 0.1, -0.1
    return Landing(LqrLaw(VEHICLE, k), VEHICLE, LANDING, period_s=0.1)


def thrust_n(gamma):
    return VEHICLE.thrust_coefficient * sum(gamma)


def test_in_flight_track_is_the_law():
    controller = lander(gain())
    state = list(np.random.default_rng(2).normal(scale=0.1, size=12) + [0, 0, 5, *[0] * 9])
    setpoint = at([0, 0, 5], [0.2, 0, 0], [0, 0.1, 0])
    gamma, r = controller.track(state, setpoint)
    assert r == controller.reference(setpoint) == controller.law.reference(setpoint)
    assert gamma == controller.law.command(
        state, *controller.law.reference_and_feed_forward(setpoint))
    assert controller.phase(setpoint, 5.0) == FLYING


def test_low_descent_keeps_the_thrust_between_the_drag_at_v_max_and_the_weight():
    controller = lander()
    setpoint = at([0, 0, 0.2], [0, 0, -0.1])
    assert controller.phase(setpoint, 0.25) == DESCENT
    low = WEIGHT_N - VEHICLE.linear_drag_nspm * 0.12
    for dz, expected in ((-1.0, 0.999 * WEIGHT_N), (1.0, low)):
        state = [0, 0, 0.2 + dz, 0, 0, -0.1, 0.1] + [0.0] * 5  # rolled 0.1 rad
        unbounded = controller.law.track(state, setpoint)[0]
        gamma, _ = controller.track(state, setpoint)
        assert (thrust_n(unbounded) - expected) * dz < 0  # the law wanted more (or less)
        assert thrust_n(gamma) == pytest.approx(expected, rel=1e-12)
        # Every rotor moved alike: the torques stay.
        np.testing.assert_allclose(np.diff(gamma), np.diff(unbounded), atol=1e-12)


def test_a_descent_is_in_the_band_once_the_setpoint_or_the_feedback_is_low():
    controller = lander()
    setpoint = at([0, 0, 0.5], [0, 0, -0.1])
    assert controller.phase(setpoint, 0.31) == FLYING
    assert controller.phase(setpoint, 0.29) == DESCENT
    assert controller.phase(at([0, 0, 0.29], [0, 0, -0.1]), 0.5) == DESCENT
    assert controller.phase(at([0, 0, 0.2], [0, 0, 0.1]), 0.0) == FLYING  # climbs


def test_rotors_idle_once_the_estimate_has_looked_landed_for_the_hold():
    controller = lander()
    landed_estimate = [2.5, 2.5, 0.01, 0, 0, -0.05] + [0.0] * 6
    assert controller.phase(ON_THE_GROUND, 0.01) == ON_GROUND
    # Pressed onto the ground (the law's setpoint 5 cm below it), thrust in the band.
    gamma, r = controller.track(landed_estimate, ON_THE_GROUND)
    assert r[2] == -0.05 and 0 < thrust_n(gamma) < WEIGHT_N and not controller.landed
    # 0.5 s at 10 Hz: the fifth tick of a landed-looking estimate idles the rotors ...
    for _ in range(3):
        controller.track(landed_estimate, ON_THE_GROUND)
    assert not controller.landed
    # ... unless the estimate stops looking landed, which starts the hold again.
    controller.track([2.5, 2.5, 0.2] + [0.0] * 9, ON_THE_GROUND)
    for tick in range(5):
        gamma, _ = controller.track(landed_estimate, ON_THE_GROUND)
        assert controller.landed == (tick == 4)
    assert gamma == [VEHICLE.gamma_min] * 4
    # Landed, it stays idle whatever the estimate does, until the setpoint leaves.
    gamma, _ = controller.track([2.5, 2.5, 0.3, 0, 0, 0.2] + [0.0] * 6, ON_THE_GROUND)
    assert gamma == [VEHICLE.gamma_min] * 4
    gamma, _ = controller.track(landed_estimate, at([2.5, 2.5, 1e-6], [0, 0, 0.01], [0, 0, 0.1]))
    assert not controller.landed and thrust_n(gamma) > 0


def test_a_retuned_controller_carries_the_landing_on():
    controller = lander()
    for _ in range(5):
        controller.track([2.5, 2.5, 0.0] + [0.0] * 9, ON_THE_GROUND)
    retuned = lander()
    retuned.carry_on_from(controller)
    assert retuned.landed and retuned.track([0.0] * 12, ON_THE_GROUND)[0] == [0.0] * 4
