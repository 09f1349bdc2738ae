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

"""A filter that has refused a sensor for long does not lock itself out (docs/faults.md).

The reset's rule (how many readings, which outcomes), what forgetting does to
the covariance, a filter that drifted 10 m and 1 m/s away under a small
covariance taking the GPS back after the timeout, and the no-ROS loop
recovering its estimate after the IMU and the gyro were refused for 6 s in a
turn (without the resets the GPS was refused to the end and the estimate
ended 57 m off).
"""

from __future__ import annotations

import math
from dataclasses import fields, replace

import numpy as np
import pytest

from quad_ros.core.closed_loop import simulate
from quad_ros.core.estimation.config import estimator_config
from quad_ros.core.estimation.gates import ACCEPTED, INNOVATION
from quad_ros.core.estimation.lockout import (FORGOTTEN_POSITION_VARIANCE_M2, TIMEOUT_KEY,
                                              Lockout, forget)
from quad_ros.core.geodesy import enu_to_fix
from quad_ros.core.params.files import load_profile, load_run_parameters
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.sensors.checks import NO_FIX
from quad_ros.core.sensors.gps import COVARIANCE_TYPE_DIAGONAL_KNOWN, STATUS_FIX, GpsFix
from quad_ros.core.sensors.gyro import GyroSensor
from quad_ros.core.sensors.imu import ImuSensor
from quad_ros.core.sensors.spec import diagonal_covariance
from quad_ros.core.vehicle.model import POSITION, VELOCITY
from quad_ros.core.vehicle.params import VehicleParams

pytestmark = pytest.mark.core

VALUES = load_profile("default", "estimator")
HOVER = [VehicleParams().hover_gamma] * 4
R_GPS = diagonal_covariance((0.5, 0.5, 0.5))
AT_5_M = [0.0, 0.0, 5.0] + [0.0] * 9


def gps_limit() -> int:
    """Fixes in a row not fused after which a refused one resets, from the parameters."""
    return math.ceil(VALUES[TIMEOUT_KEY] * VALUES["gps_rate_hz"] - 1e-9)


def test_a_reset_comes_only_after_the_timeout_and_a_fix_refused_at_the_gate():
    lockout = Lockout(VALUES, "gps", "gps")
    assert lockout.limit == gps_limit() == 10
    # Missing fixes count towards the timeout but never reset by themselves.
    assert not any(lockout.due(NO_FIX) for _ in range(3 * lockout.limit))
    assert lockout.due(INNOVATION)
    lockout.reset(estimator_config(VALUES).make_filter())
    assert lockout.not_fused == 0
    # One fix fused starts the count again: limit refusals in a row do not reset.
    for _ in range(lockout.limit):
        assert not lockout.due(INNOVATION)
    assert not lockout.due(ACCEPTED)
    assert not any(lockout.due(INNOVATION) for _ in range(lockout.limit))
    assert lockout.due(INNOVATION)


@pytest.mark.parametrize("value", [0.0, -1.0, math.nan])
def test_a_timeout_that_is_not_a_positive_number_is_refused(value):
    with pytest.raises(ParameterError, match=TIMEOUT_KEY):
        estimator_config({**VALUES, TIMEOUT_KEY: value})


def test_forgetting_clears_the_correlations_and_never_lowers_a_variance():
    f = estimator_config(VALUES).make_filter(AT_5_M)
    for _ in range(50):  # correlations between position, velocity and attitude
        f.predict([g * 1.01 for g in HOVER])
    x, P = f.x, f.P
    wide = P[5, 5] * 4.0
    forget(f, ((POSITION, FORGOTTEN_POSITION_VARIANCE_M2), (VELOCITY, wide)))
    after = f.P
    np.testing.assert_array_equal(f.x, x)
    assert np.all(np.diag(after)[POSITION] == FORGOTTEN_POSITION_VARIANCE_M2)
    np.testing.assert_array_equal(np.diag(after)[VELOCITY], np.maximum(np.diag(P)[VELOCITY],
                                                                         wide))
    rest = slice(6, 12)
    np.testing.assert_array_equal(after[rest, rest], P[rest, rest])  # the rest untouched
    assert not after[0:6, 6:].any() and not after[6:, 0:6].any()
    assert np.count_nonzero(after[0:6, 0:6]) == 6  # the diagonal only


def fix_of(position_enu_m) -> GpsFix:
    lat, lon, alt = enu_to_fix(position_enu_m, estimator_config(VALUES).datum)
    return GpsFix(lat, lon, alt, R_GPS, STATUS_FIX, COVARIANCE_TYPE_DIAGONAL_KNOWN)


def test_a_filter_that_drifted_away_takes_the_gps_back_after_the_timeout():
    # The vehicle hovers at 5 m. The filter believes it is 10 m east, flying east at
    # 1 m/s, with the covariance of a filter that fused a fix every tick: each fix is
    # refused at the gate (NIS 380 to 170 against 31.8) while the estimate runs on
    # east; at the timeout the next refused fix resets it.
    config = estimator_config(VALUES)
    fusion = config.fusion
    f = config.make_filter(AT_5_M)
    for _ in range(200):  # the covariance of a filter in steady state at hover
        f.predict(HOVER)
        fusion.fuse(f, {"gps": fix_of(AT_5_M[0:3])}, HOVER, config.datum)
    x, P = f.x, f.P
    x[0], x[3] = 10.0, 1.0
    f.reset(x, P)
    outcomes = []
    for tick in range(1, 301):
        f.predict(HOVER)
        samples = {"gps": fix_of(AT_5_M[0:3])} if tick % 10 == 0 else {}
        outcomes += fusion.fuse(f, samples, HOVER, config.datum)
    refused = [u for u in outcomes if u.outcome == INNOVATION]
    resets = [i for i, u in enumerate(outcomes) if u.reset]
    # Refused until the timeout; the next refused fix resets, and it is taken as it is.
    assert len(refused) == gps_limit() and resets == [gps_limit()]
    assert outcomes[gps_limit()].outcome == ACCEPTED
    assert all(u.outcome == ACCEPTED for u in outcomes[gps_limit():])
    # The fixes are exact here: the position is back within centimetres, the
    # velocity learnt again from the fixes after the reset.
    assert np.linalg.norm(f.x[0:3] - AT_5_M[0:3]) < 0.05
    assert abs(f.x[3]) < 0.5
    assert fusion.lockouts["gps"].not_fused == 0


#: The IMU and the gyro refused (every value NaN) over [start, end) s, in the mission's
#: circle, and the run's length.
BURST_S = (30.0, 36.0)
BURST_RUN_S = 50.0


def test_the_core_loop_recovers_its_estimate_after_the_imu_and_gyro_were_refused(monkeypatch):
    # Observation: the filter's velocity covariance (0.009 m/s) did not grow with its
    # error through the burst (0.3 m/s up): the specific force, then 65 fixes were
    # refused to the end of the run and the estimate ended 57 m off the truth.
    def refused(measure):
        def burst(self, truth):
            sample = measure(self, truth)
            if not BURST_S[0] <= self.schedule.next_time_s - self.schedule.period_s < BURST_S[1]:
                return sample
            # Every value NaN, the covariances as they were.
            return replace(sample, **{field.name: (math.nan,) * len(getattr(sample, field.name))
                                      for field in fields(sample)
                                      if "covariance" not in field.name})
        return burst

    monkeypatch.setattr(ImuSensor, "measure", refused(ImuSensor.measure))
    monkeypatch.setattr(GyroSensor, "measure", refused(GyroSensor.measure))
    result = simulate(load_run_parameters("mission_noisy"), seed=0, duration_s=BURST_RUN_S)
    counts = result.extra["estimator_counts"]
    burst_samples = round((BURST_S[1] - BURST_S[0]) * 100.0)
    assert counts["gyro_rejected_nonfinite"] == burst_samples
    assert counts["imu_orientation_rejected_nonfinite"] == burst_samples
    error = np.linalg.norm(result.estimate[-1, 0:3] - result.state[-1, 0:3])
    print("counts:", counts, "final estimate error, m:", error)
    assert error < 1.0
    assert counts["gps_resets"] >= 1
