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

"""Tests of the sensor models: scheduling, noise statistics, geodesy, IMU physics, seeding."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.spatial.transform import Rotation
from scipy.stats import chi2

from quad_ros.core.params.getters import ParameterError
from quad_ros.core.params.files import load_profile
from quad_ros.core.rng import make_rng
from quad_ros.core.sensors.spec import UNKNOWN_COVARIANCE, RateSchedule, Truth
from quad_ros.core.geodesy import GeodeticDatum, enu_to_fix, fix_to_enu
from quad_ros.core.sensors.gps import GpsParams, GpsSensor
from quad_ros.core.sensors.gyro import GyroParams, GyroSensor
from quad_ros.core.sensors.imu import ImuParams, ImuSensor

#: Normal quantile of the mean and correlation bounds: |Z| > 5 has probability 5.7e-7.
Z_BOUND = 5.0
#: Tail probability of each side of the chi-square variance bounds.
CHI2_TAIL = 1e-6

G = 9.8
DATUM = GeodeticDatum(47.397742, 8.545594, 488.0)
# WGS84 ellipsoid, for the independent geodesy check.
WGS84_A = 6378137.0
WGS84_F = 1.0 / 298.257223563
WGS84_E2 = WGS84_F * (2.0 - WGS84_F)


def state_with(attitude=(0.0, 0.0, 0.0), rates=(0.0, 0.0, 0.0)) -> list[float]:
    """A 12-state vector at the origin with the given Euler angles and body rates."""
    return [0.0] * 6 + list(attitude) + list(rates)


def at(position_enu_m) -> Truth:
    """The truth of a vehicle at rest, level, at ``position_enu_m``."""
    return Truth([*position_enu_m] + [0.0] * 9)


def assert_gaussian(errors: np.ndarray, sigma: float) -> None:
    """Zero-mean, variance-σ² check of 1-D ``errors`` (N samples).

    Mean: within Z_BOUND·σ/√N. Variance: Σe²/σ² ~ χ²(N) (known zero mean), within
    its CHI2_TAIL and 1 − CHI2_TAIL quantiles.
    """
    n = errors.size
    assert abs(errors.mean()) < Z_BOUND * sigma / math.sqrt(n)
    statistic = float(np.sum(errors ** 2)) / sigma ** 2
    assert chi2.ppf(CHI2_TAIL, n) < statistic < chi2.ppf(1.0 - CHI2_TAIL, n)


def assert_uncorrelated(errors: np.ndarray) -> None:
    """Columns of ``errors`` (N, k) pairwise uncorrelated: |r|·√N < Z_BOUND."""
    r = np.corrcoef(errors.T)
    n = errors.shape[0]
    off_diagonal = r[~np.eye(r.shape[0], dtype=bool)]
    assert np.max(np.abs(off_diagonal)) < Z_BOUND / math.sqrt(n)


# --- seeding --------------------------------------------------------------------------


def test_make_rng_is_reproducible_and_separates_components_and_runs():
    reference = make_rng(3, 1).standard_normal(10_000)
    np.testing.assert_array_equal(reference, make_rng(3, 1).standard_normal(10_000))
    others = [make_rng(3, 2), make_rng(4, 1), make_rng(1, 3)]
    for other in others:
        stream = other.standard_normal(10_000)
        assert not np.array_equal(stream, reference)
        assert abs(np.corrcoef(stream, reference)[0, 1]) < Z_BOUND / math.sqrt(10_000)


@pytest.mark.parametrize("run_seed, component_seed", [(-1, 0), (0, -3), (1.5, 0), (True, 0)])
def test_make_rng_rejects_bad_seeds(run_seed, component_seed):
    with pytest.raises(ParameterError, match="seed"):
        make_rng(run_seed, component_seed)


def test_sensors_with_the_same_seed_repeat_and_differ_between_kinds():
    state = state_with((0.1, -0.2, 0.3), (0.01, 0.02, 0.03))
    a = ImuSensor.seeded(ImuParams(), 7)
    b = ImuSensor.seeded(ImuParams(), 7)
    c = ImuSensor.seeded(ImuParams(), 8)
    samples_a = [a.measure(Truth(state, (0.0, 0.0, 0.0), G)) for _ in range(50)]
    assert samples_a == [b.measure(Truth(state, (0.0, 0.0, 0.0), G)) for _ in range(50)]
    assert all(x != y for x, y in zip(samples_a, (c.measure(Truth(state, (0.0, 0.0, 0.0), G))
                                                  for _ in range(50))))
    # The gyro (seed 3) and the IMU (seed 2) of one run draw different noise.
    gyro = GyroSensor.seeded(GyroParams(sigma_radps=1.0), 7)
    imu = ImuSensor.seeded(ImuParams(orientation_sigma_rad=0.0, specific_force_sigma_mps2=1.0), 7)
    gyro_noise = gyro.measure(Truth(state_with())).rates_body_radps
    imu_noise = imu.measure(Truth(state_with(), (0.0, 0.0, -G), G)).specific_force_body_mps2
    assert gyro_noise != pytest.approx(imu_noise, abs=1e-6)


# --- scheduling -----------------------------------------------------------------------


@pytest.mark.parametrize("rate_hz, step_hz, duration_s", [
    (10.0, 1000.0, 1000.0),   # GPS at the physics rate
    (100.0, 100.0, 3600.0),   # sensor rate equal to the step rate, an hour long
    (30.0, 1000.0, 90.0),     # a period that is not a whole number of steps
    (100.0, 1000.0, 100.0),
])
def test_schedule_gives_rate_times_duration_samples(rate_hz, step_hz, duration_s):
    schedule = RateSchedule(rate_hz)
    steps = round(step_hz * duration_s)
    sample_times = [k / step_hz for k in range(steps) if schedule.due(k / step_hz)]
    assert len(sample_times) == round(rate_hz * duration_s)
    # The n-th sample is taken at the first step at or after n / rate.
    expected = np.ceil(np.arange(len(sample_times)) / rate_hz * step_hz - 1e-6) / step_hz
    np.testing.assert_allclose(sample_times, expected, atol=1e-9)
    assert schedule.next_time_s == pytest.approx(duration_s, abs=1e-9)


def test_schedule_skips_missed_instants_instead_of_bursting():
    schedule = RateSchedule(100.0)
    calls = [0.25 * k for k in range(40)]
    assert all(schedule.due(t) for t in calls)  # one sample per call, 25 instants apart
    assert not schedule.due(calls[-1])          # the same instant is not taken twice
    assert schedule.next_time_s == pytest.approx(calls[-1] + 0.01)
    schedule.reset(5.0)
    assert schedule.next_time_s == pytest.approx(5.0)
    assert not schedule.due(4.999)
    assert schedule.due(5.0)


def test_sensor_due_follows_its_rate():
    gps = GpsSensor.seeded(GpsParams(rate_hz=5.0), 0)
    assert gps.rate_hz == 5.0
    assert sum(gps.due(k / 1000.0) for k in range(10_000)) == 50


# --- GPS ------------------------------------------------------------------------------


def test_gps_round_trip_is_below_a_millimetre():
    rng = np.random.default_rng(12)
    for e, n, u in rng.uniform([-5000.0, -5000.0, -100.0], [5000.0, 5000.0, 500.0], (200, 3)):
        back = fix_to_enu(*enu_to_fix((e, n, u), DATUM), DATUM)
        assert math.dist(back, (e, n, u)) < 1e-3


def test_gps_geodesy_against_the_ellipsoid_radii():
    # Small offsets around the datum: Δlat = n / (M + h), Δlon = e / ((N + h)·cos φ),
    # with M, N the meridian and prime-vertical radii of curvature of WGS84.
    gps = GpsSensor(GpsParams(sigma_m=(0.0, 0.0, 0.0), datum=DATUM), make_rng(0, 0))
    phi = math.radians(DATUM.latitude_deg)
    w = 1.0 - WGS84_E2 * math.sin(phi) ** 2
    meridian = WGS84_A * (1.0 - WGS84_E2) / w ** 1.5
    prime_vertical = WGS84_A / math.sqrt(w)
    h = DATUM.altitude_m

    north = gps.measure(at((0.0, 100.0, 0.0)))
    assert math.radians(north.latitude_deg - DATUM.latitude_deg) == pytest.approx(
        100.0 / (meridian + h), rel=1e-6)
    assert north.longitude_deg == pytest.approx(DATUM.longitude_deg, abs=1e-12)
    east = gps.measure(at((100.0, 0.0, 0.0)))
    assert math.radians(east.longitude_deg - DATUM.longitude_deg) == pytest.approx(
        100.0 / ((prime_vertical + h) * math.cos(phi)), rel=1e-6)
    up = gps.measure(at((0.0, 0.0, 10.0)))
    assert up.altitude_m == pytest.approx(h + 10.0, abs=1e-6)
    assert (up.latitude_deg, up.longitude_deg) == pytest.approx(
        (DATUM.latitude_deg, DATUM.longitude_deg), abs=1e-10)


def test_gps_noise_in_metres_matches_sigma_per_axis():
    sigma = (0.3, 0.5, 1.2)
    gps = GpsSensor(GpsParams(sigma_m=sigma, datum=DATUM), make_rng(5, 1))
    truth = np.array([120.0, -45.0, 7.0])
    n = 10_000
    errors = np.array([fix_to_enu(f.latitude_deg, f.longitude_deg, f.altitude_m, DATUM)
                       for f in (gps.measure(at(truth)) for _ in range(n))]) - truth
    for axis in range(3):
        assert_gaussian(errors[:, axis], sigma[axis])
    assert_uncorrelated(errors)
    fix = gps.measure(at(truth))
    np.testing.assert_allclose(np.reshape(fix.covariance_enu_m2, (3, 3)),
                               np.diag(np.square(sigma)), rtol=1e-15)


# --- IMU ------------------------------------------------------------------------------


def noiseless_imu() -> ImuSensor:
    return ImuSensor(ImuParams(orientation_sigma_rad=0.0, specific_force_sigma_mps2=0.0),
                     make_rng(0, 0))


def test_imu_at_rest_level_reads_plus_g_up():
    sample = noiseless_imu().measure(Truth(state_with(), (0.0, 0.0, 0.0), G))
    assert sample.specific_force_body_mps2 == pytest.approx((0.0, 0.0, G), abs=1e-15)
    assert sample.orientation_xyzw == pytest.approx((0.0, 0.0, 0.0, 1.0), abs=1e-15)


def test_imu_in_free_fall_reads_zero():
    sample = noiseless_imu().measure(Truth(state_with((0.4, -0.3, 2.0)), (0.0, 0.0, -G), G))
    assert sample.specific_force_body_mps2 == pytest.approx((0.0, 0.0, 0.0), abs=1e-14)


def test_imu_matches_scipy_for_tilted_accelerating_states():
    rng = np.random.default_rng(21)
    imu = noiseless_imu()
    for _ in range(100):
        phi, theta = rng.uniform(-1.2, 1.2, 2)
        psi = rng.uniform(-math.pi, math.pi)
        acceleration = rng.normal(0.0, 3.0, 3)
        sample = imu.measure(Truth(state_with((phi, theta, psi)), tuple(acceleration), G))
        rotation = Rotation.from_euler("ZYX", [psi, theta, phi])  # body → world
        expected_force = rotation.inv().apply(acceleration + np.array([0.0, 0.0, G]))
        np.testing.assert_allclose(sample.specific_force_body_mps2, expected_force, atol=1e-12)
        expected_quaternion = rotation.as_quat()  # scipy's order is (x, y, z, w) too
        q = np.array(sample.orientation_xyzw)
        sign = 1.0 if np.dot(q, expected_quaternion) >= 0 else -1.0
        np.testing.assert_allclose(sign * q, expected_quaternion, atol=1e-12)


def test_imu_noise_matches_sigmas():
    params = ImuParams(orientation_sigma_rad=0.01, specific_force_sigma_mps2=0.05)
    imu = ImuSensor(params, make_rng(9, 2))
    attitude = np.array([0.2, -0.1, 1.0])
    acceleration = (0.5, -0.2, 1.0)
    n = 20_000
    samples = [imu.measure(Truth(state_with(tuple(attitude)), acceleration, G))
               for _ in range(n)]
    # Euler angles back from the quaternions, independently of the code under test.
    yaw_pitch_roll = Rotation.from_quat([s.orientation_xyzw for s in samples]).as_euler("ZYX")
    angle_errors = yaw_pitch_roll[:, ::-1] - attitude
    truth_force = noiseless_imu().measure(Truth(state_with(tuple(attitude)), acceleration, G))
    force_errors = (np.array([s.specific_force_body_mps2 for s in samples])
                    - np.array(truth_force.specific_force_body_mps2))
    for axis in range(3):
        assert_gaussian(angle_errors[:, axis], 0.01)
        assert_gaussian(force_errors[:, axis], 0.05)
    assert_uncorrelated(np.hstack([angle_errors, force_errors]))
    np.testing.assert_allclose(samples[0].orientation_covariance,
                               np.diag([1e-4] * 3).ravel(), rtol=1e-12)
    np.testing.assert_allclose(samples[0].specific_force_covariance,
                               np.diag([0.0025] * 3).ravel(), rtol=1e-12)


# --- gyro -----------------------------------------------------------------------------


def test_gyro_noise_matches_sigma_around_the_true_rates():
    gyro = GyroSensor(GyroParams(sigma_radps=0.005), make_rng(2, 3))
    rates = np.array([0.3, -0.7, 1.9])
    n = 20_000
    errors = np.array([gyro.measure(Truth(state_with(rates=tuple(rates)))).rates_body_radps
                       for _ in range(n)]) - rates
    for axis in range(3):
        assert_gaussian(errors[:, axis], 0.005)
    assert_uncorrelated(errors)
    np.testing.assert_allclose(gyro.measure(Truth(state_with())).covariance,
                               np.diag([0.005 ** 2] * 3).ravel(), rtol=1e-12)


def test_noiseless_gyro_reads_the_state_rates():
    gyro = GyroSensor(GyroParams(sigma_radps=0.0), make_rng(0, 0))
    rates = gyro.measure(Truth(state_with(rates=(0.1, 0.2, -0.3)))).rates_body_radps
    assert rates == (0.1, 0.2, -0.3)


def test_unknown_covariance_follows_rep145():
    assert UNKNOWN_COVARIANCE[0] == -1.0 and len(UNKNOWN_COVARIANCE) == 9


# --- parameters -----------------------------------------------------------------------


def test_default_profile_gives_the_specified_sensors():
    gps = GpsParams.from_params(load_profile("default", "gps"))
    imu = ImuParams.from_params(load_profile("default", "imu"))
    gyro = GyroParams.from_params(load_profile("default", "gyro"))
    # docs/model.md, "Sensors": the default profile.
    assert (gps.rate_hz, gps.sigma_m) == (10.0, (0.5, 0.5, 0.5))
    assert (imu.rate_hz, imu.orientation_sigma_rad, imu.specific_force_sigma_mps2) == (
        100.0, 0.01, 0.05)
    assert (gyro.rate_hz, gyro.sigma_radps) == (100.0, 0.005)
    assert len({gps.seed, imu.seed, gyro.seed}) == 3  # independent streams
    # The dataclass defaults are the default profile.
    assert (gps, imu, gyro) == (GpsParams(), ImuParams(), GyroParams())


@pytest.mark.parametrize("node, build, key, value", [
    ("gps", GpsParams.from_params, "gps_rate_hz", 0.0),
    ("gps", GpsParams.from_params, "sigma_m", [0.5, -0.5, 0.5]),
    ("gps", GpsParams.from_params, "sigma_m", [0.5, 0.5]),
    ("gps", GpsParams.from_params, "map_datum.latitude_deg", 91.0),
    ("gps", GpsParams.from_params, "map_datum.longitude_deg", -180.5),
    ("gps", GpsParams.from_params, "map_datum.altitude_m", float("inf")),
    ("gps", GpsParams.from_params, "seed", -1),
    ("imu", ImuParams.from_params, "imu_rate_hz", -100.0),
    ("imu", ImuParams.from_params, "orientation_sigma_rad", -0.01),
    ("imu", ImuParams.from_params, "specific_force_sigma_mps2", "0.05"),
    ("gyro", GyroParams.from_params, "gyro_rate_hz", float("nan")),
    ("gyro", GyroParams.from_params, "sigma_radps", -1e-3),
    ("gyro", GyroParams.from_params, "seed", 2.0),
])
def test_bad_parameters_name_the_key(node, build, key, value):
    values = load_profile("default", node)
    values[key] = value
    with pytest.raises(ParameterError, match=f"'{key}"):
        build(values)


@pytest.mark.parametrize("node, build", [
    ("gps", GpsParams.from_params), ("imu", ImuParams.from_params),
    ("gyro", GyroParams.from_params)])
def test_missing_rate_names_the_key(node, build):
    values = load_profile("default", node)
    del values[f"{node}_rate_hz"]
    with pytest.raises(ParameterError, match=f"'{node}_rate_hz'"):
        build(values)
