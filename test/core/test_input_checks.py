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

"""What the controller acts on (docs/faults.md): the envelope against its analytic values and
a flight's truth, and estimates and references refused for their reason."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_ros.core.control.config import controller_config
from quad_ros.core.control.inputs import (NONFINITE, OUT_OF_RANGE, QUATERNION, Envelope,
                                          feedback_problem, reference_problem)
from quad_ros.core.params.files import load_profile, load_run_parameters, node_parameters
from quad_ros.core.trajectory import trajectory_from_params
from quad_ros.core.vehicle.frames import euler_to_quaternion
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.ros import conversions

pytestmark = pytest.mark.core

ENVELOPE = controller_config(load_profile("default", "controller")).envelope
LEVEL = (0.0, 0.0, 0.0, 1.0)
ZERO = (0.0, 0.0, 0.0)


def test_the_envelope_of_the_default_vehicle_is_its_analytic_one():
    # F = 4 k γ_max + m g = 6 + 2.94 N; torques L k γ_max (x, y) and 2 b γ_max (z).
    assert ENVELOPE.max_acceleration_mps2 == pytest.approx(8.94 / 0.3, rel=1e-12)
    assert ENVELOPE.top_speed_mps == pytest.approx(8.94 / 0.2, rel=1e-12)
    spin = math.sqrt(0.375 ** 2 / 1.0 + 0.375 ** 2 / 1.0 + 0.6 ** 2 / 0.4)
    assert ENVELOPE.max_spin_rate == pytest.approx(spin, rel=1e-12)
    assert ENVELOPE.distance_m(1.0) == pytest.approx(0.5 * 8.94 / 0.3, rel=1e-12)
    assert ENVELOPE.distance_m(100.0) == pytest.approx(100.0 * 8.94 / 0.2, rel=1e-12)
    assert ENVELOPE.rate_radps(2.0) == pytest.approx(2.0 * spin / math.sqrt(0.4), rel=1e-12)
    # Without drag nothing caps the speed but time.
    free = Envelope.of(VehicleParams(linear_drag_nspm=0.0), [0.0] * 12)
    assert free.top_speed_mps == math.inf and free.speed_mps(2.0) == pytest.approx(59.6)


def test_a_flown_vehicle_and_its_estimate_stay_inside_the_envelope(mission_noisy):
    # The truth inside the bounds themselves (not doubled): they are physics.
    r = mission_noisy
    for t, x, x_hat in zip(r.time_s, r.state, r.estimate):
        assert np.linalg.norm(x[0:3] - ENVELOPE.start_m) <= ENVELOPE.distance_m(t) + 1e-9
        assert np.linalg.norm(x[3:6]) <= ENVELOPE.speed_mps(t) + 1e-9
        assert np.linalg.norm(x[9:12]) <= ENVELOPE.rate_radps(t) + 1e-9
        assert feedback_problem(x_hat[0:3], euler_to_quaternion(*x_hat[6:9]), x_hat[3:6],
                                x_hat[9:12], t, ENVELOPE) is None


def test_every_reference_of_the_shipped_paths_passes():
    for name in ("mission_noisy", "hover", "circle"):
        sections = load_run_parameters(name)
        envelope = controller_config(node_parameters(sections, "controller")).envelope
        path = trajectory_from_params(node_parameters(sections, "reference"))
        for t in np.arange(0.0, path.duration_s, 0.05):
            r = conversions.reference_message(path.sample(t), 0)
            assert reference_problem(r.translation, r.rotation, r.velocity, r.acceleration,
                                     t, envelope) is None, (name, t)


BAD_FEEDBACK = {
    # (position, quaternion, velocity, rates, t) -> reason
    "nan position": (((math.nan, 0.0, 1.0), LEVEL, ZERO, ZERO, 1.0), NONFINITE),
    "inf rate": (((0.0, 0.0, 1.0), LEVEL, ZERO, (0.0, math.inf, 0.0), 1.0), NONFINITE),
    "three quaternion values": (((0.0, 0.0, 1.0), (0.0, 0.0, 1.0), ZERO, ZERO, 1.0),
                                NONFINITE),
    "not numbers": ((("a", 0.0, 1.0), LEVEL, ZERO, ZERO, 1.0), NONFINITE),
    "zero quaternion": (((0.0, 0.0, 1.0), (0.0,) * 4, ZERO, ZERO, 1.0), QUATERNION),
    "quaternion of norm 2": (((0.0, 0.0, 1.0), (0.0, 0.0, 0.0, 2.0), ZERO, ZERO, 1.0),
                             QUATERNION),
    "1e300 m": (((1e300, 0.0, 1.0), LEVEL, ZERO, ZERO, 1.0), OUT_OF_RANGE),
    # At 1 s the vehicle is at most 14.9 m away: doubled and 20 m of slack, 49.8 m.
    "50 m away after 1 s": (((50.0, 0.0, 0.0), LEVEL, ZERO, ZERO, 1.0), OUT_OF_RANGE),
    "100 m/s": (((0.0, 0.0, 1.0), LEVEL, (100.0, 0.0, 0.0), ZERO, 60.0), OUT_OF_RANGE),
    "50 rad/s after 1 s": (((0.0, 0.0, 1.0), LEVEL, ZERO, (0.0, 0.0, 50.0), 1.0),
                           OUT_OF_RANGE),
}


@pytest.mark.parametrize("case", list(BAD_FEEDBACK))
def test_a_bad_estimate_is_refused_for_its_reason(case):
    fields, reason = BAD_FEEDBACK[case]
    assert feedback_problem(*fields, ENVELOPE) == reason


def test_the_bounds_are_where_the_envelope_says():
    # Just inside and just outside each bound at t = 1 s.
    reach = 2.0 * ENVELOPE.distance_m(1.0) + 20.0
    inside, outside = reach * (1 - 1e-9), reach * (1 + 1e-9)
    assert feedback_problem((inside, 0.0, 0.0), LEVEL, ZERO, ZERO, 1.0, ENVELOPE) is None
    assert feedback_problem((outside, 0.0, 0.0), LEVEL, ZERO, ZERO, 1.0, ENVELOPE) \
        == OUT_OF_RANGE
    speed = 2.0 * ENVELOPE.speed_mps(1.0) + 10.0
    assert feedback_problem(ZERO, LEVEL, (speed * (1 - 1e-9), 0, 0), ZERO, 1.0, ENVELOPE) is None
    assert feedback_problem(ZERO, LEVEL, (speed * (1 + 1e-9), 0, 0), ZERO, 1.0, ENVELOPE) \
        == OUT_OF_RANGE
    # A quaternion within the IMU's tolerance of unit norm is one.
    assert feedback_problem(ZERO, (0.0, 0.0, 0.0, 1.0009), ZERO, ZERO, 1.0, ENVELOPE) is None
    assert feedback_problem(ZERO, (0.0, 0.0, 0.0, 1.0011), ZERO, ZERO, 1.0, ENVELOPE) \
        == QUATERNION


SIX = (0.0,) * 6
BAD_REFERENCES = {
    # (position, quaternion, velocity, acceleration, t) -> reason
    "nan position": (((math.nan, 0.0, 5.0), LEVEL, SIX, SIX, 1.0), NONFINITE),
    "inf acceleration": (((0.0, 0.0, 5.0), LEVEL, SIX, (math.inf,) + SIX[1:], 1.0), NONFINITE),
    "three velocity values": (((0.0, 0.0, 5.0), LEVEL, ZERO, SIX, 1.0), NONFINITE),
    "zero quaternion": (((0.0, 0.0, 5.0), (0.0,) * 4, SIX, SIX, 1.0), QUATERNION),
    "1e300 m": (((0.0, 1e300, 5.0), LEVEL, SIX, SIX, 1.0), OUT_OF_RANGE),
    "100 m/s": (((0.0, 0.0, 5.0), LEVEL, (100.0,) + SIX[1:], SIX, 1.0), OUT_OF_RANGE),
    "100 m/s2": (((0.0, 0.0, 5.0), LEVEL, SIX, (0.0, 0.0, 100.0, 0.0, 0.0, 0.0), 1.0),
                 OUT_OF_RANGE),
}


@pytest.mark.parametrize("case", list(BAD_REFERENCES))
def test_a_bad_reference_is_refused_for_its_reason(case):
    fields, reason = BAD_REFERENCES[case]
    assert reference_problem(*fields, ENVELOPE) == reason
