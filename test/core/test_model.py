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

"""Tests of the nonlinear model (Q1): equilibrium, free fall, yaw spin, RK4, wind, ground."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from closed_forms import free_fall_height, free_fall_impact
from quad_ros.core.vehicle.frames import rotation_matrix
from quad_ros.core.vehicle.model import (Contact, Quadcopter, clamp_inputs, contact_in_step,
                                         derivative, nonlinear_rk4, rk4_step)
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.params.files import load_profile
from quad_ros.core.vehicle.wind import WindModel, WindParams

DT = 1e-3  # physics step of the default profile, s


@pytest.fixture(scope="module")
def params() -> VehicleParams:
    """The vehicle of the default parameter file."""
    return VehicleParams.from_params(load_profile("default"))


@pytest.fixture(scope="module")
def linear_drag_only(params) -> VehicleParams:
    """The default vehicle; with no wind given (``None``) the model has no air
    model, only the course template's linear drag, so the closed-form
    linear-drag solutions hold. C_D = 0 makes sure of it even if a wind were given.
    """
    return dataclasses.replace(params, drag_coefficient=0.0)


def at_height(z: float, **entries: float) -> list[float]:
    """State at rest at height z, with named entries (``vx=…``, ``yaw=…``) set."""
    names = ("px", "py", "pz", "vx", "vy", "vz", "roll", "pitch", "yaw", "wx", "wy", "wz")
    x = [0.0] * 12
    x[2] = z
    for name, value in entries.items():
        x[names.index(name)] = value
    return x


def test_default_profile_is_the_course_vehicle(params):
    # The numbers of docs/model.md, "The vehicle", typed here independently of the
    # parameter file.
    assert (params.gravity_mps2, params.mass_kg, params.arm_length_m) == (9.8, 0.3, 0.25)
    assert (params.thrust_coefficient, params.linear_drag_nspm) == (1.0, 0.2)
    assert params.inertia_kgm2 == (1.0, 1.0, 0.4)
    assert params.yaw_torque_coefficient == 0.2
    assert params.hover_gamma == pytest.approx(0.735, abs=1e-15)


@pytest.mark.parametrize("yaw", [0.0, 0.7, -2.5])
def test_hover_trim_is_an_equilibrium(params, yaw):
    x = at_height(5.0, px=1.0, py=-2.0, yaw=yaw)
    xdot = derivative(x, [params.hover_gamma] * 4, params)
    assert xdot == [0.0] * 12


def test_seed_zero_input_is_not_an_equilibrium(params):
    # docs/model.md, "Corrections to the source", 1: with γ = 0 the vehicle falls at g.
    xdot = derivative(at_height(5.0), [0.0] * 4, params)
    assert xdot[5] == pytest.approx(-9.8, abs=1e-15)


def test_free_fall_follows_linear_drag_solution_then_rests(params):
    # The default vehicle, no wind given: the course template's model (Q1b).
    z0 = 5.0
    quad = Quadcopter(params, at_height(z0))
    worst = 0.0
    while True:
        x = quad.step([0.0] * 4, DT)
        exact = free_fall_height(quad.time_s, z0, params)
        if exact <= 0.0:
            break
        worst = max(worst, abs(x[2] - exact))
        # Velocity: the derivative of the solution above.
        v_exact = -params.mass_kg * params.gravity_mps2 / params.linear_drag_nspm * (
            1.0 - math.exp(-params.linear_drag_nspm * quad.time_s / params.mass_kg))
        assert x[5] == pytest.approx(v_exact, abs=1e-6)
        assert x[0] == x[1] == 0.0
    assert worst < 1e-6
    # About 1.1 s to fall 5 m (it would be 1.01 s without drag).
    assert 1.0 < quad.time_s < 1.2
    for _ in range(500):
        x = quad.step([0.0] * 4, DT)
        assert x[2] == 0.0
    assert quad.resting
    assert x[3:6] == [0.0, 0.0, 0.0]
    assert quad.acceleration_mps2 == (0.0, 0.0, 0.0)


def test_free_fall_meets_the_ground_at_the_closed_form_instant_and_speed(params):
    # The contact is found inside the 1 ms step that crosses z = 0, not at its end
    # (7.8 mm further down at this speed) nor at a control tick.
    t_impact, v_impact = free_fall_impact(5.0, params)
    assert t_impact == pytest.approx(1.13744, abs=1e-5) and v_impact == pytest.approx(7.8135,
                                                                                       abs=1e-4)
    quad = Quadcopter(params, at_height(5.0))
    for _ in range(300):
        quad.advance([0.0] * 4, DT, 10)
    contacts = quad.take_contacts()
    assert len(contacts) == 1, contacts  # and it rests: no second contact
    (contact,) = contacts
    assert contact.time_s == pytest.approx(t_impact, abs=1e-9)
    assert contact.speed_mps == pytest.approx(v_impact, abs=1e-6)
    assert contact.velocity_mps[0:2] == (0.0, 0.0)
    assert quad.take_contacts() == []  # taken once


def test_contact_in_step_solves_the_crossing_of_a_cubic():
    # z(t) = 0.01 − 2t − 4t² over a step of 10 ms: zero at t = 4.7214 ms; ż = −2 − 8t.
    def z(t):
        return 0.01 - 2.0 * t - 4.0 * t * t

    dt = 0.01
    start = at_height(z(0.0), vz=-2.0, vx=1.0)
    end = at_height(z(dt), vz=-2.0 - 8.0 * dt, vx=1.5)
    contact = contact_in_step(start, end, 3.0, dt)
    root = (-2.0 + math.sqrt(4.0 + 16.0 * 0.01)) / 8.0
    assert isinstance(contact, Contact)
    assert contact.time_s == pytest.approx(3.0 + root, abs=1e-12)
    assert contact.velocity_mps[2] == pytest.approx(-2.0 - 8.0 * root, abs=1e-12)
    assert contact.velocity_mps[0] == pytest.approx(1.0 + 0.5 * root / dt, abs=1e-12)


def test_a_resting_vehicle_makes_no_contacts_and_one_that_lands_makes_one(params):
    resting = Quadcopter(params)
    falling = Quadcopter(params, at_height(0.02, vz=-0.1))
    for _ in range(100):
        resting.advance([0.7] * 4, DT, 10)   # below the weight: stays at rest
        falling.advance([0.7] * 4, DT, 10)
    assert resting.take_contacts() == [] and resting.state == [0.0] * 12
    (contact,) = falling.take_contacts()
    assert 0.0 < contact.time_s < 0.2 and contact.velocity_mps[2] < -0.1
    assert falling.state == [0.0] * 12 and falling.resting


def test_acceleration_is_under_the_wind_of_its_instant_at_every_redraw(params):
    # The random wind is drawn again every 0.1 s. The acceleration published with
    # the state at a tick must be that of the wind published with it (the new
    # draw), not of the last physics step's (the previous draw).
    wind = WindModel.seeded(WindParams(enabled=True, random_amplitude_mps=(2.0, 2.0, 1.0)), 0)
    quad = Quadcopter(params, at_height(5.0, vx=0.5))
    rng = np.random.default_rng(1)
    checked = redraws = mismatches = 0
    for tick in range(1, 1001):
        gamma = list(rng.uniform(0.6, 0.9, 4))
        quad.advance(gamma, DT, 10, wind.velocity)
        expected = tuple(derivative(quad.state, clamp_inputs(gamma, params), params,
                                    wind.velocity(quad.time_s))[3:6])
        checked += 1
        redraws += tick % 10 == 0
        mismatches += quad.acceleration_mps2 != expected
    assert checked == 1000 and redraws == 100
    assert mismatches == 0


def test_free_fall_with_still_air_drag(params):
    # m z̈ = −mg − k_d ż + c ż² while falling (c = ½ρC_D A): a 1-D reference.
    c = 0.5 * 1.225 * 0.08 * 0.1
    fall = solve_ivp(lambda t, s: [s[1], -9.8 - (0.2 * s[1] - c * s[1] ** 2) / 0.3],
                     (0.0, 1.0), [5.0, 0.0], method="DOP853", rtol=1e-11, atol=1e-12)
    quad = Quadcopter(params, at_height(5.0))
    for _ in range(1000):
        x = quad.step([0.0] * 4, DT, (0.0, 0.0, 0.0))  # the air model on, in still air
    assert x[2] == pytest.approx(fall.y[0, -1], abs=1e-8)
    assert x[5] == pytest.approx(fall.y[1, -1], abs=1e-8)
    # The quadratic drag is not negligible: 7.6 cm higher than linear drag alone at 1 s.
    assert x[2] - free_fall_height(1.0, 5.0, params) > 0.05


def test_yaw_spin_at_constant_altitude(params):
    # Q1c: γ1 = γ3 = h + 0.5, γ2 = γ4 = h − 0.5 gives τz = 4·0.5·b = 0.4 N·m,
    # ψ̈ = τz/Izz = 1 rad/s², while the total thrust stays mg.
    h = params.hover_gamma
    gamma = [h + 0.5, h - 0.5, h + 0.5, h - 0.5]
    quad = Quadcopter(params, at_height(5.0))
    for _ in range(3000):
        x = quad.step(gamma, DT)
        t = quad.time_s
        assert x[8] == pytest.approx(0.5 * t * t, abs=1e-9)
        assert x[11] == pytest.approx(t, abs=1e-9)
        assert abs(x[2] - 5.0) < 1e-9
        assert abs(x[0]) < 1e-12 and abs(x[1]) < 1e-12
        assert x[6] == 0.0 and x[7] == 0.0


def manoeuvre_inputs(params: VehicleParams) -> list[list[float]]:
    """Six 0.5 s segments of unequal rotor inputs: climb, roll, pitch, yaw, descend."""
    h = params.hover_gamma
    return [[h + 0.05, h + 0.05, h + 0.05, h + 0.05],
            [h + 0.02, h, h - 0.02, h],
            [h, h + 0.03, h, h - 0.01],
            [h + 0.1, h - 0.1, h + 0.1, h - 0.1],
            [h - 0.02, h + 0.01, h - 0.03, h + 0.02],
            [h - 0.05, h - 0.04, h - 0.05, h - 0.06]]


def rk4_manoeuvre(params, x0, wind, dt, segment_s):
    """States at the end of each segment, integrated with :func:`rk4_step` at ``dt``."""
    f = lambda x, u, w: derivative(x, u, params, w)  # noqa: E731
    steps = round(segment_s / dt)
    x, ends = list(x0), []
    for gamma in manoeuvre_inputs(params):
        for _ in range(steps):
            x = rk4_step(f, x, gamma, dt, wind)
        ends.append(np.array(x))
    return ends


def test_rk4_matches_solve_ivp_on_a_manoeuvre(params):
    x0 = [0.5, -0.3, 5.0, 0.2, -0.1, 0.3, 0.05, -0.08, 0.4, 0.1, -0.2, 0.3]
    wind = (0.8, -0.4, 0.1)
    segment = 0.5
    reference, x = [], np.array(x0)
    for gamma in manoeuvre_inputs(params):
        sol = solve_ivp(lambda t, s: derivative(s, gamma, params, wind), (0.0, segment), x,
                        method="DOP853", rtol=1e-10, atol=1e-12)
        assert sol.success
        x = sol.y[:, -1]
        reference.append(x)
    def worst_error(dt):
        states = rk4_manoeuvre(params, x0, wind, dt, segment)
        return max(np.max(np.abs(a - b)) for a, b in zip(states, reference))

    # The vehicle moves by 7 m and turns by a radian here. RK4 at the 1 ms physics
    # step stays within 1e-10 of the reference (measured 3e-12, at the level of the
    # reference's own tolerance); at 25 and 50 ms the error is large enough to show
    # the fourth order: doubling dt multiplies it by about 2⁴ = 16.
    assert np.max(np.abs(reference[-1] - np.array(x0))) > 5.0
    assert worst_error(DT) < 1e-10
    ratio = worst_error(0.05) / worst_error(0.025)
    assert 12.0 < ratio < 20.0


def test_seed_equation_3_angular_accelerations(params):
    # With the default vehicle the seed's eq. (3) rows are exact:
    # ω̇x = γ1/4 − γ3/4 + 3ωyωz/5, ω̇y = γ2/4 − γ4/4 − 3ωxωz/5, ω̇z = (γ1 − γ2 + γ3 − γ4)/2.
    rng = np.random.default_rng(7)
    for _ in range(20):
        x = list(rng.uniform(-1.0, 1.0, 12))
        g1, g2, g3, g4 = rng.uniform(0.0, 1.5, 4)
        wx, wy, wz = x[9:12]
        xdot = derivative(x, [g1, g2, g3, g4], params)
        assert xdot[9] == pytest.approx(g1 / 4 - g3 / 4 + 3 * wy * wz / 5, rel=1e-14, abs=1e-15)
        assert xdot[10] == pytest.approx(g2 / 4 - g4 / 4 - 3 * wx * wz / 5, rel=1e-14, abs=1e-15)
        assert xdot[11] == pytest.approx(g1 / 2 - g2 / 2 + g3 / 2 - g4 / 2, rel=1e-14, abs=1e-15)


def test_translational_acceleration_uses_the_rotation_of_frames(params):
    # p̈ = R(Θ)[0, 0, kΣγ]/m − g ẑ − (k_d/m)ṗ − c|ṗ|ṗ/m with R from the frames
    # module, the air model on in still air.
    rng = np.random.default_rng(11)
    for _ in range(20):
        x = list(rng.uniform(-1.0, 1.0, 12))
        gamma = list(rng.uniform(0.0, 1.5, 4))
        R = np.array(rotation_matrix(*x[6:9]))
        thrust = params.thrust_coefficient * sum(gamma)
        v = np.array(x[3:6])
        expected = (R @ [0.0, 0.0, thrust] / 0.3 - [0.0, 0.0, 9.8] - 0.2 / 0.3 * v
                    - 0.5 * 1.225 * 0.08 * 0.1 * np.linalg.norm(v) * v / 0.3)
        np.testing.assert_allclose(derivative(x, gamma, params, (0.0, 0.0, 0.0))[3:6], expected,
                                   atol=1e-14)


def test_euler_kinematics_inverts_w(params):
    # Θ̇ = W⁻¹ω: W·Θ̇ gives back ω, with W as docs/model.md writes it ("The vehicle").
    rng = np.random.default_rng(5)
    for _ in range(20):
        x = list(rng.uniform(-1.2, 1.2, 12))
        phi, theta = x[6], x[7]
        cf, sf, ct, st = math.cos(phi), math.sin(phi), math.cos(theta), math.sin(theta)
        W = np.array([[1.0, 0.0, -st], [0.0, cf, ct * sf], [0.0, -sf, ct * cf]])
        euler_rates = derivative(x, [0.7] * 4, params)[6:9]
        np.testing.assert_allclose(W @ euler_rates, x[9:12], atol=1e-13)


@pytest.mark.parametrize("velocity, wind", [
    ((0.0, 0.0, 0.0), (2.0, 0.0, 0.0)),
    ((0.5, -1.0, 0.2), (1.5, 0.5, -0.3)),
    ((1.0, 0.0, 0.0), (1.0, 0.0, 0.0)),   # with the wind: no force (the seed squares v + v_wind)
    ((3.0, 0.0, 0.0), (0.0, 0.0, 0.0)),   # still air: the force opposes the motion
])
def test_wind_force_is_quadratic_in_relative_velocity(params, velocity, wind):
    x = at_height(5.0)
    x[3:6] = velocity
    gamma = [0.7, 0.75, 0.72, 0.74]
    with_wind = np.array(derivative(x, gamma, params, wind))
    calm = np.array(derivative(x, gamma, params))
    # Still-air reference without the quadratic term: rebuild the linear part by hand.
    R = np.array(rotation_matrix(0.0, 0.0, 0.0))
    linear_part = (R @ [0, 0, sum(gamma)] / 0.3 - [0, 0, 9.8] - 0.2 / 0.3 * np.array(velocity))
    rel = np.array(wind) - np.array(velocity)
    factor = 0.5 * 1.225 * 0.08 * 0.1  # ½ ρ C_D A, docs/model.md "Wind" defaults, kg/m
    force = factor * np.linalg.norm(rel) * rel
    np.testing.assert_allclose(with_wind[3:6] * 0.3, (linear_part * 0.3) + force, atol=1e-14)
    # The wind touches only the translational acceleration.
    np.testing.assert_array_equal(np.delete(with_wind, [3, 4, 5]), np.delete(calm, [3, 4, 5]))


def test_clamp_inputs(params):
    assert clamp_inputs([-0.3, 0.2, 1.5, 7.0], params) == [0.0, 0.2, 1.5, 1.5]
    # The plant clamps what it receives: an oversized command flies like the limit.
    high = Quadcopter(params, at_height(1.0))
    limit = Quadcopter(params, at_height(1.0))
    for _ in range(100):
        a = high.step([9.0, -2.0, 9.0, 0.4], DT)
        b = limit.step([1.5, 0.0, 1.5, 0.4], DT)
    assert a == b
    assert a[2] > 1.0


def test_vehicle_never_goes_below_ground(params):
    rng = np.random.default_rng(3)
    # A tilted dive with random rotor commands, starting just above the ground.
    quad = Quadcopter(params, [0, 0, 0.3, 1.0, -0.5, -4.0, 0.3, -0.2, 0.0, 1.0, -1.0, 0.5])
    lowest = math.inf
    for step in range(3000):
        gamma = list(rng.uniform(0.0, 1.0, 4)) if step % 50 else [0.0] * 4
        x = quad.step(gamma, DT)
        lowest = min(lowest, x[2])
        assert x[2] >= 0.0
    assert lowest == 0.0  # it did reach the ground


def test_landed_vehicle_rests_and_takes_off(linear_drag_only):
    quad = Quadcopter(linear_drag_only)
    for _ in range(100):
        x = quad.step([0.5] * 4, DT)  # below hover: stays put
    assert quad.resting and x == [0.0] * 12
    for _ in range(500):
        x = quad.step([0.8] * 4, DT)  # above hover: climbs
    assert not quad.resting
    # Constant upward force net of gravity, linear drag: same solution as the fall, mirrored.
    net = 4 * 0.8 - 0.3 * 9.8  # N
    t = quad.time_s - 0.1
    kd_m = 0.2 / 0.3
    z = net / 0.2 * t - net / 0.2 / kd_m * (1.0 - math.exp(-kd_m * t))
    assert x[2] == pytest.approx(z, abs=1e-6)


def random_states(rng: np.random.Generator, count: int) -> list[list[float]]:
    """States over the flight envelope and well beyond it (|θ| < 1.2 rad keeps W invertible)."""
    scale = np.array([5, 5, 5, 3, 3, 3, 1.0, 1.2, 3.0, 4, 4, 4])
    return [list(rng.uniform(-1.0, 1.0, 12) * scale) for _ in range(count)]


@pytest.mark.parametrize("wind", [None, (0.0, 0.0, 0.0), (1.3, -0.4, 0.2)])
def test_fast_rk4_is_the_reference_step_bit_for_bit(params, wind):
    # nonlinear_rk4 is rk4_step(derivative) with the constants hoisted: same
    # operations in the same order, so not close but equal.
    rng = np.random.default_rng(11)
    fast = nonlinear_rk4(params)
    f = lambda x, u, w: derivative(x, u, params, w)  # noqa: E731
    for x in random_states(rng, 200):
        gamma = list(rng.uniform(0.0, 1.5, 4))
        dt = float(rng.choice([1e-3, 1e-2, 0.1]))
        assert fast(x, gamma, dt, wind) == rk4_step(f, x, gamma, dt, wind)


def test_fast_rk4_follows_other_vehicle_constants(params):
    other = dataclasses.replace(params, mass_kg=0.7, inertia_kgm2=(0.3, 0.5, 0.9),
                                arm_length_m=0.4, linear_drag_nspm=0.05, drag_coefficient=1.1)
    x = random_states(np.random.default_rng(5), 1)[0]
    f = lambda s, u, w: derivative(s, u, other, w)  # noqa: E731
    wind = (0.5, 0.1, -0.2)
    assert nonlinear_rk4(other)(x, [0.9, 0.3, 1.2, 0.6], DT, wind) == \
        rk4_step(f, x, [0.9, 0.3, 1.2, 0.6], DT, wind)


def test_advance_is_a_loop_of_steps(params):
    # Through a climb, a dive onto the ground and a rest, with a wind that
    # changes with time: advance() gives what step() gives, state and all.
    def wind(t):
        return (0.3 * math.sin(3.0 * t), 0.2, -0.1 * t)

    stepped = Quadcopter(params, at_height(0.005, vz=-1.0, roll=0.1))
    advanced = Quadcopter(params, at_height(0.005, vz=-1.0, roll=0.1))
    rested = []
    for gamma in ([0.1, 0.2, 0.0, 0.3], [0.5] * 4, [0.9] * 4, [9.0, 0.0, 1.0, 0.7]):
        for _ in range(10):
            stepped.step(gamma, DT, wind(stepped.time_s))
        x = advanced.advance(gamma, DT, 10, wind)
        assert x == stepped.state == advanced.state
        assert (advanced.time_s, advanced.steps, advanced.resting) == \
            (stepped.time_s, stepped.steps, stepped.resting)
        assert advanced.take_contacts() == stepped.take_contacts()
        # The acceleration at the period's end under the wind of that instant (one
        # step is given only the wind of its start).
        expected = (0.0, 0.0, 0.0) if advanced.resting else tuple(derivative(
            x, clamp_inputs(gamma, params), params, wind(advanced.time_s))[3:6])
        assert advanced.acceleration_mps2 == expected
        rested.append(advanced.resting)
    assert rested == [True, True, False, False]  # lands, rests, takes off
    # No wind function: no air model, as step(..., None).
    stepped.step([0.8] * 4, DT)
    advanced.advance([0.8] * 4, DT, 1)
    assert advanced.state == stepped.state


def test_assigning_params_takes_effect(params):
    heavy = dataclasses.replace(params, mass_kg=0.6)
    retuned = Quadcopter(params, at_height(5.0))
    reference = Quadcopter(heavy, at_height(5.0))
    retuned.params = heavy
    for _ in range(50):
        retuned.step([params.hover_gamma] * 4, DT)
        reference.step([params.hover_gamma] * 4, DT)
    assert retuned.params is heavy
    assert retuned.state == reference.state
    assert retuned.acceleration_mps2 == reference.acceleration_mps2
    assert retuned.state[5] < -0.1  # half the thrust it needs: it sinks
