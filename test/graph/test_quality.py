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

"""Quality targets of the four studies, on the core closed loop, for seeds 0-4.

The core loop reproduces the node graph's numbers (``test_graph.py`` holds it
to 1e-9), so these are the graph's figures: whole flights, here without the
cost of the middleware (the figures' building blocks: ``core/test_flight_metrics.py``).
Targets:

- ``mission`` (Q3, feedback on ground truth), default profile: at least 99 %
  of the samples within 0.15 m of the reference, tracking rmse at most 0.05 m.
- ``mission_noisy`` (Q4, control on the estimate, wind on), default profile:
  tracking rmse at most 0.15 m, 95th percentile at most 0.30 m, position
  estimate rmse at most 0.15 m, landing within 0.15 m of (2.5, 2.5, 0) at no
  more than 0.15 m/s. Its NEES is judged by ``metrics.nees_consistency`` (the
  time average against the band of the run's effective samples, and the share
  of samples in the one-sample band): the filter is close to consistent, never
  overconfident on average, and the tests hold the figures where they are measured.
- Landing (both missions): from the first contact of the final descent on,
  the vehicle never leaves the ground and the rotors end idle; once landed,
  the filter's NEES is inside the band of the three states the ground leaves
  unknown (both profiles).
- ``seed`` profile (control at 10 Hz, unit-variance noise on every channel):
  both missions fly to the end and land.

Each run is shared by the tests of one module-scoped fixture: ten default and
six seed-profile missions, about 35 s in all.
"""

import numpy as np
import pytest

from quad_ros.core.metrics import flight as metrics
from quad_ros.core.params.files import load_run_parameters, node_parameters
from quad_ros.core.closed_loop import run_scenario
from quad_ros.core.trajectory import trajectory_from_params

SEEDS = range(5)
LANDING_TARGET_M = np.array([2.5, 2.5, 0.0])



def mission_duration_s(scenario, profile):
    sections = load_run_parameters(scenario, profile)
    return trajectory_from_params(node_parameters(sections, "reference")).duration_s


def runs(scenario, profile, seeds):
    return {seed: run_scenario(scenario, seed=seed, profile=profile) for seed in seeds}


@pytest.fixture(scope="module")
def missions():
    # No random input reaches the Q3 loop (no wind, no sensor in the loop): every
    # seed flies the same numbers. All five are run all the same, as the target says.
    return runs("mission", "default", SEEDS)


@pytest.fixture(scope="module")
def noisy_missions():
    return runs("mission_noisy", "default", SEEDS)


@pytest.fixture(scope="module")
def seed_profile_noisy():
    return runs("mission_noisy", "seed", SEEDS)


@pytest.fixture(scope="module")
def seed_profile_mission():
    return run_scenario("mission", seed=0, profile="seed")


def graph_covariance(P):
    """P (N, 12, 12) with only the pose and twist blocks an Odometry message keeps."""
    kept = np.zeros_like(P)
    for block in (metrics.POSE_INDEX, metrics.TWIST_INDEX):
        kept[:, block[:, None], block[None, :]] = P[:, block[:, None], block[None, :]]
    return kept


def assert_completes_and_lands(result, scenario, profile):
    duration = mission_duration_s(scenario, profile)
    assert result.time_s[-1] == pytest.approx(duration, abs=0.11)
    assert result.state[-1, 2] == 0.0, "not on the ground at the end"
    figures = result.metrics()
    assert figures["first_touchdown_speed_mps"] is not None
    return figures


# --- Q3: the mission on ground truth, default profile --------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_mission_on_ground_truth_meets_the_targets(missions, seed):
    figures = assert_completes_and_lands(missions[seed], "mission", "default")
    print({k: figures[k] for k in ("tracking_rmse_m", "within_0_15m_pct", "landing_error_m",
                                   "first_touchdown_speed_mps")})
    assert figures["within_0_15m_pct"] >= 99.0
    assert figures["tracking_rmse_m"] <= 0.05
    assert figures["landing_error_m"] <= 0.05
    assert figures["first_touchdown_speed_mps"] <= 0.15


# --- Q4: the mission on the estimate, default profile --------------------------------------


@pytest.mark.parametrize("seed", SEEDS)
def test_noisy_mission_tracks_and_estimates_within_the_targets(noisy_missions, seed):
    figures = assert_completes_and_lands(noisy_missions[seed], "mission_noisy", "default")
    print({k: figures[k] for k in ("tracking_rmse_m", "tracking_p95_m", "within_0_15m_pct",
                                   "estimation_rmse_m", "estimation_nees_mean",
                                   "nees_inside_pct", "input_saturation_pct")})
    assert figures["tracking_rmse_m"] <= 0.15
    assert figures["tracking_p95_m"] <= 0.30
    assert figures["estimation_rmse_m"] <= 0.15
    # The velocity is never measured, yet the filter recovers it.
    assert figures["velocity_estimation_rmse_mps"] <= 0.1


@pytest.mark.parametrize("seed", SEEDS)
def test_noisy_mission_nees_is_close_to_consistent_as_measured(noisy_missions, seed):
    # The honest check of one run (metrics.nees_consistency): the time average
    # against the band of a mean of the run's N/τ effective samples, and the
    # share of samples in the one-sample band [4.40, 23.34]. A consistent filter
    # has its time average in the first (12 on average) and 95 % of its samples in
    # the second. Tuned over 100 seeds (docs/results.md, "Tuning"), the filter is close: on
    # seeds 0-4 the time average is 9.5-10.9 (two seeds inside their band, three
    # just under it: the covariance 1.10-1.26 times too large), never above it;
    # 72-79 % of the samples are inside the one-sample band, the misses more often
    # under it than over it (the gust, which it does not model, is where it is
    # overconfident). The bounds below are those figures with a margin.
    result = noisy_missions[seed]
    figures = result.metrics()
    nees = metrics.nees_series(result.state, result.estimate, result.covariance)
    check = metrics.nees_consistency(nees)
    print(check, check.covariance_ratio)
    assert check.mean == pytest.approx(figures["estimation_nees_mean"], rel=1e-9)
    assert check.inside_pct == pytest.approx(figures["nees_inside_pct"], rel=1e-9)
    assert check.effective_samples >= 10, "too few effective samples for a band of the mean"
    assert 9.0 <= check.mean <= 11.5
    assert check.verdict in ("cautious", "consistent") and check.mean <= check.mean_band[1]
    assert 1.0 <= check.covariance_ratio <= 1.35
    assert 68.0 <= check.inside_pct <= 85.0
    assert check.below_pct > check.above_pct
    # The twist block (velocity and rates): time average 5.7-7.2 of 6 (seed 0 just
    # over its band).
    twist = metrics.nees_consistency(
        metrics.nees_series(result.state, result.estimate, result.covariance,
                            metrics.TWIST_INDEX), 6)
    assert 5.0 <= twist.mean <= 7.6
    # The graph's figure, from Odometry covariances without the cross blocks.
    graph = metrics.nees_series(result.state, result.estimate, graph_covariance(result.covariance))
    print("NEES mean, full P", check.mean, "graph P", graph.mean())
    assert graph.mean() == pytest.approx(check.mean, rel=0.05)


@pytest.mark.parametrize("profile", ["default", "seed"])
@pytest.mark.parametrize("seed", SEEDS)
def test_noisy_mission_fuses_every_measurement_through_the_gates(noisy_missions,
                                                                 seed_profile_noisy, profile,
                                                                 seed):
    # The innovation gates (config/default.yaml) refuse nothing a nominal run measures:
    # every fix, orientation, specific force (from the first command on) and rate is fused.
    result = (noisy_missions if profile == "default" else seed_profile_noisy)[seed]
    counts = result.extra["estimator_counts"]
    print(counts)
    ticks = len(result.time_s)
    ticks_per_fix = 10 if profile == "default" else 1  # GPS at 10 Hz, ticks at 100 or 10 Hz
    assert counts["gps_accepted"] == (ticks - 1) // ticks_per_fix + 1
    assert counts["imu_orientation_accepted"] == counts["gyro_accepted"] == ticks
    assert counts["imu_specific_force_accepted"] == ticks - 1
    assert not any(v for k, v in counts.items() if "rejected" in k), counts


@pytest.mark.parametrize("seed", SEEDS)
def test_noisy_mission_lands_on_target_gently(noisy_missions, seed):
    figures = assert_completes_and_lands(noisy_missions[seed], "mission_noisy", "default")
    print({k: figures[k] for k in ("landing_error_m", "first_touchdown_speed_mps",
                                   "touchdown_speed_mps")})
    assert np.linalg.norm(np.subtract(figures["final_position_m"], LANDING_TARGET_M)) <= 0.15
    assert figures["landing_error_m"] <= 0.15
    assert figures["first_touchdown_speed_mps"] <= 0.15
    assert figures["touchdown_speed_mps"] is not None and figures["touchdown_speed_mps"] <= 0.15


# --- landing: the impact, then at rest ----------------------------------------------------


def final_contact(result):
    """Index and row of the plant's first contact after the vehicle was last above 0.1 m."""
    last_high = np.flatnonzero(result.state[:, 2] > metrics.LANDING_CLEARANCE_M)[-1]
    touched = last_high + 1 + np.flatnonzero(np.isfinite(result.contacts[last_high + 1:, 0]))
    return touched[0], result.contacts[touched[0]]


def idle_from(result):
    """The first tick whose command idles every rotor, after take-off."""
    idle = np.all(result.gamma <= result.vehicle.gamma_min, axis=1) & (result.time_s > 1.0)
    return int(np.flatnonzero(idle)[0])


@pytest.mark.parametrize("scenario", ["mission", "mission_noisy"])
@pytest.mark.parametrize("seed", SEEDS)
def test_after_the_first_contact_the_vehicle_rests_and_the_rotors_idle(missions, noisy_missions,
                                                                      scenario, seed):
    result = (missions if scenario == "mission" else noisy_missions)[seed]
    k, contact = final_contact(result)
    # Never off the ground again, at any sample, and no second contact.
    assert np.all(result.state[k:, 2] == 0.0)
    assert np.all(result.state[k:, 3:6] == 0.0)
    assert not np.isfinite(result.contacts[k + 1:, 0]).any()
    # touchdown_speed_mps is that contact's, at its instant.
    figures = result.metrics()
    assert figures["touchdown_speed_mps"] == pytest.approx(np.linalg.norm(contact[1:4]),
                                                           rel=1e-15)
    assert figures["touchdown_time_s"] == contact[0]
    assert result.time_s[k - 1] < contact[0] <= result.time_s[k]
    # The controller finds it landed and idles the rotors, on the ground already.
    idle = idle_from(result)
    assert idle > k and np.all(result.gamma[idle:] == result.vehicle.gamma_min)
    print(scenario, seed, {"touchdown_mps": round(figures["touchdown_speed_mps"], 4),
                           "t_contact": round(contact[0], 4), "t_idle": result.time_s[idle]})


def nees_after_landing(result):
    """Mean NEES of the ticks after the first idle command: the filter knows the ground."""
    idle = idle_from(result)
    return float(np.mean(metrics.nees_series(result.state[idle + 1:], result.estimate[idle + 1:],
                                             result.covariance[idle + 1:])))


@pytest.mark.parametrize("profile", ["default", "seed"])
@pytest.mark.parametrize("seed", SEEDS)
def test_landed_filter_nees_is_inside_the_band_of_what_the_ground_leaves_unknown(
        noisy_missions, seed_profile_noisy, profile, seed):
    # On the ground nine of the twelve states (height, velocity, roll, pitch, rates)
    # are held at zero, in truth and in the filter: the NEES is that of the other
    # three (x, y, yaw), χ² with 3 dof. Its one-run band, as nees_band(12) is for
    # the flight: [0.216, 9.348]. Before it knew the ground the seed profile's NEES
    # after landing was in the ten thousands (rates the ground had stopped).
    result = (noisy_missions if profile == "default" else seed_profile_noisy)[seed]
    idle = idle_from(result)
    # The estimate holds the vehicle on the ground: height and velocity within
    # 0.1 mm and 0.1 mm/s of zero (the GPS and the accelerometer barely move them).
    assert np.max(np.abs(result.estimate[idle + 1:, 2:6])) < 1e-4
    low, high = metrics.nees_band(3)
    mean = nees_after_landing(result)
    print(profile, seed, "NEES after landing", mean, "ticks", len(result.time_s) - idle - 1)
    assert low <= mean <= high


# --- the seed profile: 10 Hz, unit-variance noise ------------------------------------------


def test_seed_profile_mission_on_ground_truth_flies_and_lands(seed_profile_mission):
    figures = assert_completes_and_lands(seed_profile_mission, "mission", "seed")
    print({k: figures[k] for k in ("tracking_rmse_m", "within_0_15m_pct", "landing_error_m")})
    assert figures["within_0_15m_pct"] >= 99.0
    assert figures["tracking_rmse_m"] <= 0.05
    assert figures["landing_error_m"] <= 0.05


@pytest.mark.parametrize("seed", SEEDS)
def test_seed_profile_noisy_mission_flies_and_lands(seed_profile_noisy, seed):
    # 1 m GPS, 1 rad attitude, 1 m/s^2 specific force, 1 rad/s rates, all at 10 Hz.
    # Bounds about 1.4 times the worst of seeds 0-4 (rmse 0.29 m, estimate 0.26 m,
    # largest error 0.77 m, landing 0.44 m, first touchdown 0.19 m/s).
    figures = assert_completes_and_lands(seed_profile_noisy[seed], "mission_noisy", "seed")
    print({k: figures[k] for k in ("tracking_rmse_m", "tracking_max_error_m",
                                   "estimation_rmse_m", "landing_error_m",
                                   "first_touchdown_speed_mps", "input_saturation_pct")})
    assert figures["tracking_rmse_m"] <= 0.4
    assert figures["tracking_max_error_m"] <= 1.1
    assert figures["estimation_rmse_m"] <= 0.35
    assert figures["landing_error_m"] <= 0.6
    assert figures["first_touchdown_speed_mps"] <= 0.3
    assert figures["input_saturation_pct"] <= 1.0
