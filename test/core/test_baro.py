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

"""The barometer: the ISA formula and its inverse against independent references,
the noise and the offset, its parameters, the height update's checks and its
analytic effect on the filter, and the mission flown with and without it in the
core loop (through the graph: ``graph/test_baro.py``).

Its faults, its codec and its node's parameters are covered with the other
sensors' (``test_faults.py``, ``nodes/test_wire.py``,
``packaging/test_parameter_descriptors.py``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.stats import chi2

from quad_ros.core import sensors
from quad_ros.core.closed_loop import simulate
from quad_ros.core.estimation.config import estimator_config
from quad_ros.core.estimation.fusion import TickFusion
from quad_ros.core.estimation.gates import ACCEPTED, INNOVATION, INVALID_COVARIANCE
from quad_ros.core.geodesy import GeodeticDatum
from quad_ros.core.params.files import load_profile, load_run_parameters, merge_sections
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.params.limits import check_limits
from quad_ros.core.params.read_only import read_only_reason
from quad_ros.core.rng import make_rng
from quad_ros.core.sensors.baro import (BaroParams, BaroSample, BaroSensor, fuse_height,
                                        height_m, pressure_pa, pressure_slope_papm)
from quad_ros.core.sensors.checks import INVALID, MARKED_UNKNOWN, NONFINITE
from quad_ros.core.sensors.spec import Fusion, RateSchedule, Truth
from quad_ros.ros import registry

#: Normal quantile of the mean bounds: |Z| > 5 has probability 5.7e-7.
Z_BOUND = 5.0
#: Tail probability of each side of the chi-square variance bounds.
CHI2_TAIL = 1e-6
DATUM = GeodeticDatum()
#: The ISA constants, written out here rather than taken from the code under test.
P0, T0, L, G0, M, R = 101325.0, 288.15, 0.0065, 9.80665, 0.0289644, 8.3144598
#: U.S. Standard Atmosphere 1976, pressure at geopotential heights, Pa, to the
#: table's five figures.
STANDARD_ATMOSPHERE_PA = {0.0: 101325.0, 500.0: 95461.0, 1000.0: 89875.0}
USE_BARO = {"/**/estimator": {"use_baro": True}}


def at_height(z_m: float) -> Truth:
    """The truth of a vehicle at rest, level, at height ``z_m`` of the map frame."""
    return Truth([0.0, 0.0, z_m] + [0.0] * 9)


# --- the formula ------------------------------------------------------------------------


@pytest.mark.parametrize("height, table", sorted(STANDARD_ATMOSPHERE_PA.items()))
def test_the_pressure_is_the_standard_atmosphere_tables(height, table):
    assert abs(pressure_pa(height) - table) <= 0.5  # the table's last figure


def test_the_pressure_solves_the_hydrostatic_equation_of_the_troposphere():
    # dp/dh = −ρ g0 = −p g0 M / (R T(h)), T falling by L per metre: integrated
    # numerically from sea level, independently of the closed form.
    heights = np.linspace(-2000.0, 11000.0, 27)
    solution = solve_ivp(lambda h, p: -p * G0 * M / (R * (T0 - L * h)), (0.0, heights[-1]),
                         [P0], t_eval=heights[heights >= 0.0], rtol=1e-12, atol=1e-9)
    below = solve_ivp(lambda h, p: -p * G0 * M / (R * (T0 - L * h)), (0.0, heights[0]),
                      [P0], t_eval=heights[heights < 0.0][::-1], rtol=1e-12, atol=1e-9)
    for h, p in [*zip(solution.t, solution.y[0]), *zip(below.t, below.y[0])]:
        assert pressure_pa(h) == pytest.approx(p, rel=1e-9), h


def test_the_height_inverts_the_pressure_to_a_nanometre():
    for h in np.linspace(-2000.0, 11000.0, 1301):
        assert abs(height_m(pressure_pa(h)) - h) < 1e-9, h
    assert height_m(P0) == 0.0


def test_the_slope_is_the_derivative_of_the_pressure():
    for h in (-1500.0, 0.0, 488.0, 3000.0, 10500.0):
        step = 1e-3
        central = (pressure_pa(h + step) - pressure_pa(h - step)) / (2.0 * step)
        assert pressure_slope_papm(pressure_pa(h)) == pytest.approx(central, rel=1e-8), h
    # About 11.5 Pa per metre at the default datum: 1.2 Pa is about 0.1 m.
    assert pressure_slope_papm(pressure_pa(DATUM.altitude_m)) == pytest.approx(-11.46, abs=0.01)


# --- the sensor ---------------------------------------------------------------------------


def samples_of(params: BaroParams, z_m: float, count: int, run_seed: int = 3) -> np.ndarray:
    sensor = BaroSensor.seeded(params, run_seed)
    return np.array([sensor.measure(at_height(z_m)).fluid_pressure_pa for _ in range(count)])


def test_the_sensor_reads_the_pressure_of_the_datum_altitude_plus_the_height():
    params = BaroParams(sigma_pa=1e-9)
    for z in (0.0, 2.5, 40.0):
        (p,) = samples_of(params, z, 1)
        assert p == pytest.approx(pressure_pa(DATUM.altitude_m + z), abs=1e-6)
    other = BaroParams(sigma_pa=1e-9, datum=GeodeticDatum(altitude_m=0.0))
    assert samples_of(other, 0.0, 1)[0] == pytest.approx(P0, abs=1e-6)


def test_the_noise_is_one_standard_normal_per_sample_of_sigma_around_the_pressure():
    n, params = 20_000, BaroParams()
    errors = samples_of(params, 5.0, n) - pressure_pa(DATUM.altitude_m + 5.0)
    sigma = params.sigma_pa
    assert abs(errors.mean()) < Z_BOUND * sigma / math.sqrt(n)
    statistic = float(np.sum(errors ** 2)) / sigma ** 2
    assert chi2.ppf(CHI2_TAIL, n) < statistic < chi2.ppf(1.0 - CHI2_TAIL, n)
    # Exactly the sensor's stream, one draw a sample.
    normals = make_rng(3, params.seed).standard_normal(n)
    np.testing.assert_allclose(errors, sigma * normals, rtol=0, atol=1e-9)
    sample = BaroSensor.seeded(params, 3).measure(at_height(5.0))
    assert sample.variance_pa2 == pytest.approx(1.44, rel=1e-15)


def test_the_bias_offsets_every_sample_and_leaves_the_noise():
    n = 20_000
    biased = samples_of(BaroParams(bias_pa=25.0), 5.0, n)
    plain = samples_of(BaroParams(), 5.0, n)
    np.testing.assert_allclose(biased - plain, 25.0, rtol=0, atol=1e-9)
    offset = biased - pressure_pa(DATUM.altitude_m + 5.0)
    assert abs(offset.mean() - 25.0) < Z_BOUND * 1.2 / math.sqrt(n)


def test_the_outage_sample_is_a_nan_pressure_of_unknown_variance():
    sample = BaroSensor.seeded(BaroParams(), 0).invalid_sample()
    assert math.isnan(sample.fluid_pressure_pa) and sample.variance_pa2 == 0.0


# --- parameters -----------------------------------------------------------------------------


def test_the_default_profile_gives_the_specified_barometer():
    params = BaroParams.from_params(load_profile("default", "baro"))
    assert (params.rate_hz, params.sigma_pa, params.bias_pa) == (20.0, 1.2, 0.0)
    assert params.datum == DATUM and params == BaroParams()
    seeds = [load_profile("default", name)["seed"] for name in sensors.NAMES]
    assert len(set(seeds)) == len(seeds)  # independent streams
    shared = load_profile("default", "plant")
    assert params.rate_hz <= shared["control_rate_hz"]


@pytest.mark.parametrize("key, value", [
    ("baro_rate_hz", 0.0), ("sigma_pa", 0.0), ("sigma_pa", -1.2), ("sigma_pa", "1.2"),
    ("bias_pa", math.nan), ("seed", -1), ("map_datum.altitude_m", math.inf)])
def test_bad_parameters_name_the_key(key, value):
    values = {**load_profile("default", "baro"), key: value}
    with pytest.raises(ParameterError, match=f"'{key}'"):
        BaroParams.from_params(values)


def test_a_missing_rate_names_the_key():
    values = load_profile("default", "baro")
    del values["baro_rate_hz"]
    with pytest.raises(ParameterError, match="'baro_rate_hz'"):
        BaroParams.from_params(values)


# Two rules outside the sensor's files, derived from the catalog.


def test_the_rate_is_at_most_the_control_rate():
    values = {**load_profile("default", "baro"), "baro_rate_hz": 200.0}
    with pytest.raises(ParameterError, match="'baro_rate_hz'"):
        check_limits(values)


def test_use_baro_is_read_only_while_running():
    # Set false while running, the estimator would stay subscribed to a sensor it has
    # no rate for; it is a fusion switch, read-only as use_specific_force is.
    assert read_only_reason("use_baro") is not None
    assert read_only_reason("use_specific_force") is not None


# --- the height update ----------------------------------------------------------------------


class Recorder:
    """A filter that records the direct measurement it is given."""

    def __init__(self):
        self.calls = []

    def update_block(self, z, block, R, gate):
        self.calls.append((z, block, R, gate))
        return ACCEPTED


def estimator_values(**changes) -> dict:
    return {**load_profile("default", "estimator"), "use_baro": True, **changes}


def test_a_pressure_becomes_the_height_of_the_map_frame_with_its_variance_carried():
    kalman, fusion = Recorder(), Fusion(25.0, None, DATUM)
    for z in (-0.5, 0.0, 3.0, 120.0):
        pressure = pressure_pa(DATUM.altitude_m + z)
        assert fuse_height(kalman, BaroSample(pressure, 1.44), fusion) == ACCEPTED
        (value,), block, ((variance,),), gate = kalman.calls[-1]
        assert abs(value - z) < 1e-9 and block == slice(2, 3) and gate == 25.0
        # σ_z = σ_p / |dp/dh|, the slope by finite differences here.
        slope = (pressure_pa(DATUM.altitude_m + z + 1e-3)
                 - pressure_pa(DATUM.altitude_m + z - 1e-3)) / 2e-3
        assert variance == pytest.approx(1.44 / slope ** 2, rel=1e-7)
    assert math.sqrt(kalman.calls[1][2][0][0]) == pytest.approx(0.1047, abs=1e-4)


@pytest.mark.parametrize("pressure, variance, reason", [
    (math.nan, 0.0, MARKED_UNKNOWN),  # the outage sample
    (95_000.0, 0.0, MARKED_UNKNOWN),  # FluidPressure: a variance of 0 is unknown
    (95_000.0, -1.0, MARKED_UNKNOWN),  # REP-145's not provided
    (math.nan, 1.44, NONFINITE), (math.inf, 1.44, NONFINITE), (95_000.0, math.nan, NONFINITE),
    (95_000.0, math.inf, NONFINITE),
    (0.0, 1.44, INVALID), (-95_000.0, 1.44, INVALID), (1e-300, 1.44, INVALID),
    (20_000.0, 1.44, INVALID),  # above the tropopause
    (2e5, 1.44, INVALID), (1e308, 1.44, INVALID),  # below the formula's lowest height
    ("high", 1.44, INVALID), (None, 1.44, INVALID), (95_000.0, [1.44], INVALID),
    (95_000.0, -0.5, INVALID_COVARIANCE),
])
def test_what_is_no_pressure_reading_is_refused_and_the_filter_left_alone(
        pressure, variance, reason):
    config = estimator_config(estimator_values())
    kalman = config.make_filter()
    x, P = kalman.x, kalman.P
    fusion = Fusion(config.fusion.channels_of("baro")[0].gate, None, config.datum)
    assert fuse_height(kalman, BaroSample(pressure, variance), fusion) == reason
    np.testing.assert_array_equal(kalman.x, x)
    np.testing.assert_array_equal(kalman.P, P)


def test_a_good_reading_moves_the_height_by_the_kalman_gain_and_a_wild_one_is_gated():
    config = estimator_config(estimator_values())
    gate = config.fusion.channels_of("baro")[0].gate
    assert gate == pytest.approx(25.0, rel=1e-9)  # 5 σ on one value
    kalman = config.make_filter([0.0, 0.0, 2.0] + [0.0] * 9)
    P = kalman.P
    prior = P[2, 2]
    z, sigma_p = 2.3, 1.2
    pressure = pressure_pa(DATUM.altitude_m + z)
    r = sigma_p ** 2 / pressure_slope_papm(pressure) ** 2
    result = fuse_height(kalman, BaroSample(pressure, sigma_p ** 2), Fusion(gate, None, DATUM))
    assert result == ACCEPTED
    # One value on one state: gain P22 / (P22 + r), and the state's variance P22 r / (P22 + r).
    assert kalman.x[2] == pytest.approx(2.0 + prior / (prior + r) * 0.3, abs=1e-9)
    assert 2.0 < kalman.x[2] < 2.3
    assert kalman.P[2, 2] == pytest.approx(prior * r / (prior + r), rel=1e-9)
    assert kalman.last_nis == pytest.approx(0.3 ** 2 / (prior + r), rel=1e-6)
    # The other states move by their covariance with the height only.
    moved = np.flatnonzero(np.abs(kalman.x - np.array([0.0, 0.0, 2.0] + [0.0] * 9)) > 0)
    assert set(moved) <= set(np.flatnonzero(P[:, 2]))
    # 5.1 σ of the innovation away: refused at the gate, nothing changes.
    x, P = kalman.x, kalman.P
    far = kalman.x[2] + 5.1 * math.sqrt(P[2, 2] + r)
    result = fuse_height(kalman, BaroSample(pressure_pa(DATUM.altitude_m + far), sigma_p ** 2),
                         Fusion(gate, None, DATUM))
    assert result == INNOVATION and kalman.last_nis > gate
    np.testing.assert_array_equal(kalman.x, x)
    np.testing.assert_array_equal(kalman.P, P)


def test_the_channel_is_off_by_default_and_the_estimator_subscribes_only_when_it_is_on():
    defaults = load_profile("default", "estimator")
    assert defaults["use_baro"] is False and defaults["innovation_gate.baro_sd"] == 5.0
    assert "baro" not in [spec.name for spec in TickFusion(defaults).sensors]
    assert [spec.name for spec in TickFusion(estimator_values()).sensors] == list(sensors.NAMES)
    estimator = registry.NODES["estimator"]
    topics = [e.topic for e in estimator.subscriptions(defaults)]
    assert "baro/pressure" not in topics and "gps/fix" in topics
    assert "baro/pressure" in [e.topic for e in estimator.subscriptions(estimator_values())]
    node = registry.NODES["baro"]
    assert [(e.topic, e.type_name) for e in node.publishes] == [
        ("baro/pressure", "sensor_msgs/msg/FluidPressure")]
    assert [e.topic for e in node.subscribes] == ["ground_truth/odom"]


# --- the mission, with and without it ------------------------------------------------------


def height_rmse(result) -> float:
    return float(np.sqrt(np.mean((result.estimate[:, 2] - result.state[:, 2]) ** 2)))


def due_samples(rate_hz: float, ticks: int, period_s: float) -> int:
    schedule = RateSchedule(rate_hz)
    return sum(schedule.due(k * period_s) for k in range(ticks))


@pytest.fixture(scope="module")
def missions(mission_noisy):
    sections = load_run_parameters("mission_noisy")
    return {"without": mission_noisy,
            "with": simulate(merge_sections(sections, USE_BARO), seed=0)}


def test_the_mission_flies_on_the_barometer_with_every_sample_fused(missions):
    result = missions["with"]
    counts = result.extra["estimator_counts"]
    ticks = len(result.time_s)
    rates = load_profile("default", "baro")
    rate_hz, period_s = rates["baro_rate_hz"], 1.0 / rates["control_rate_hz"]
    every = round(rates["control_rate_hz"] / rate_hz)  # ticks between two samples
    assert counts["baro_accepted"] == due_samples(rate_hz, ticks, period_s) == len(
        range(0, ticks, every))
    assert counts["baro_rejected"] == 0
    assert not any(v for k, v in counts.items() if k.endswith("_rejected"))
    dof, _, nis = result.extra["nis"]["baro"]
    assert dof == 1 and nis.size == counts["baro_accepted"]
    # The NIS of a consistent one-value update averages 1; the wind and the GPS
    # height the filter weighs it against leave it near there.
    assert 0.5 < float(np.mean(nis)) < 2.0
    with_baro, without = height_rmse(result), height_rmse(missions["without"])
    print(f"height rmse: {with_baro:.4f} m with the barometer, {without:.4f} m without")
    assert with_baro <= without
    metrics = result.metrics()
    assert metrics["estimation_rmse_m"] <= missions["without"].metrics()["estimation_rmse_m"]
    assert metrics["landing_error_m"] < 0.2


def figures(result) -> dict:
    """A run's figures but for its wall time."""
    return {k: v for k, v in result.metrics().items()
            if k not in ("wall_time_s", "real_time_factor")}


def test_without_use_baro_the_estimator_is_the_one_of_the_catalog_without_it(
        missions, monkeypatch):
    sections = load_run_parameters("mission_noisy")
    default = missions["without"]
    # use_baro: false is the default: the same parameters, so the same flight.
    assert merge_sections(sections, {"/**/estimator": {"use_baro": False}}) == sections
    monkeypatch.setattr(sensors, "NAMES", tuple(n for n in sensors.NAMES if n != "baro"))
    before = simulate(sections, seed=0)
    assert figures(before) == figures(default)
    np.testing.assert_array_equal(before.estimate, default.estimate)
    np.testing.assert_array_equal(before.covariance, default.covariance)
    assert before.extra["estimator_counts"] == default.extra["estimator_counts"]
    assert not any(k.startswith("baro") for k in default.extra["estimator_counts"])
