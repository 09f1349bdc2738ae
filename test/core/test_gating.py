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

"""Measurement checks and innovation gates in the core (docs/faults.md).

The gate against its analytic values (the NIS of a known update, the χ²
quantile of a gate in standard deviations, from scipy.stats); outliers, NaN
and flagged-invalid measurements refused with the state left exactly as it
was; the filter predicting through what it refuses; the counts; and the
no-ROS loop flying a stretch of fixes without a fix on prediction.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.stats import chi2, norm

from quad_ros.core.closed_loop import simulate
from quad_ros.core.estimation.config import estimator_config
from quad_ros.core.estimation.filters import POSITION_ROWS, HoverKalmanFilter
from quad_ros.core.estimation.fusion import TickFusion, tally
from quad_ros.core.estimation.gates import (ACCEPTED, INNOVATION, INVALID_COVARIANCE,
                                            gate_threshold)
from quad_ros.core.geodesy import GeodeticDatum, enu_to_fix
from quad_ros.core.params.files import load_profile, load_run_parameters
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.sensors import gps, gyro, imu
from quad_ros.core.sensors.checks import INVALID, MARKED_UNKNOWN, NO_FIX, NONFINITE, NOT_DUE
from quad_ros.core.sensors.gps import (COVARIANCE_TYPE_DIAGONAL_KNOWN, COVARIANCE_TYPE_UNKNOWN,
                                       STATUS_FIX, STATUS_NO_FIX, GpsFix, GpsSensor)
from quad_ros.core.sensors.gyro import GyroSample
from quad_ros.core.sensors.imu import ImuSample
from quad_ros.core.sensors.spec import (UNKNOWN_COVARIANCE, Fusion, RateSchedule, due_at,
                                        diagonal_covariance)
from quad_ros.core.vehicle.frames import euler_to_quaternion
from quad_ros.core.vehicle.params import VehicleParams

VEHICLE = VehicleParams()
DATUM = GeodeticDatum()
HOVER = [VEHICLE.hover_gamma] * 4
R_GPS = diagonal_covariance((0.5, 0.5, 0.5))
R_ORIENTATION = diagonal_covariance((0.01, 0.01, 0.01))
R_FORCE = diagonal_covariance((0.05, 0.05, 0.05))
R_GYRO = diagonal_covariance((0.005, 0.005, 0.005))
#: Hovering at 5 m: the specific force an ideal accelerometer reads there, m/s².
AT_HOVER = (0.0, 0.0, VEHICLE.gravity_mps2)
X_HOVER = [0.0, 0.0, 5.0] + [0.0] * 9
#: The shipped gates: 5 standard deviations on every three-value update.
GATE = gate_threshold(5.0, 3)


def default_filter(x0=X_HOVER):
    """The shipped filter (kf, specific force used) at ``x0``."""
    return estimator_config(load_profile("default", "estimator")).make_filter(x0)


def fusing(gamma=None) -> Fusion:
    """What the shipped estimator passes an update: its gate, the inputs, the datum."""
    return Fusion(GATE, gamma, DATUM)


def fuse_fix(f, lat, lon, alt, covariance, status, covariance_type):
    return gps.fuse_fix(f, GpsFix(lat, lon, alt, covariance, status, covariance_type), fusing())


def fuse_orientation(f, quaternion, covariance):
    return imu.fuse_orientation(f, ImuSample(quaternion, covariance, (0.0, 0.0, 0.0),
                                             UNKNOWN_COVARIANCE), fusing())


def fuse_specific_force(f, force, gamma, covariance):
    return imu.fuse_specific_force(f, ImuSample((0.0, 0.0, 0.0, 1.0), UNKNOWN_COVARIANCE, force,
                                                covariance), fusing(gamma))


def fuse_rates(f, rates, covariance):
    return gyro.fuse_rates(f, GyroSample(rates, covariance), fusing())


def fix_at(position_enu_m, *, status=STATUS_FIX, covariance_type=COVARIANCE_TYPE_DIAGONAL_KNOWN,
           covariance=R_GPS):
    """(filter) -> outcome of fusing a fix of ``position_enu_m``."""
    lat, lon, alt = enu_to_fix(position_enu_m, DATUM)
    return lambda f: fuse_fix(f, lat, lon, alt, covariance, status, covariance_type)


def unchanged(f, x, P):
    np.testing.assert_array_equal(f.x, x)
    np.testing.assert_array_equal(f.P, P)


# --- the gate ------------------------------------------------------------------------------


@pytest.mark.parametrize("gate_sd", [1.0, 3.0, 5.0, 15.0])
@pytest.mark.parametrize("dof", [1, 3, 9])
def test_a_gate_in_standard_deviations_is_the_chi_square_quantile_of_that_probability(gate_sd,
                                                                                        dof):
    threshold = gate_threshold(gate_sd, dof)
    assert threshold == pytest.approx(chi2.isf(2.0 * norm.sf(gate_sd), dof), rel=1e-9)
    if dof == 1:  # one value: |y| ≤ gate_sd·√S exactly
        assert threshold == pytest.approx(gate_sd ** 2, rel=1e-12)


def test_the_default_gates_and_what_they_pass():
    fusion = TickFusion(load_profile("default", "estimator"))
    # The specific force as narrow as the others: the filter knows the ground.
    gates = {item.channel.name: item.gate for _, fused in fusion.plan for item in fused}
    assert gates == pytest.approx({"gps": 31.812, "imu_orientation": 31.812,
                                   "imu_specific_force": 31.812, "gyro": 31.812}, abs=1e-3)
    assert gate_threshold(40.0, 3) == math.inf  # past ~38 σ: no gate at all


@pytest.mark.parametrize("value", [0.5, 0.0, -5.0, math.nan, "five"])
def test_a_gate_below_one_standard_deviation_or_not_a_number_is_refused(value):
    values = {**load_profile("default", "estimator"), "innovation_gate.gps_sd": value}
    with pytest.raises(ParameterError, match="innovation_gate.gps_sd"):
        estimator_config(values)


def test_the_nis_of_a_known_update_is_its_analytic_value():
    # Position variances p on the diagonal of P, R = r I: S = diag(p + r), NIS = Σ y²/(p + r).
    P0 = np.diag([0.04, 0.09, 0.16] + [1.0] * 9)
    f = HoverKalmanFilter(np.eye(12), np.zeros((12, 4)), HOVER, np.zeros((12, 12)), P0,
                          np.zeros(12))
    y = np.array([0.3, -0.4, 1.2])
    assert f.update_position(y, np.eye(3) * 0.25, GATE) == ACCEPTED
    assert f.last_nis == pytest.approx(0.09 / 0.29 + 0.16 / 0.34 + 1.44 / 0.41, rel=1e-12)
    # The Kalman step itself, per axis: x = p/(p + r)·y, P = p r/(p + r).
    np.testing.assert_allclose(f.x[0:3], [0.04 / 0.29 * 0.3, -0.09 / 0.34 * 0.4,
                                          0.16 / 0.41 * 1.2], rtol=1e-12)
    np.testing.assert_allclose(np.diag(f.P)[0:3], [0.04 * 0.25 / 0.29, 0.09 * 0.25 / 0.34,
                                                   0.16 * 0.25 / 0.41], rtol=1e-12)


def test_the_gate_passes_exactly_up_to_its_threshold():
    # One axis measured (the generic update, one row): S = 1, NIS = y², gate 5 σ: |y| ≤ 5.
    rows = POSITION_ROWS[0:1]
    for y, outcome in ((4.999999, ACCEPTED), (5.000001, INNOVATION)):
        f = HoverKalmanFilter(np.eye(12), np.zeros((12, 4)), HOVER, np.zeros((12, 12)),
                                  np.eye(12) * 0.5, np.zeros(12))
        assert f.update([y], rows, [[0.5]], gate_threshold(5.0, 1)) == outcome
        assert f.last_nis == pytest.approx(y * y, rel=1e-12)


# --- outliers and invalid measurements: refused, the state exactly as it was -----------------


def test_a_fix_1_km_off_is_refused_on_its_innovation_and_the_estimate_is_unchanged():
    f = default_filter()
    x, P = f.x, f.P
    assert fix_at((1000.0, 0.0, 5.0))(f) == INNOVATION
    assert f.last_nis > 1e6
    unchanged(f, x, P)
    assert fix_at((0.3, -0.2, 5.1))(f) == ACCEPTED  # a good fix after it is fused
    assert abs(f.x[0] - 0.3) < 0.3


def test_a_fix_without_a_fix_is_refused_whatever_its_position():
    # Observation: a NavSatFix with status NO_FIX 1 km off was fused (287 m estimate error).
    f = default_filter()
    x, P = f.x, f.P
    assert fix_at((1000.0, 0.0, 5.0), status=STATUS_NO_FIX)(f) == NO_FIX
    assert fix_at((0.1, 0.0, 5.0), status=STATUS_NO_FIX)(f) == NO_FIX
    assert fix_at((0.1, 0.0, 5.0), covariance_type=COVARIANCE_TYPE_UNKNOWN)(f) \
        == MARKED_UNKNOWN
    assert fix_at((0.1, 0.0, 5.0), covariance_type=7)(f) == MARKED_UNKNOWN
    # What an outage fix looks like (NaN position, no fix, type unknown): no fix.
    assert fuse_fix(f, math.nan, math.nan, math.nan, R_GPS, STATUS_NO_FIX,
                    COVARIANCE_TYPE_UNKNOWN) == NO_FIX
    unchanged(f, x, P)


BAD_FIXES = {
    # (latitude, longitude, altitude, covariance) -> reason
    "nan latitude": ((math.nan, 8.5, 493.0, R_GPS), NONFINITE),
    "inf altitude": ((47.4, 8.5, math.inf, R_GPS), NONFINITE),
    "nan covariance": ((47.4, 8.5, 493.0, (math.nan,) + R_GPS[1:]), NONFINITE),
    "latitude 91": ((91.0, 8.5, 493.0, R_GPS), INVALID),
    "longitude 200": ((47.4, 200.0, 493.0, R_GPS), INVALID),
    "altitude 1e308": ((47.4, 8.5, 1e308, R_GPS), INNOVATION),
    "negative variance": ((47.4, 8.5, 493.0, diagonal_covariance((0.5, 0.5, 0.5))[:4]
                           + (-0.25,) + R_GPS[5:]), INVALID_COVARIANCE),
    "asymmetric": ((47.4, 8.5, 493.0, (0.25, 0.1, 0, 0, 0.25, 0, 0, 0, 0.25)),
                   INVALID_COVARIANCE),
    "correlation 2": ((47.4, 8.5, 493.0, (0.25, 0.5, 0, 0.5, 0.25, 0, 0, 0, 0.25)),
                      INVALID_COVARIANCE),
    "8 covariance values": ((47.4, 8.5, 493.0, R_GPS[:8]), INVALID_COVARIANCE),
    "text": (("north", 8.5, 493.0, R_GPS), INVALID),
}


@pytest.mark.parametrize("case", list(BAD_FIXES))
def test_a_bad_fix_is_refused_with_its_reason_and_the_estimate_is_unchanged(case):
    (lat, lon, alt, covariance), reason = BAD_FIXES[case]
    f = default_filter()
    x, P = f.x, f.P
    assert fuse_fix(f, lat, lon, alt, covariance, STATUS_FIX,
                    COVARIANCE_TYPE_DIAGONAL_KNOWN) == reason
    unchanged(f, x, P)


LEVEL = euler_to_quaternion(0.0, 0.0, 0.0)
BAD_IMU = {
    # (quaternion, orientation covariance, specific force, its covariance) -> reasons
    "nan quaternion": ((math.nan, 0.0, 0.0, 1.0), R_ORIENTATION, AT_HOVER, R_FORCE,
                       (NONFINITE, ACCEPTED)),
    "zero quaternion": ((0.0, 0.0, 0.0, 0.0), R_ORIENTATION, AT_HOVER, R_FORCE,
                        (INVALID, ACCEPTED)),
    "quaternion of norm 2": ((0.0, 0.0, 0.0, 2.0), R_ORIENTATION, AT_HOVER, R_FORCE,
                             (INVALID, ACCEPTED)),
    "three quaternion values": ((0.0, 0.0, 1.0), R_ORIENTATION, AT_HOVER, R_FORCE,
                                (INVALID, ACCEPTED)),
    "specific force 1e9": (LEVEL, R_ORIENTATION, (0.0, 0.0, 1e9), R_FORCE,
                           (ACCEPTED, INNOVATION)),
    "specific force inf": (LEVEL, R_ORIENTATION, (0.0, -math.inf, 9.8), R_FORCE,
                           (ACCEPTED, NONFINITE)),
    "both marked unknown": (LEVEL, UNKNOWN_COVARIANCE, AT_HOVER, UNKNOWN_COVARIANCE,
                            (MARKED_UNKNOWN, MARKED_UNKNOWN)),
    "unknown with nan values": ((math.nan,) * 4, UNKNOWN_COVARIANCE, (math.nan,) * 3,
                                UNKNOWN_COVARIANCE,
                                (MARKED_UNKNOWN, MARKED_UNKNOWN)),
    "attitude 90 degrees off": (euler_to_quaternion(0.0, 0.0, math.pi / 2), R_ORIENTATION,
                                AT_HOVER, R_FORCE, (INNOVATION, ACCEPTED)),
}


@pytest.mark.parametrize("case", list(BAD_IMU))
def test_a_bad_imu_sample_is_refused_field_by_field(case):
    # Observations: a NaN quaternion raised ('euler_rad must be 3 finite numbers'); a
    # specific force of 1e9 m/s² moved the estimate 1.3e7 m.
    quaternion, q_cov, force, f_cov, reasons = BAD_IMU[case]
    f = default_filter()
    x, P = f.x, f.P
    got = (fuse_orientation(f, quaternion, q_cov),
           fuse_specific_force(f, force, HOVER, f_cov))
    assert got == reasons
    if ACCEPTED not in got:
        unchanged(f, x, P)
    assert np.all(np.isfinite(f.x)) and np.linalg.norm(f.x[0:3] - X_HOVER[0:3]) < 0.01


def test_gyro_rates_are_checked_and_gated_alike():
    f = default_filter()
    x, P = f.x, f.P
    assert fuse_rates(f, (0.0, 0.0, 0.0), UNKNOWN_COVARIANCE) == MARKED_UNKNOWN
    assert fuse_rates(f, (0.0, math.nan, 0.0), R_GYRO) == NONFINITE
    assert fuse_rates(f, (0.0, 0.0), R_GYRO) == INVALID
    assert fuse_rates(f, (0.0, 0.0, 50.0), R_GYRO) == INNOVATION
    unchanged(f, x, P)
    assert fuse_rates(f, (0.001, -0.002, 0.0), R_GYRO) == ACCEPTED


# --- predicting through what is refused --------------------------------------------------------


def test_the_filter_predicts_through_refused_fixes_and_the_position_covariance_grows():
    f = default_filter()
    for _ in range(200):  # settle on good fixes at 10 Hz
        for tick in range(10):
            f.predict(HOVER)
            if tick == 0:
                assert fix_at((0.0, 0.0, 5.0))(f) == ACCEPTED
    variances = [np.trace(f.P[0:3, 0:3])]
    for _ in range(300):  # 3 s without a fix: NO_FIX, 1 km off, every 10th tick
        f.predict(HOVER)
        assert fix_at((1000.0, 0.0, 5.0), status=STATUS_NO_FIX)(f) == NO_FIX
        variances.append(np.trace(f.P[0:3, 0:3]))
    assert np.all(np.diff(variances) > 0.0)  # it only grows
    assert variances[-1] > 2.0 * variances[0]
    assert np.linalg.norm(f.x[0:3] - X_HOVER[0:3]) < 1e-9  # hovering, the prediction holds
    assert fix_at((0.0, 0.0, 5.0))(f) == ACCEPTED  # back: fused, and it shrinks
    assert np.trace(f.P[0:3, 0:3]) < variances[-1]


#: The fixes without a fix, by sim time [start, end), s, and the run's length.
NO_FIX_S = (10.0, 13.0)
LOST_RUN_S = 20.0


def test_the_core_loop_flies_fixes_without_a_fix_on_prediction(monkeypatch):
    # Every fix of NO_FIX_S says NO_FIX and puts the vehicle 1 km east (what a
    # receiver without a fix might send): none is fused, and the estimate stays close.
    measure = GpsSensor.measure

    def lost(self, truth):
        fix = measure(self, truth)
        if NO_FIX_S[0] <= self.schedule.next_time_s - self.schedule.period_s < NO_FIX_S[1]:
            lat, lon, alt = enu_to_fix(np.add(truth.state[0:3], (1000.0, 0.0, 0.0)),
                                       self.params.datum)
            return GpsFix(lat, lon, alt, fix.covariance_enu_m2, status=STATUS_NO_FIX)
        return fix

    monkeypatch.setattr(GpsSensor, "measure", lost)
    sections = load_run_parameters("mission_noisy")
    result = simulate(sections, seed=0, duration_s=LOST_RUN_S)
    counts = result.extra["estimator_counts"]
    # The fixes of the run (t = 0 to its end) and of the window, at the GPS's rate.
    rate_hz = load_profile("default", "gps")["gps_rate_hz"]
    fixes = math.floor(LOST_RUN_S * rate_hz + 1e-9) + 1
    lost_fixes = round((NO_FIX_S[1] - NO_FIX_S[0]) * rate_hz)
    assert counts["gps_rejected_no_fix"] == counts["gps_rejected"] == lost_fixes
    assert counts["gps_accepted"] == fixes - lost_fixes
    error = np.linalg.norm(result.estimate[:, 0:3] - result.state[:, 0:3], axis=1)
    print("largest estimate error, m:", error.max())
    assert error.max() < 0.5
    # The position variance grows through the gap, and shrinks again once fixes return.
    variance = np.trace(result.covariance[:, 0:3, 0:3], axis1=1, axis2=2)
    start, end = (int(np.searchsorted(result.time_s, t - 1e-9)) for t in NO_FIX_S)
    gap = variance[start:end]  # the ticks of the window: the fixes are refused
    assert np.all(np.diff(gap) > 0.0) and gap[-1] > 1.4 * gap[0]
    assert variance[end] < 0.99 * gap[-1]  # the fix at the window's end is fused


# --- counts and schedules --------------------------------------------------------------------


def test_counts_add_up_per_channel_and_reason():
    values = load_profile("default", "estimator")
    counts = TickFusion({**values, "use_specific_force": False}).new_counts()
    assert counts == {"gps_accepted": 0, "gps_rejected": 0, "imu_orientation_accepted": 0,
                      "imu_orientation_rejected": 0, "gyro_accepted": 0, "gyro_rejected": 0}
    for outcome in (ACCEPTED, NO_FIX, NO_FIX, INNOVATION, ACCEPTED, NOT_DUE):
        tally(counts, "gps", outcome)
    assert counts["gps_accepted"] == 2 and counts["gps_rejected"] == 4
    assert counts["gps_rejected_no_fix"] == 2 and counts["gps_rejected_innovation"] == 1
    assert counts["gps_rejected_not_due"] == 1
    def channels(use_specific_force):
        fused = TickFusion({**values, "use_specific_force": use_specific_force}).channels_of("imu")
        return tuple(item.channel.name for item in fused)

    assert channels(True) == ("imu_orientation", "imu_specific_force")
    assert channels(False) == ("imu_orientation",)


@pytest.mark.parametrize("rate_hz", [100.0, 50.0, 30.0, 10.0, 7.0])
def test_due_at_is_the_sensors_own_schedule_asked_at_every_tick(rate_hz):
    schedule = RateSchedule(rate_hz)
    times = [k * 0.01 for k in range(1000)]
    for k, t in enumerate(times):
        assert due_at(rate_hz, t, times[k - 1] if k else None) == schedule.due(t), (k, t)
