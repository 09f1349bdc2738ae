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

"""Sensor faults (docs/faults.md) in the core: parameters, what each fault does to
the samples, and the figures through a fault (the sensor nodes' messages:
``nodes/test_faults.py``; the ``gps_outage`` scenario's targets and its flight
through the graph: ``graph/test_faults.py``).

Each fault is checked against a sensor without faults on the same seed: the
two must agree on every sample outside the fault's window, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_ros.core.sensors.config import sensor_config
from quad_ros.core.timing import tick_stamp_ns
from quad_ros.core.metrics.faults import fault_figures, window_metrics
from quad_ros.core import sensors
from quad_ros.core.sensors.faults import SensorFaults, Window, faults_from_params
from quad_ros.core.sensors.spec import Truth
from quad_ros.core.vehicle.frames import quaternion_to_euler
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.params.known_keys import check_known_keys
from quad_ros.core.params.files import (load_profile, load_run_parameters, node_parameters,
                                        scenario_names)
from quad_ros.core.sensors.gps import (COVARIANCE_TYPE_DIAGONAL_KNOWN, COVARIANCE_TYPE_UNKNOWN,
                                       STATUS_FIX, STATUS_NO_FIX)
from quad_ros.core.geodesy import GeodeticDatum, fix_to_enu
from quad_ros.core.closed_loop import run_scenario

from helpers import FAULT_BIAS, moving_acceleration, moving_truth, sensor_values

#: The sensors that can fail: every sensor of the catalog.
FAULTY_SENSORS = sensors.NAMES
G = 9.8
DATUM = GeodeticDatum()
RUN_SEED = 7
CONTROL_DT_S = 0.01
#: The window the per-fault tests put their fault in, s.
WINDOW = (1.0, 2.0)
#: The outage of the gps_outage scenario, s.
OUTAGE = (40.0, 50.0)


# --- a moving vehicle, sampled by the core sensors ------------------------------------


def measure(sensor, name: str, t: float):
    return sensor.measure(Truth(moving_truth(t), moving_acceleration(t), G))


def is_invalid(sample) -> bool:
    """Whether a sample carries the outage markers: no fix, no pressure of a variance
    unknown (0, as FluidPressure says it), or every covariance it carries marked
    not provided (REP-145)."""
    if hasattr(sample, "status"):
        return sample.status == STATUS_NO_FIX
    if hasattr(sample, "variance_pa2"):
        return math.isnan(sample.fluid_pressure_pa) and sample.variance_pa2 == 0.0
    covariances = [v for k, v in vars_of(sample).items() if k.endswith("covariance")]
    return all(c[0] == -1.0 for c in covariances)


def vars_of(sample) -> dict:
    return {name: getattr(sample, name) for name in type(sample).__slots__}


def rate_of(sensor: str) -> float:
    """The sensor's rate in the default profile, Hz."""
    return sensors.spec_of(sensor).params.from_params(sensor_values(sensor)).rate_hz


def sample_run(name: str, duration_s: float = 3.0, run_seed: int = RUN_SEED, **faults
               ) -> dict[int, object]:
    """``{stamp_ns: sample}`` of the sensor over ``duration_s``, sampled on the control ticks."""
    sensor = sensor_config(name, sensor_values(name, **faults)).make_sensor(run_seed)
    samples = {}
    for k in range(int(round(duration_s / CONTROL_DT_S)) + 1):
        t = k * CONTROL_DT_S
        if sensor.due(t):
            samples[tick_stamp_ns(k, 10, 0.001)] = measure(sensor, name, t)
    return samples


def fields(sample) -> list[np.ndarray]:
    """The sample's numbers a bias or an outlier acts on, computed here independently."""
    if hasattr(sample, "latitude_deg"):
        return [np.array(fix_to_enu(sample.latitude_deg, sample.longitude_deg,
                                    sample.altitude_m, DATUM))]
    if hasattr(sample, "orientation_xyzw"):
        return [np.array(quaternion_to_euler(*sample.orientation_xyzw)),
                np.array(sample.specific_force_body_mps2)]
    if hasattr(sample, "fluid_pressure_pa"):
        return [np.array([sample.fluid_pressure_pa])]
    return [np.array(sample.rates_body_radps)]


def in_window(stamp_ns: int, window=WINDOW) -> bool:
    return round(window[0] * 1e9) <= stamp_ns < round(window[1] * 1e9)


#: Per sensor, an outlier size of each field (units of the field's key).
OUTLIERS = {"gps": {"outlier_m": 5.0},
            "imu": {"orientation_outlier_rad": 0.2, "specific_force_outlier_mps2": 3.0},
            "gyro": {"outlier_radps": 0.5},
            "baro": {"pressure_outlier_pa": 40.0}}


# --- parameters ----------------------------------------------------------------------------


def test_the_defaults_mean_no_fault_and_only_gps_outage_ships_one():
    for sensor in FAULTY_SENSORS:
        faults = faults_from_params(sensor, load_profile("default", sensor))
        assert not faults.any and faults.windows == {}, sensor
    for scenario in scenario_names():
        sections = load_run_parameters(scenario)
        active = {sensor: faults_from_params(sensor, node_parameters(sections, sensor)).windows
                  for sensor in FAULTY_SENSORS}
        expected = {s: {} for s in FAULTY_SENSORS}
        if scenario == "gps_outage":
            expected["gps"] = {"outage": Window(*OUTAGE)}
        assert active == expected, scenario


def test_the_gps_outage_lies_on_the_mission_circle():
    # The mission flies its circle from 26.3 s to 61.1 s (the segment labelled "circle").
    from quad_ros.core.trajectory import trajectory_from_params  # noqa: PLC0415

    path = trajectory_from_params(node_parameters(load_run_parameters("gps_outage"), "reference"))
    for t in OUTAGE:
        assert path.segments[path.segment_index(t)].label == "circle"
    assert OUTAGE[1] - OUTAGE[0] == 10.0


@pytest.mark.parametrize("sensor, key, value, message", [
    ("gps", "outage_s", [50.0, 40.0], "the end 40.0 s is before the start 50.0 s"),
    ("gps", "outage_s", [-1.0, 5.0], "'faults.outage_s[0]' = -1.0 must be >= 0.0"),
    ("imu", "stuck_s", [1.0], "'faults.stuck_s' must have 2 elements"),
    ("gyro", "bias_s", [1.0, float("nan")], "'faults.bias_s[1]' must be a finite number"),
    ("gyro", "outliers_s", "40", "'faults.outliers_s' must be a list of numbers"),
    ("gps", "bias_m", [1.0, 2.0], "'faults.bias_m' must have 3 elements"),
    ("imu", "orientation_bias_rad", [0.0, math.inf, 0.0], "'faults.orientation_bias_rad[1]'"),
    ("imu", "specific_force_outlier_mps2", -1.0,
     "'faults.specific_force_outlier_mps2' = -1.0 must be >= 0.0"),
    ("gyro", "outlier_radps", "big", "'faults.outlier_radps' must be a number"),
])
def test_a_bad_fault_parameter_is_refused_in_one_line_naming_it(sensor, key, value, message):
    with pytest.raises(ParameterError) as error:
        sensor_config(sensor, sensor_values(sensor, **{key: value}))
    assert message in str(error.value) and "\n" not in str(error.value)


def test_an_unknown_sensor_is_refused():
    with pytest.raises(ParameterError, match="unknown sensor 'lidar'"):
        faults_from_params("lidar", sensor_values("gps"))
    with pytest.raises(ParameterError, match="unknown sensor 'lidar'"):
        sensor_config("lidar", sensor_values("gps"))
    with pytest.raises(ParameterError, match="unknown sensor 'lidar'"):
        SensorFaults("lidar")


def test_fault_keys_of_another_sensor_or_misspelt_are_refused_with_the_right_name():
    with pytest.raises(ParameterError, match="'faults.bias_radps' in /\\*\\*/gps belongs to "
                                             "/\\*\\*/gyro"):
        check_known_keys({"/**/gps": {"faults.bias_radps": [0.1, 0.0, 0.0]}})
    with pytest.raises(ParameterError, match="did you mean 'faults.outage_s'"):
        check_known_keys({"/**/imu": {"faults.outage": [1.0, 2.0]}})
    with pytest.raises(ParameterError, match="'faults.pressure_bias_pa' in /\\*\\*/gps "
                                             "belongs to /\\*\\*/baro"):
        check_known_keys({"/**/gps": {"faults.pressure_bias_pa": [1.0]}})
    # A key every sensor has: the message names the first of their sections by name.
    with pytest.raises(ParameterError, match=f"belongs to /\\*\\*/{min(FAULTY_SENSORS)}:"):
        check_known_keys({"/**": {"faults.outage_s": [1.0, 2.0]}})


def test_a_window_is_start_included_end_excluded_on_whole_nanoseconds():
    window = Window(*OUTAGE)
    assert window.active and window.duration_s == 10.0
    assert window.contains_ns(40_000_000_000) and window.contains_ns(49_990_000_000)
    assert not window.contains_ns(39_990_000_000) and not window.contains_ns(50_000_000_000)
    assert not Window(5.0, 5.0).active and not Window(5.0, 5.0).contains_ns(5_000_000_000)
    # The core loop's float times and the graph's stamps fall on the same side of a bound.
    for k in range(10_001):
        stamp = tick_stamp_ns(k, 10, 0.001)
        assert window.contains_ns(round(k * CONTROL_DT_S * 1e9)) == window.contains_ns(stamp)
        assert window.contains_ns(round(stamp * 1e-9 * 1e9)) == window.contains_ns(stamp)


# --- what each fault does to the samples ----------------------------------------------------


@pytest.mark.parametrize("sensor", FAULTY_SENSORS)
def test_without_faults_the_sensor_gives_the_clean_samples_bit_for_bit(sensor):
    spec = sensors.spec_of(sensor)
    params = spec.params.from_params(sensor_values(sensor))
    plain = spec.model.seeded(params, RUN_SEED)
    faulty = sample_run(sensor)
    clean = {}
    for k in range(301):
        t = k * CONTROL_DT_S
        if plain.due(t):
            clean[tick_stamp_ns(k, 10, 0.001)] = measure(plain, sensor, t)
    # 3 s sampled at the sensor's rate, the first instant and the last included.
    assert faulty == clean and len(clean) == round(3.0 * params.rate_hz) + 1


def faulty_and_clean(sensor: str, kind: str, **extra):
    clean = sample_run(sensor)
    faulty = sample_run(sensor, **{f"{kind}_s": list(WINDOW)}, **extra)
    assert faulty.keys() == clean.keys()  # an outage still answers every due tick
    inside = [s for s in clean if in_window(s)]
    assert len(inside) == round(rate_of(sensor))  # 1 s of samples at the sensor's rate
    for stamp in clean:
        if not in_window(stamp):
            assert faulty[stamp] == clean[stamp], stamp  # the nominal stream is untouched
    return faulty, clean, inside


@pytest.mark.parametrize("sensor", FAULTY_SENSORS)
def test_an_outage_sends_the_invalid_markers_at_every_due_tick_of_its_window(sensor):
    faulty, clean, inside = faulty_and_clean(sensor, "outage")
    for stamp in inside:
        sample = faulty[stamp]
        assert is_invalid(sample) and not is_invalid(clean[stamp])
        if sensor == "gps":
            assert sample.status == STATUS_NO_FIX and clean[stamp].status == STATUS_FIX
            assert all(math.isnan(v) for v in (sample.latitude_deg, sample.longitude_deg,
                                                sample.altitude_m))
            assert sample.covariance_type == COVARIANCE_TYPE_UNKNOWN
            assert clean[stamp].covariance_type == COVARIANCE_TYPE_DIAGONAL_KNOWN
            assert sample.covariance_enu_m2 == (0.0,) * 9
        elif sensor == "imu":
            assert sample.orientation_covariance == (-1.0,) + (0.0,) * 8
            assert sample.specific_force_covariance == (-1.0,) + (0.0,) * 8
            assert sample.orientation_xyzw == (0.0, 0.0, 0.0, 1.0)
            assert sample.specific_force_body_mps2 == (0.0, 0.0, 0.0)
        elif sensor == "baro":
            assert math.isnan(sample.fluid_pressure_pa) and sample.variance_pa2 == 0.0
            assert clean[stamp].variance_pa2 > 0.0
        else:
            assert sample.covariance == (-1.0,) + (0.0,) * 8
            assert sample.rates_body_radps == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("sensor", FAULTY_SENSORS)
def test_a_stuck_sensor_repeats_its_last_sample_before_the_window(sensor):
    faulty, clean, inside = faulty_and_clean(sensor, "stuck")
    last_before = clean[max(s for s in clean if s < inside[0])]
    assert all(faulty[s] == last_before for s in inside)
    assert all(clean[s] != last_before for s in inside)  # the vehicle moved on


@pytest.mark.parametrize("sensor", FAULTY_SENSORS)
def test_a_bias_adds_its_offset_to_every_sample_of_its_window(sensor):
    faulty, clean, inside = faulty_and_clean(sensor, "bias", **FAULT_BIAS[sensor])
    offsets = [np.array(v) for v in FAULT_BIAS[sensor].values()]
    # The GPS goes through WGS84 and back: a round trip is good to well under a micrometre.
    tolerance = 1e-6 if sensor == "gps" else 1e-12
    for stamp in inside:
        for got, want, offset in zip(fields(faulty[stamp]), fields(clean[stamp]), offsets):
            np.testing.assert_allclose(got - want, offset, rtol=0, atol=tolerance)


@pytest.mark.parametrize("sensor", FAULTY_SENSORS)
def test_outliers_add_errors_of_their_size_in_random_directions(sensor):
    faulty, clean, inside = faulty_and_clean(sensor, "outliers", **OUTLIERS[sensor])
    sizes = list(OUTLIERS[sensor].values())
    tolerance = 1e-6 if sensor == "gps" else 1e-9
    directions = []
    for stamp in inside:
        for got, want, size in zip(fields(faulty[stamp]), fields(clean[stamp]), sizes):
            error = got - want
            assert abs(np.linalg.norm(error) - size) < tolerance
            directions.append(error / size)
    directions = np.array(directions)
    # Random directions: no two alike, spread over the sphere (mean near zero); on a
    # field of one value, either sign.
    if directions.shape[1] > 1:
        assert len({tuple(np.round(d, 6)) for d in directions}) == len(directions)
    else:
        assert set(np.round(directions[:, 0], 9)) == {-1.0, 1.0}
    assert np.linalg.norm(directions.mean(axis=0)) < 5.0 / math.sqrt(len(directions))


def test_outliers_repeat_with_the_seeds_and_change_with_the_run_seed():
    options = {"outliers_s": list(WINDOW), "outlier_m": 5.0}
    first, clean = sample_run("gps", **options), sample_run("gps")
    assert sample_run("gps", **options) == first
    other, clean_other = (sample_run("gps", run_seed=RUN_SEED + 1, **options),
                          sample_run("gps", run_seed=RUN_SEED + 1))
    inside = [s for s in first if in_window(s)]
    errors = [fields(first[s])[0] - fields(clean[s])[0] for s in inside]
    errors_other = [fields(other[s])[0] - fields(clean_other[s])[0] for s in inside]
    assert all(np.linalg.norm(a - b) > 1e-3 for a, b in zip(errors, errors_other))


def test_overlapping_faults_outage_first_then_stuck_then_bias():
    bias = [1.0, 0.0, 0.0]
    samples = sample_run("gps", outage_s=[1.0, 1.5], stuck_s=[1.2, 2.0], bias_s=[0.5, 2.5],
                         bias_m=bias)
    clean = sample_run("gps")
    held = samples[900_000_000]  # the last fix sent before the outage, biased already
    np.testing.assert_allclose(fields(held)[0] - fields(clean[900_000_000])[0], bias, atol=1e-6)
    for stamp, fix in samples.items():
        if stamp < 500_000_000 or stamp >= 2_500_000_000:
            assert fix == clean[stamp]
        elif 1_000_000_000 <= stamp < 1_500_000_000:
            assert fix.status == STATUS_NO_FIX
        elif 1_500_000_000 <= stamp < 2_000_000_000:
            assert fix == held
        else:  # biased only
            np.testing.assert_allclose(fields(fix)[0] - fields(clean[stamp])[0], bias, atol=1e-6)


def test_a_sensor_stuck_from_its_first_sample_holds_that_one():
    samples = sample_run("gyro", stuck_s=[0.0, 0.5])
    first = samples[0]
    assert all(samples[s] == first for s in samples if s < 500_000_000)
    assert samples[500_000_000] != first


# --- the figures through a fault --------------------------------------------------------------


#: The synthetic series: 10 s at 100 Hz.
SYNTHETIC_DT_S, SYNTHETIC_S = 0.01, 10.0


def synthetic(error_x, sigma_x):
    """Truth at rest, estimate off by ``error_x`` along x, σ ``sigma_x`` on each axis."""
    t = np.arange(0, round(SYNTHETIC_S / SYNTHETIC_DT_S) + 1) * SYNTHETIC_DT_S
    state = np.zeros((t.size, 12))
    estimate = state.copy()
    estimate[:, 0] = error_x(t)
    covariance = np.tile(np.eye(12), (t.size, 1, 1))
    for axis in range(3):
        covariance[:, axis, axis] = sigma_x(t) ** 2
    return t, state, estimate, covariance


def test_window_figures_against_a_known_error():
    # 0.1 m before; in [2, 4) a ramp to 0.498 m; after it a fall of 0.1 m/s from 0.5005 m,
    # under 0.2 m from t = 7.01 s on.
    def error(t):
        return np.where(t < 2, 0.1, np.where(t < 4, 0.1 + 0.2 * (t - 2),
                                              np.maximum(0.5005 - 0.1 * (t - 4), 0.05)))

    t, state, estimate, covariance = synthetic(error, lambda t: np.where(t < 4, 0.2, 0.1))
    figures = window_metrics(t, state, estimate, covariance, Window(2.0, 4.0))
    assert figures["samples"] == round((4.0 - 2.0) / SYNTHETIC_DT_S)  # the ticks of [2, 4)
    assert figures["max_error_m"] == pytest.approx(0.498, abs=1e-9)
    assert figures["max_sigma_ratio"] == pytest.approx(0.498 / 0.2, abs=1e-9)
    assert figures["inside_3sigma"] is True
    assert figures["max_error_after_m"] == pytest.approx(0.5005, abs=1e-9)
    assert figures["max_sigma_ratio_after"] == pytest.approx(5.005, abs=1e-9)
    assert figures["inside_3sigma_after"] is False
    assert figures["recovery_s"] == pytest.approx(3.01, abs=1e-9)
    assert figures["sigma_start_m"] == figures["sigma_end_m"] == pytest.approx(0.2)
    # Never back under 0.2 m in the 5 s after: no recovery time.
    t, state, estimate, covariance = synthetic(lambda t: np.full(t.shape, 0.3),
                                               lambda t: np.full(t.shape, 0.2))
    figures = window_metrics(t, state, estimate, covariance, Window(2.0, 4.0))
    assert figures["recovery_s"] is None and figures["inside_3sigma"] is True
    # Back under at once and a NaN estimate is outside every band.
    estimate[:, 0] = 0.1
    estimate[250, 0] = np.nan
    figures = window_metrics(t, state, estimate, covariance, Window(2.0, 4.0))
    assert figures["recovery_s"] == 0.0 and figures["inside_3sigma"] is False


def test_a_run_without_faults_has_no_fault_figures():
    result = run_scenario("mission_noisy", seed=0, duration_s=1.0)
    assert fault_figures(load_run_parameters("mission_noisy"), result) == {}
    assert fault_figures(load_run_parameters("gps_outage"), None) == {
        "faults": {"gps": {"outage": {"window_s": list(OUTAGE)}}}}
