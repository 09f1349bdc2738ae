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

"""The SE(3) law (``controller.law: se3``): its algebra and signs against the model's
derivative, its refusals, and its flights of the course mission in the core loop
(the controller node flying it: ``nodes/test_se3.py``).

Measured with the shipped gains (the bounds below leave a margin): on ``mission``
(ground truth, no wind) tracking rmse 0.0151 m, largest error 0.066 m, landed
within 1e-7 m, touchdown 0.044 m/s, γ within 0.57..0.90 in flight; on
``mission_noisy`` seed 0 (the estimate, in the wind) tracking rmse 0.084 m,
largest error 0.217 m, landed 0.013 m from the target at 0.11 m/s.
"""

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from quad_ros.core.closed_loop import simulate
from quad_ros.core.control import LAWS
from quad_ros.core.control.config import controller_config
from quad_ros.core.control.se3 import Se3Law, attitude_error, desired_axes, euler_of_axes
from quad_ros.core.params.files import load_profile, load_run_parameters, merge_sections
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.trajectory import Setpoint
from quad_ros.core.vehicle.frames import rotation_matrix
from quad_ros.core.vehicle.model import Quadcopter, derivative
from quad_ros.core.vehicle.params import VehicleParams

VEHICLE = VehicleParams()
GAINS = {"kp_position": (2.0, 2.0, 4.0), "kd_position": (3.0, 3.0, 4.0),
         "kp_attitude": (12.0, 12.0, 4.0), "kd_attitude": (7.0, 7.0, 4.0)}
LANDING_TARGET_M = np.array([2.5, 2.5, 0.0])


def law(vehicle=VEHICLE, **gains) -> Se3Law:
    return Se3Law(vehicle, **{**GAINS, **gains})


def at(position, velocity=(0, 0, 0), acceleration=(0, 0, 0), yaw=0.0) -> Setpoint:
    return Setpoint(tuple(position), tuple(velocity), tuple(acceleration), yaw)


def axes_of(matrix) -> tuple:
    """The columns of a 3×3 matrix (rows given), one after the other."""
    m = np.asarray(matrix, dtype=float)
    return tuple(m.T.reshape(9))


def hovering(position=(0.0, 0.0, 5.0), attitude=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0)):
    return [*position, 0.0, 0.0, 0.0, *attitude, *rates]


# --- the table and the parameters -----------------------------------------------------


def test_the_table_names_the_law_se3():
    assert LAWS["se3"] is Se3Law


def test_the_shipped_gains_are_the_ones_measured_here():
    values = {**load_profile("default", "controller"), "law": "se3"}
    built = controller_config(values).law.law
    assert isinstance(built, Se3Law)
    assert {name: getattr(built, name) for name in GAINS} == GAINS


@pytest.mark.parametrize("key, value, says", [
    ("se3.kp_attitude", [-1.0, 12.0, 4.0], "'se3.kp_attitude[0]' = -1.0 must be >= 0"),
    ("se3.kd_position", [3.0, 3.0], "'se3.kd_position' must have 3 elements"),
    ("se3.kp_position", [2.0, math.nan, 4.0], "'se3.kp_position[1]' must be a finite number"),
    ("se3.kd_attitude", "stiff", "'se3.kd_attitude' must be a list of numbers"),
])
def test_bad_gains_are_refused_in_one_line_naming_the_key(key, value, says):
    values = {**load_profile("default", "controller"), "law": "se3", key: value}
    for build in (lambda: controller_config(values),
                  lambda: Se3Law.from_params(VEHICLE, values, 0.01)):
        with pytest.raises(ParameterError) as caught:
            build()
        assert says in str(caught.value) and "\n" not in str(caught.value)


# --- the algebra against the model ----------------------------------------------------


@pytest.mark.parametrize("yaw", [0.0, 0.8, -2.9])
def test_at_hover_with_no_error_every_rotor_gets_the_hover_input(yaw):
    controller = law()
    state = hovering((1.0, -2.0, 5.0), (0.0, 0.0, yaw))
    gamma, r = controller.track(state, at([1.0, -2.0, 5.0], yaw=yaw))
    assert gamma == pytest.approx([VEHICLE.hover_gamma] * 4, abs=1e-12)  # mg/(4k) = 0.735
    assert r == pytest.approx([1.0, -2.0, 5.0, 0, 0, 0, 0, 0, yaw, 0, 0, 0], abs=1e-15)


@pytest.mark.parametrize("thrust, torque", [
    (2.94, (0.0, 0.0, 0.0)),
    (3.2, (0.05, -0.03, 0.02)),
    (2.5, (-0.1, 0.08, -0.05)),
])
def test_mixer_inverts_the_models_thrust_and_torques(thrust, torque):
    gamma = law().mix(thrust, torque)
    # At rest and level the model's derivative is (T/m − g) upwards and τ/I.
    d = derivative([0.0] * 12, gamma, VEHICLE)
    assert d[5] == pytest.approx(thrust / VEHICLE.mass_kg - VEHICLE.gravity_mps2, abs=1e-12)
    alpha = [torque[i] / VEHICLE.inertia_kgm2[i] for i in range(3)]
    assert d[9:12] == pytest.approx(alpha, abs=1e-12)


def test_mixer_clamps_to_the_input_limits():
    gamma = law().mix(10.0, (2.0, 0.0, 0.0))
    assert min(gamma) == VEHICLE.gamma_min and max(gamma) == VEHICLE.gamma_max


@pytest.mark.parametrize("seed", range(4))
def test_attitude_error_is_zero_at_the_desired_attitude(seed):
    angles = np.random.default_rng(seed).uniform([-1, -1, -np.pi], [1, 1, np.pi])
    axes = axes_of(rotation_matrix(*angles))
    assert attitude_error(axes, axes) == pytest.approx((0.0, 0.0, 0.0), abs=1e-15)


@pytest.mark.parametrize("seed", range(4))
def test_attitude_error_is_the_small_rotation_from_the_desired_attitude(seed):
    rng = np.random.default_rng(seed)
    desired = np.array(rotation_matrix(*rng.uniform([-1, -1, -np.pi], [1, 1, np.pi])))
    for size in (1e-2, 1e-3):
        delta = size * rng.normal(size=3) / math.sqrt(3.0)
        actual = desired @ Rotation.from_rotvec(delta).as_matrix()  # R = R_des exp(δ^)
        error = np.array(attitude_error(axes_of(actual), axes_of(desired)))
        # (sin|δ|/|δ|)·δ: δ to second order, the rest |δ|³/6.
        norm = np.linalg.norm(delta)
        assert np.linalg.norm(error - delta) <= norm ** 3 / 6.0 + 1e-15


def test_attitude_error_at_level_is_the_euler_angle_error_to_first_order():
    d = 1e-3 * np.array([1.0, -0.7, 0.5])
    actual = axes_of(rotation_matrix(d[0], d[1], 0.4 + d[2]))
    error = np.array(attitude_error(actual, axes_of(rotation_matrix(0.0, 0.0, 0.4))))
    assert np.linalg.norm(error - d) <= np.linalg.norm(d) ** 2


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_the_torque_turns_a_roll_pitch_or_yaw_error_back_in_the_model(axis):
    controller = law()
    attitude = [0.0, 0.0, 0.0]
    attitude[axis] = 0.01
    state = hovering(attitude=attitude)
    gamma, _ = controller.track(state, at([0.0, 0.0, 5.0]))
    d = derivative(state, gamma, VEHICLE)
    # ω̇ = −K_R e_R with e_R = sin(0.01) about the axis (the rates are zero).
    expected = [0.0, 0.0, 0.0]
    expected[axis] = -GAINS["kp_attitude"][axis] * math.sin(0.01)
    assert d[9:12] == pytest.approx(expected, abs=1e-12)
    # One control period of the model (10 steps of 1 ms): the error shrinks by ½·α·t².
    plant = Quadcopter(VEHICLE, state)
    plant.advance(gamma, 0.001, 10)
    shrink = 0.01 - plant.state[6 + axis]
    assert shrink == pytest.approx(0.5 * -expected[axis] * 0.01 ** 2, rel=0.02)


@pytest.mark.parametrize("inertia", [(1.0, 1.0, 0.4), (0.8, 1.1, 0.5)])
def test_body_rates_are_damped_and_the_gyroscopic_torque_cancelled(inertia):
    # At the desired attitude, turning: ω̇ = −K_ω ω in the model, its ω × Iω
    # (3.6e-4 rad/s² about x with the shipped inertia) taken out by the law's.
    vehicle = VehicleParams(inertia_kgm2=inertia)
    rates = (0.01, -0.02, 0.03)
    state = hovering(rates=rates)
    gamma, _ = law(vehicle).track(state, at([0.0, 0.0, 5.0]))
    d = derivative(state, gamma, vehicle)
    assert d[9:12] == pytest.approx([-k * w for k, w in zip(GAINS["kd_attitude"], rates)],
                                    abs=1e-12)


def test_the_thrust_is_the_forces_part_along_the_body_axis():
    # Rolled 0.3 rad away from the level attitude hover wants, with the attitude
    # gains off (no torque, no clamp): u1 = F_des · b3 = m g cos 0.3.
    controller = law(kp_attitude=(0.0, 0.0, 0.0), kd_attitude=(0.0, 0.0, 0.0))
    gamma, _ = controller.track(hovering(attitude=(0.3, 0.0, 0.0)), at([0.0, 0.0, 5.0]))
    assert gamma == pytest.approx([VEHICLE.hover_gamma * math.cos(0.3)] * 4, abs=1e-12)


def test_a_yaw_error_goes_the_short_way_across_pi():
    controller = law()
    for yaw, wanted, sign in ((math.pi - 0.1, -math.pi + 0.1, 1.0),
                              (-math.pi + 0.1, math.pi - 0.1, -1.0)):
        state = hovering(attitude=(0.0, 0.0, yaw))
        gamma, r = controller.track(state, at([0.0, 0.0, 5.0], yaw=wanted))
        d = derivative(state, gamma, VEHICLE)
        # 0.2 rad through ±π, not 2π − 0.2 back across 0.
        assert d[11] == pytest.approx(sign * GAINS["kp_attitude"][2] * math.sin(0.2), rel=1e-9)
        assert r[8] == pytest.approx(wanted, abs=1e-12)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.0])
@pytest.mark.parametrize("offset", [
    (0.1, 0.0, 0.0),    # ahead along x
    (0.0, -0.1, 0.0),   # to −y
    (-0.05, 0.08, 0.0),
    (0.0, 0.0, 0.1),    # above: more thrust, level
    (0.0, 0.0, -0.1),   # below: less thrust, level
])
def test_a_position_error_gives_the_thrust_and_tilt_toward_the_setpoint(yaw, offset):
    controller = law()
    level = hovering(attitude=(0.0, 0.0, yaw))
    setpoint = at(np.add(level[0:3], offset), yaw=yaw)
    wanted = np.array(GAINS["kp_position"]) * offset  # the acceleration K_p·(p_d − p)
    # Level, the torque turns the body toward the tilt that flies it. In the
    # yaw-aligned axes c1, c2 (FLU) a positive pitch tilts the thrust along +c1,
    # a positive roll along −c2.
    gamma, _ = controller.track(level, setpoint)
    d = derivative(level, gamma, VEHICLE)
    c, s = math.cos(yaw), math.sin(yaw)
    along, across = c * wanted[0] + s * wanted[1], -s * wanted[0] + c * wanted[1]
    for rate, toward in ((d[10], along), (d[9], -across)):
        if abs(toward) > 1e-9:
            assert rate * toward > 0.0
        else:
            assert abs(rate) < 1e-12
    if not (along or across):
        assert sum(gamma) * VEHICLE.thrust_coefficient == pytest.approx(
            VEHICLE.mass_kg * (VEHICLE.gravity_mps2 + wanted[2]), rel=1e-12)
    # At the desired attitude the model accelerates toward the setpoint by K_p·e.
    tilted = [*level[0:6], *euler_of_axes(desired_axes(
        *controller.desired_force(level, setpoint), c, s)), 0.0, 0.0, 0.0]
    gamma, _ = controller.track(tilted, setpoint)
    assert derivative(tilted, gamma, VEHICLE)[3:6] == pytest.approx(wanted, abs=1e-9)


@pytest.mark.parametrize("seed", range(4))
def test_the_reference_attitude_and_thrust_fly_the_setpoints_acceleration(seed):
    # At the reference state (no tracking error) the law asks for no torque and a
    # thrust that, with the drag of the reference velocity, gives a_d in the model.
    rng = np.random.default_rng(seed)
    setpoint = at([1.0, 2.0, 4.0], rng.uniform(-0.5, 0.5, 3), rng.uniform(-0.3, 0.3, 3),
                  rng.uniform(-np.pi, np.pi))
    controller = law()
    r = controller.reference(setpoint)
    gamma, tracked = controller.track(r, setpoint)
    assert tracked == r
    assert max(gamma) - min(gamma) < 1e-12
    assert derivative(r, gamma, VEHICLE)[3:6] == pytest.approx(setpoint.acceleration_mps2,
                                                               abs=1e-12)


# --- flights in the core loop ---------------------------------------------------------


def fly(scenario, seed=0):
    sections = merge_sections(load_run_parameters(scenario), {"/**/controller": {"law": "se3"}})
    result = simulate(sections, seed=seed)
    return result, result.metrics()


@pytest.fixture(scope="module")
def mission():
    return fly("mission")


@pytest.fixture(scope="module")
def noisy_mission():
    return fly("mission_noisy", seed=0)


def resting(final):
    """Whether a state is one the ground holds: on it, still, level, not turning."""
    return all(final[i] == 0.0 for i in (2, 3, 4, 5, 6, 7, 9, 10, 11))


def test_mission_on_ground_truth_tracks_and_lands(mission):
    result, m = mission
    assert result.time_s[-1] > 90.0 and np.all(np.isfinite(result.state))
    assert m["tracking_rmse_m"] < 0.02, m["tracking_rmse_m"]  # measured 0.0151 m (LQR 0.024)
    assert m["tracking_max_error_m"] < 0.09, m["tracking_max_error_m"]  # measured 0.066 m
    assert m["landing_error_m"] < 0.01 and resting(result.state[-1])
    assert m["touchdown_speed_mps"] <= 0.15  # measured 0.044 m/s


def test_mission_inputs_within_limits_and_never_saturated(mission):
    result, m = mission
    v, gamma = result.vehicle, result.gamma
    assert gamma.min() >= v.gamma_min and gamma.max() <= v.gamma_max
    flying = gamma[result.reference[:, 2] > 0.0]  # once landed the rotors idle at γ_min
    assert flying.min() > v.gamma_min + 0.3 and flying.max() < v.gamma_max - 0.3, \
        f"inputs between {flying.min():.3f} and {flying.max():.3f}"  # measured 0.57..0.90
    assert m["input_saturation_pct"] == 0.0
    assert float(np.abs(result.state[:, 6:8]).max()) < 0.1  # measured 0.059 rad


def test_noisy_mission_on_the_estimate_in_the_wind(noisy_mission):
    result, m = noisy_mission
    assert np.all(np.isfinite(result.state)) and np.all(np.isfinite(result.gamma))
    assert m["tracking_rmse_m"] < 0.1, m["tracking_rmse_m"]  # measured 0.084 m (LQR 0.087)
    assert m["tracking_max_error_m"] < 0.27, m["tracking_max_error_m"]  # measured 0.217 m
    assert m["landing_error_m"] < 0.05, m["landing_error_m"]  # measured 0.013 m
    assert m["touchdown_speed_mps"] <= 0.15  # measured 0.11 m/s
    assert resting(result.state[-1])
    v, gamma = result.vehicle, result.gamma
    assert gamma.min() >= v.gamma_min and gamma.max() <= v.gamma_max
    assert m["input_saturation_pct"] == 0.0
