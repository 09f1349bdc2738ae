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

"""Reference trajectories: course waypoints, timing, derivatives, bounds and parameters."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
from scipy.optimize import brentq

from quad_ros.core.params.getters import ParameterError
from quad_ros.core.params.files import load_profile
from quad_ros.core.trajectory import (RestToRestProfile, Trajectory, circle_trajectory,
                                      hover_trajectory, mission_trajectory, trajectory_from_params)

CRUISE_MPS = 0.5
MAX_ACCELERATION_MPS2 = 0.25
DESCENT_MPS = 0.1

# Course points of docs/model.md, "Paths", in flight order.
COURSE_POINTS = [(0.0, 0.0, 0.0), (0.0, 0.0, 5.0), (0.0, 2.5, 5.0), (0.0, 0.0, 7.5),
                 (0.0, -2.5, 5.0), (0.0, 0.0, 2.5), (0.0, 2.5, 5.0), (2.5, 2.5, 2.5),
                 (2.5, 2.5, 0.0)]


@pytest.fixture(scope="module")
def reference_params() -> dict:
    return load_profile("default", "reference")


@pytest.fixture(scope="module")
def mission(reference_params) -> Trajectory:
    return trajectory_from_params(reference_params)


def segment(trajectory: Trajectory, label: str):
    """(segment, start time s, end time s) of the segment called ``label``."""
    for index, candidate in enumerate(trajectory.segments):
        if candidate.label == label:
            start = trajectory.segment_start_times_s[index]
            return candidate, start, start + candidate.duration_s
    raise KeyError(label)


def boundaries(trajectory: Trajectory) -> list[float]:
    return list(trajectory.segment_start_times_s) + [trajectory.duration_s]


def dense_times(trajectory: Trajectory, step_s: float = 0.01) -> np.ndarray:
    """A grid over the trajectory plus every segment boundary and a little beyond."""
    grid = np.arange(0.0, trajectory.duration_s + 1.0, step_s)
    return np.unique(np.concatenate([grid, boundaries(trajectory)]))


# --- the 1-D profile ------------------------------------------------------------------


def test_profile_long_path_reaches_cruise_and_has_the_analytic_duration():
    profile = RestToRestProfile(5.0, 0.5, 0.25)
    ramp_s = math.pi * 0.5 / (2 * 0.25)
    assert profile.ramp_s == pytest.approx(ramp_s, rel=1e-12)
    assert profile.duration_s == pytest.approx(5.0 / 0.5 + ramp_s, rel=1e-12)
    # Mid-ramp: v = V/2, a = a_peak; cruise: v = V exactly.
    s, v, a = profile.at(ramp_s / 2)
    assert v == pytest.approx(0.25, abs=1e-12) and a == pytest.approx(0.25, abs=1e-12)
    assert s == pytest.approx(0.25 * (ramp_s / 2 - ramp_s / math.pi), abs=1e-12)
    assert profile.at(profile.duration_s / 2) == pytest.approx((2.5, 0.5, 0.0), abs=1e-12)
    assert profile.at(profile.duration_s) == (5.0, 0.0, 0.0)


def test_profile_short_path_lowers_the_peak_speed():
    profile = RestToRestProfile(0.1, 0.5, 0.25)
    peak = math.sqrt(2 * 0.25 * 0.1 / math.pi)
    assert profile.peak_speed_mps == pytest.approx(peak, rel=1e-12)
    assert profile.cruise_s == pytest.approx(0.0, abs=1e-12)
    speeds = [profile.at(t)[1] for t in np.linspace(0, profile.duration_s, 2001)]
    assert max(speeds) == pytest.approx(peak, rel=1e-6)
    assert profile.at(profile.duration_s)[0] == pytest.approx(0.1, abs=1e-15)


# --- the mission ------------------------------------------------------------------------


def test_mission_total_duration_is_within_the_planned_range(mission):
    assert 80.0 <= mission.duration_s <= 120.0
    labels = [s.label for s in mission.segments]
    assert labels == ["climb", "hold", "to circle", "circle", "to descent", "descent", "landed"]
    assert segment(mission, "hold")[0].duration_s == pytest.approx(5.0, abs=1e-12)


def test_mission_passes_every_course_waypoint_at_segment_boundaries(mission):
    # Boundary positions, collapsing the holds, are the straight-leg course points.
    expected = [COURSE_POINTS[i] for i in (0, 1, 1, 2, 6, 7, 8, 8)]
    for t_s, point in zip(boundaries(mission), expected):
        assert mission.sample(t_s).position_m == pytest.approx(point, abs=1e-9)
    assert len(mission.waypoints) == len(COURSE_POINTS)
    for got, want in zip(mission.waypoints, COURSE_POINTS):
        assert got == pytest.approx(want, abs=1e-9)


def test_mission_circle_passes_the_three_course_points_in_order(mission):
    _, t0, t1 = segment(mission, "circle")

    def y(t):
        return mission.sample(t).position_m[1]

    def z(t):
        return mission.sample(t).position_m[2] - 5.0

    quarter = (t1 - t0) / 4  # a bracket well inside each quarter, ramps included
    t_top = brentq(y, t0 + 0.1 * quarter, t0 + 2 * quarter, xtol=1e-14)
    t_left = brentq(z, t0 + 1.5 * quarter, t0 + 2.9 * quarter, xtol=1e-14)
    t_bottom = brentq(y, t0 + 2.5 * quarter, t1 - 0.1 * quarter, xtol=1e-14)
    assert t0 < t_top < t_left < t_bottom < t1  # counter-clockwise from +x: up first
    assert mission.sample(t_top).position_m == pytest.approx((0.0, 0.0, 7.5), abs=1e-9)
    assert mission.sample(t_left).position_m == pytest.approx((0.0, -2.5, 5.0), abs=1e-9)
    assert mission.sample(t_bottom).position_m == pytest.approx((0.0, 0.0, 2.5), abs=1e-9)


def test_mission_circle_stays_on_radius_in_plane_x0(mission):
    _, t0, t1 = segment(mission, "circle")
    for t_s in np.linspace(t0, t1, 997):
        setpoint = mission.sample(t_s)
        x, y, z = setpoint.position_m
        assert x == pytest.approx(0.0, abs=1e-12)
        assert math.hypot(y, z - 5.0) == pytest.approx(2.5, abs=1e-12)
        assert setpoint.velocity_mps[0] == pytest.approx(0.0, abs=1e-12)
        # Velocity is tangent to the circle.
        assert y * setpoint.velocity_mps[1] + (z - 5.0) * setpoint.velocity_mps[2] == \
            pytest.approx(0.0, abs=1e-12)


def test_mission_circle_cruise_has_constant_speed_and_centripetal_acceleration(mission):
    circle, t0, _ = segment(mission, "circle")
    ramp_s, cruise_s = circle.profile.ramp_s, circle.profile.cruise_s
    assert cruise_s > 20.0
    for t_s in np.linspace(t0 + ramp_s, t0 + ramp_s + cruise_s, 50):
        setpoint = mission.sample(t_s)
        y, z = setpoint.position_m[1], setpoint.position_m[2] - 5.0
        assert np.linalg.norm(setpoint.velocity_mps) == pytest.approx(CRUISE_MPS, abs=1e-12)
        # a = −(v²/r)·(p − c)/r.
        expected = np.array([0.0, y, z]) * -(CRUISE_MPS ** 2 / 2.5 ** 2)
        assert setpoint.acceleration_mps2 == pytest.approx(tuple(expected), abs=1e-12)


def test_mission_descent_is_at_constant_speed_over_most_of_it(mission):
    _, t0, t1 = segment(mission, "descent")
    times = np.linspace(t0, t1, 5001)
    samples = [mission.sample(t) for t in times]
    for setpoint in samples:
        assert setpoint.position_m[:2] == pytest.approx((2.5, 2.5), abs=1e-12)
        assert -DESCENT_MPS - 1e-12 <= setpoint.velocity_mps[2] <= 0.0
    constant = [t for t, s in zip(times, samples) if abs(s.velocity_mps[2] + DESCENT_MPS) < 1e-9]
    assert constant, "the descent never reaches its speed"
    span = constant[-1] - constant[0]
    assert span >= 0.8 * (t1 - t0)
    # Every sample between the first and last constant ones is constant too.
    inside = [s for t, s in zip(times, samples) if constant[0] <= t <= constant[-1]]
    assert all(abs(s.velocity_mps[2] + DESCENT_MPS) < 1e-9 for s in inside)
    # Over the constant part, z falls at exactly 0.1 m/s.
    z_first = mission.sample(constant[0]).position_m[2]
    z_last = mission.sample(constant[-1]).position_m[2]
    assert (z_first - z_last) / span == pytest.approx(DESCENT_MPS, rel=1e-9)
    # It lands on the ground at rest.
    assert mission.sample(t1).position_m == pytest.approx((2.5, 2.5, 0.0), abs=1e-12)


def test_mission_velocity_and_acceleration_are_derivatives(mission):
    # Central differences. Position is C³ except for jerk steps at ramp ends, so
    # the velocity error is ~h²·j/6 (j ≤ 1.3 m/s³): tolerance 1e-7 m/s with
    # h = 1e-4 s. Acceleration is differenced across those jerk steps, error
    # ≤ h·Δj/2 ≈ 7e-5 m/s²: tolerance 2e-4 m/s².
    h = 1e-4
    for t_s in dense_times(mission, 0.037):
        before, here, after = (mission.sample(t_s - h), mission.sample(t_s),
                               mission.sample(t_s + h))
        velocity = (np.subtract(after.position_m, before.position_m)) / (2 * h)
        acceleration = (np.subtract(after.velocity_mps, before.velocity_mps)) / (2 * h)
        assert np.max(np.abs(velocity - here.velocity_mps)) < 1e-7, t_s
        assert np.max(np.abs(acceleration - here.acceleration_mps2)) < 2e-4, t_s


def test_mission_respects_speed_and_acceleration_bounds(mission):
    speeds, accelerations = [], []
    for t_s in dense_times(mission, 0.01):
        setpoint = mission.sample(t_s)
        speeds.append(np.linalg.norm(setpoint.velocity_mps))
        accelerations.append(np.linalg.norm(setpoint.acceleration_mps2))
    assert max(speeds) <= CRUISE_MPS + 1e-12
    assert max(speeds) == pytest.approx(CRUISE_MPS, abs=1e-9)  # it does cruise
    # The bound: |a| ≤ max_acceleration_mps2, centripetal included.
    assert max(accelerations) <= MAX_ACCELERATION_MPS2 + 1e-12
    assert max(accelerations) > 0.9 * MAX_ACCELERATION_MPS2
    assert all(p.position_m[2] >= -1e-12 for p in map(mission.sample, dense_times(mission, 0.1)))


def test_mission_is_continuous_at_every_join(mission):
    # Position, velocity and acceleration each side of a join, 1 µs apart:
    # jumps would be O(1); smooth changes are ≤ 1e-6·0.5 m and ≤ 1e-6·0.25 m/s.
    eps = 1e-6
    for t_s in boundaries(mission)[1:-1]:
        left, right = mission.sample(t_s - eps), mission.sample(t_s + eps)
        assert math.dist(left.position_m, right.position_m) < 2e-6
        assert math.dist(left.velocity_mps, right.velocity_mps) < 1e-6
        assert math.dist(left.acceleration_mps2, right.acceleration_mps2) < 1e-5
        # Every leg starts and ends at rest.
        assert math.dist(mission.sample(t_s).velocity_mps, (0.0, 0.0, 0.0)) < 1e-12


def test_mission_holds_still_after_its_duration(mission):
    end = mission.sample(mission.duration_s)
    for t_s in (mission.duration_s, mission.duration_s + 0.01, mission.duration_s + 1e4):
        setpoint = mission.sample(t_s)
        assert setpoint.position_m == pytest.approx((2.5, 2.5, 0.0), abs=1e-12)
        assert setpoint.velocity_mps == (0.0, 0.0, 0.0)
        assert setpoint.acceleration_mps2 == (0.0, 0.0, 0.0)
        assert setpoint == end
    assert mission.sample(-1.0).position_m == (0.0, 0.0, 0.0)


def test_mission_yaw_comes_from_the_parameters(reference_params):
    trajectory = trajectory_from_params({**reference_params, "yaw_rad": 0.7})
    assert trajectory.sample(40.0).yaw_rad == 0.7
    assert trajectory.sample(1e3).yaw_rad == 0.7


def test_path_covers_the_trajectory_at_the_step(mission):
    path = mission.path(0.1)
    times = [t for t, _ in path]
    assert times[0] == 0.0 and times[-1] == pytest.approx(mission.duration_s, abs=1e-12)
    assert np.allclose(np.diff(times)[:-1], 0.1, atol=1e-9)
    assert 0.0 < times[-1] - times[-2] <= 0.1 + 1e-9
    assert path[0][1] == pytest.approx(COURSE_POINTS[0], abs=1e-12)
    assert path[-1][1] == pytest.approx(COURSE_POINTS[-1], abs=1e-12)
    for t_s, point in path[::97]:
        assert point == mission.sample(t_s).position_m
    with pytest.raises(ValueError):
        mission.path(0.0)


def test_sampling_is_cheap_enough_for_100_hz(mission):
    # 100 s at 100 Hz in well under a second (a few µs a sample).
    times = np.arange(0.0, 100.0, 0.01).tolist()
    start = time.perf_counter()
    for t_s in times:
        mission.sample(t_s)
    assert time.perf_counter() - start < 1.0


def test_mission_with_two_laps_and_a_faster_cruise():
    trajectory = mission_trajectory(circle_laps=2.0, cruise_speed_mps=0.6)
    circle = next(s for s in trajectory.segments if s.label == "circle")
    # Duration of a rest-to-rest leg: L/V + T_r.
    assert circle.duration_s == pytest.approx(2 * 2 * math.pi * 2.5 / 0.6
                                              + circle.profile.ramp_s, rel=1e-12)
    assert len(trajectory.waypoints) == len(COURSE_POINTS) + 4


def test_nan_time_is_refused(mission):
    with pytest.raises(ValueError):
        mission.sample(math.nan)


# --- hover and circle -------------------------------------------------------------------


def test_hover_holds_its_position():
    trajectory = hover_trajectory((1.0, -2.0, 3.0), 20.0, yaw_rad=0.3)
    assert trajectory.duration_s == 20.0
    for t_s in (0.0, 7.3, 20.0, 50.0):
        setpoint = trajectory.sample(t_s)
        assert setpoint.position_m == (1.0, -2.0, 3.0)
        assert setpoint.velocity_mps == (0.0, 0.0, 0.0)
        assert setpoint.acceleration_mps2 == (0.0, 0.0, 0.0)
        assert setpoint.yaw_rad == 0.3


def test_horizontal_circle_radius_plane_period_and_bounds():
    radius, speed, laps = 2.0, 0.5, 2.0
    trajectory = circle_trajectory((1.0, -1.0, 4.0), radius, speed, laps,
                                   max_acceleration_mps2=MAX_ACCELERATION_MPS2)
    circle = trajectory.segments[0]
    assert trajectory.sample(0.0).position_m == pytest.approx((3.0, -1.0, 4.0), abs=1e-12)
    period_s = 2 * math.pi * radius / speed
    assert trajectory.duration_s == pytest.approx(laps * period_s + circle.profile.ramp_s,
                                                  rel=1e-12)
    for t_s in np.linspace(0.0, trajectory.duration_s, 1500):
        setpoint = trajectory.sample(t_s)
        x, y, z = setpoint.position_m
        assert z == pytest.approx(4.0, abs=1e-12)
        assert math.hypot(x - 1.0, y + 1.0) == pytest.approx(radius, abs=1e-12)
        assert setpoint.velocity_mps[2] == 0.0
        assert np.linalg.norm(setpoint.velocity_mps) <= speed + 1e-12
        assert np.linalg.norm(setpoint.acceleration_mps2) <= MAX_ACCELERATION_MPS2 + 1e-12

    # Period: successive crossings of the −x side (angle π) during the cruise.
    def y_offset(t):
        return trajectory.sample(t).position_m[1] + 1.0

    first = brentq(y_offset, 0.3 * period_s, 0.7 * period_s, xtol=1e-13)
    second = brentq(y_offset, 1.3 * period_s, 1.7 * period_s, xtol=1e-13)
    assert trajectory.sample(first).position_m[0] < 1.0  # on the −x side both times
    assert second - first == pytest.approx(period_s, rel=1e-9)
    # Counter-clockwise seen from above: at the entry point it moves towards +y.
    assert trajectory.sample(1.0).velocity_mps[1] > 0.0


def test_circle_from_params_approaches_from_its_start(reference_params):
    values = {**reference_params, "trajectory": "circle"}
    trajectory = trajectory_from_params(values)
    assert [s.label for s in trajectory.segments] == ["approach", "circle"]
    assert trajectory.sample(0.0).position_m == (0.0, 0.0, 0.0)
    t_entry = trajectory.segment_start_times_s[1]
    assert trajectory.sample(t_entry).position_m == pytest.approx((2.0, 0.0, 5.0), abs=1e-9)
    assert trajectory.sample(1e4).position_m == pytest.approx((2.0, 0.0, 5.0), abs=1e-9)


def test_hover_from_params(reference_params):
    trajectory = trajectory_from_params({**reference_params, "trajectory": "hover"})
    assert trajectory.duration_s == 20.0
    assert trajectory.sample(10.0).position_m == (0.0, 0.0, 5.0)


# --- bad parameters ---------------------------------------------------------------------


@pytest.mark.parametrize("trajectory, key, value", [
    ("mission", "trajectory", "spiral"),
    ("mission", "yaw_rad", math.nan),
    ("mission", "mission.cruise_speed_mps", -0.5),
    ("mission", "mission.cruise_speed_mps", 1.0),       # 1²/2.5 = 0.4 m/s² ≥ 0.25 on the circle
    ("mission", "mission.max_acceleration_mps2", 0.0),
    ("mission", "mission.descent_speed_mps", 0.0),
    ("mission", "mission.hold_s", -1.0),
    ("mission", "mission.final_hold_s", "long"),
    ("mission", "mission.circle_radius_m", 0.0),
    ("mission", "mission.circle_radius_m", 6.0),        # the circle would dip below z = 0
    ("mission", "mission.circle_laps", 0.0),
    ("mission", "mission.circle_axis", [0.0, 0.0, 0.0]),
    ("mission", "mission.circle_start_direction", [1.0, 0.0, 0.0]),  # along the axis
    ("mission", "mission.landing_m", [2.5, 2.5]),
    ("mission", "mission.landing_m", [2.5, 2.5, -1.0]),
    ("mission", "mission.start_m", [0.0, math.inf, 0.0]),
    ("hover", "hover.duration_s", 0.0),
    ("hover", "hover.position_m", "up"),
    ("circle", "circle.speed_mps", 1.0),                # 1²/2 = 0.5 m/s² ≥ 0.25
    ("circle", "circle.laps", -1.0),
    ("circle", "circle.radius_m", -2.0),
    ("circle", "circle.center_m", [0.0, 0.0, -5.0]),
])
def test_bad_parameters_raise_naming_the_key(reference_params, trajectory, key, value):
    values = {**reference_params, "trajectory": trajectory, key: value}
    with pytest.raises(ParameterError, match=f"'{key}"):
        trajectory_from_params(values)


def test_missing_parameter_raises_naming_the_key(reference_params):
    values = {k: v for k, v in reference_params.items() if k != "mission.climb_to_m"}
    with pytest.raises(ParameterError, match="'mission.climb_to_m'"):
        trajectory_from_params(values)
