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

"""The core closed loop (no ROS): the scenarios fly as the studies say they should."""

import math

import numpy as np
import pytest

from closed_forms import free_fall_height, free_fall_impact
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.params.files import load_run_parameters, node_parameters
from quad_ros.core.timing import control_ratio
from quad_ros.core.control.lqr import LqrLaw
from quad_ros.core.trajectory import Setpoint
from quad_ros.core.closed_loop import run_scenario, simulate

VEHICLE = VehicleParams()


@pytest.fixture(scope="module")
def mission():
    return run_scenario("mission", seed=0)


def test_mission_on_ground_truth_tracks_within_0_15_m(mission):
    figures = mission.metrics()
    # Issue targets (Q3): ≥ 99 % of samples within 0.15 m, rmse ≤ 0.05 m.
    assert figures["within_0_15m_pct"] >= 99.0
    assert figures["tracking_rmse_m"] <= 0.05
    assert figures["estimation_rmse_m"] is None  # no estimator in this scenario


def test_mission_passes_the_course_waypoints(mission):
    positions = mission.state[:, 0:3]
    for waypoint in [(0, 0, 5), (0, 2.5, 5), (0, 0, 7.5), (0, -2.5, 5), (0, 0, 2.5),
                     (2.5, 2.5, 2.5)]:
        closest = np.min(np.linalg.norm(positions - np.array(waypoint), axis=1))
        assert closest < 0.15, f"never within 0.15 m of {waypoint} (closest {closest:.3f} m)"


def test_mission_lands_gently_at_the_target(mission):
    figures = mission.metrics()
    assert figures["landing_error_m"] < 0.05
    assert figures["touchdown_speed_mps"] is not None and figures["touchdown_speed_mps"] <= 0.15
    assert mission.state[-1, 2] == 0.0  # resting on the ground


def test_descent_is_at_0_1_mps(mission):
    # During the constant-speed part of the descent the vehicle sinks at ~0.1 m/s.
    z, x = mission.state[:, 2], mission.state[:, 0]
    descending = (x > 2.4) & (z < 2.3) & (z > 0.2)
    vz = mission.state[descending, 5]
    assert descending.sum() > 1000
    assert np.median(vz) == pytest.approx(-0.1, abs=0.01)


def test_noisy_mission_on_the_estimate_completes_and_lands(mission_noisy):
    figures = mission_noisy.metrics()
    assert figures["tracking_rmse_m"] <= 0.15
    assert figures["estimation_rmse_m"] <= 0.15
    assert figures["landing_error_m"] <= 0.15
    assert figures["touchdown_speed_mps"] is not None and figures["touchdown_speed_mps"] <= 0.15
    # The velocity is never measured, yet the filter recovers it.
    assert figures["velocity_estimation_rmse_mps"] < 0.1


def test_noisy_mission_feeds_back_the_estimate_not_the_truth(mission_noisy):
    # Replaying the controller on the recorded estimate reproduces the commands.
    sections = load_run_parameters("mission_noisy")
    law = LqrLaw.from_params(VEHICLE, node_parameters(sections, "controller"), 0.01)
    for k in (100, 2000, 5000):
        r = mission_noisy.reference[k]
        # The attitude is in r already; the feed-forward input from the velocity and yaw.
        gamma_ff = law.reference_and_feed_forward(Setpoint(r[0:3], r[3:6], (0, 0, 0), r[8]))[1]
        on_estimate = law.command(mission_noisy.estimate[k], r, gamma_ff)
        on_truth = law.command(mission_noisy.state[k], r, gamma_ff)
        assert np.allclose(on_estimate, mission_noisy.gamma[k], atol=0.05)
        assert not np.allclose(on_truth, on_estimate, atol=1e-6)


def test_estimate_covariance_stays_positive_definite(mission_noisy):
    for k in range(0, len(mission_noisy.time_s), 500):
        assert np.all(np.linalg.eigvalsh(mission_noisy.covariance[k]) > 0)


def test_same_seed_same_run_other_seed_other_noise():
    a = run_scenario("mission_noisy", seed=3, duration_s=3.0)
    b = run_scenario("mission_noisy", seed=3, duration_s=3.0)
    c = run_scenario("mission_noisy", seed=4, duration_s=3.0)
    assert np.array_equal(a.state, b.state) and np.array_equal(a.estimate, b.estimate)
    assert not np.array_equal(a.estimate, c.estimate)


def test_q1_free_fall_scenario_follows_the_analytic_curve():
    run = run_scenario("free_fall")
    z = run.state[:, 2]
    airborne = free_fall_height(run.time_s) > 0
    assert np.max(np.abs(z[airborne] - free_fall_height(run.time_s[airborne]))) < 1e-6
    assert np.all(z[~airborne] == 0.0)
    assert np.all(run.gamma == 0.0)


def test_q1_free_fall_touches_down_at_the_closed_form_speed_and_instant():
    # 7.8135 m/s at 1.13744 s, between two 100 Hz samples (the last one before the
    # ground shows 7.78 m/s): the figure is the impact, not the last sample.
    t_impact, v_impact = free_fall_impact()
    figures = run_scenario("free_fall").metrics()
    print({k: figures[k] for k in ("touchdown_speed_mps", "touchdown_time_s")})
    assert figures["touchdown_speed_mps"] == pytest.approx(v_impact, abs=1e-3)
    assert figures["touchdown_time_s"] == pytest.approx(t_impact, abs=1e-4)
    assert figures["touchdown_speed_mps"] == pytest.approx(7.8135, abs=1e-4)


def test_q1_hover_scenario_stays_put():
    run = run_scenario("hover")
    assert np.max(np.abs(run.state - run.state[0])) < 1e-9
    assert run.gamma[0] == pytest.approx([VEHICLE.hover_gamma] * 4)


def test_q1_yaw_spin_scenario_spins_at_1_radps2_at_constant_height():
    run = run_scenario("yaw_spin")
    t = run.time_s
    assert np.allclose(np.unwrap(run.state[:, 8]), 0.5 * t ** 2, atol=1e-9)
    assert np.allclose(run.state[:, 2], 5.0, atol=1e-9)


def test_q2_linear_plant_matches_the_nonlinear_one_for_a_small_error():
    sections = load_run_parameters("linear_vs_nonlinear")
    nonlinear = simulate(sections)
    sections["/**/plant"]["model"] = "linear"
    linear = simulate(sections)
    gap = np.max(np.abs(linear.state[:, 0:3] - nonlinear.state[:, 0:3]))
    moved = np.max(np.abs(nonlinear.state[:, 0:3] - nonlinear.state[0, 0:3]))
    assert moved > 0.01          # the 0.01 error on γ1 does move the vehicle ...
    assert gap < 0.05 * moved    # ... and the linear model follows it closely


def test_q2_large_error_separates_the_models():
    sections = load_run_parameters("linear_vs_nonlinear")
    sections["/**/controller"]["open_loop_offset"] = [0.5, 0.0, 0.0, 0.0]
    nonlinear = simulate(sections)
    sections["/**/plant"]["model"] = "linear"
    linear = simulate(sections)
    gap = np.max(np.abs(linear.state[:, 0:3] - nonlinear.state[:, 0:3]))
    assert gap > 0.3


def test_rates_must_divide():
    assert control_ratio(1000.0, 100.0) == 10
    with pytest.raises(ParameterError, match="whole multiple"):
        control_ratio(1000.0, 300.0)


def test_a_bad_parameter_in_a_run_names_the_key():
    sections = load_run_parameters("mission")
    sections["/**"]["vehicle.mass_kg"] = math.nan
    with pytest.raises(ParameterError, match="vehicle.mass_kg"):
        simulate(sections)


def test_tick_stamps_are_whole_control_periods_in_exact_nanoseconds():
    # 100 s of 10 ms ticks at 1 kHz physics, and 0.1 s ticks at 100 Hz (the seed
    # profile): every stamp is exactly tick × period, never off by a nanosecond.
    from quad_ros.core.timing import tick_stamp_ns

    for steps, dt, period_ns in ((10, 1.0 / 1000.0, 10_000_000), (10, 1.0 / 100.0, 100_000_000)):
        stamps = [tick_stamp_ns(k, steps, dt) for k in range(100 * 10**9 // period_ns + 1)]
        assert stamps == [k * period_ns for k in range(len(stamps))]
