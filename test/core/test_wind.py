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

"""Tests of the wind model: gust shape, random-part statistics, seeding, parameters."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_ros.core.params.getters import ParameterError
from quad_ros.core.params.files import load_profile
from quad_ros.core.rng import make_rng
from quad_ros.core.vehicle.wind import WindModel, WindParams, gradient_fraction

#: Gust of the default profile (docs/model.md, "Wind").
GUST = dict(gradient_t0_s=20.0, gradient_t1_s=30.0, gradient_t2_s=40.0,
            gradient_max_mps=(1.0, 0.5, 0.0))
#: Normal quantile of the bounds below: |Z| > 5 has probability 5.7e-7.
Z_BOUND = 5.0


def gust_only(**changes) -> WindModel:
    """Enabled wind with no constant and no random part."""
    params = WindParams(enabled=True, constant_mps=(0.0, 0.0, 0.0),
                        random_amplitude_mps=(0.0, 0.0, 0.0), **{**GUST, **changes})
    return WindModel(params, make_rng(0, params.seed))


def random_only(amplitude=(0.5, 0.5, 0.1), period_s=0.1, run_seed=11) -> WindModel:
    """Enabled wind made of the random part alone."""
    params = WindParams(enabled=True, constant_mps=(0.0, 0.0, 0.0),
                        gradient_max_mps=(0.0, 0.0, 0.0), random_amplitude_mps=amplitude,
                        random_period_s=period_s)
    return WindModel.seeded(params, run_seed)


@pytest.mark.parametrize("t_s, expected_fraction", [
    (0.0, 0.0), (19.99, 0.0), (20.0, 0.0), (22.5, 0.25), (25.0, 0.5), (30.0, 1.0),
    (32.0, 0.8), (35.0, 0.5), (39.0, 0.1), (40.0, 0.0), (45.0, 0.0), (1e4, 0.0)])
def test_gust_is_a_triangle(t_s, expected_fraction):
    vx, vy, vz = gust_only().velocity(t_s)
    assert vx == pytest.approx(1.0 * expected_fraction, abs=1e-12)
    assert vy == pytest.approx(0.5 * expected_fraction, abs=1e-12)
    assert vz == 0.0


def test_gust_down_ramp_is_never_negative_and_continuous():
    # The seed's down-ramp (t − t1)/(t1 − t2) would be negative on (t1, t2].
    times = np.linspace(30.0, 40.0, 1001)
    fractions = np.array([gradient_fraction(t, 20.0, 30.0, 40.0) for t in times])
    assert fractions.min() >= 0.0
    assert np.max(np.abs(np.diff(fractions))) <= 0.01 + 1e-12  # slope 1/10 per s, step 0.01 s


def test_zero_length_ramps_are_steps():
    assert gradient_fraction(20.0, 20.0, 20.0, 30.0) == 0.0
    assert gradient_fraction(20.0 + 1e-9, 20.0, 20.0, 30.0) == pytest.approx(1.0)
    assert gradient_fraction(25.0, 20.0, 30.0, 30.0) == 0.5
    assert gradient_fraction(30.0 + 1e-9, 20.0, 30.0, 30.0) == 0.0
    assert gradient_fraction(20.0, 20.0, 20.0, 20.0) == 0.0


def test_constant_part_outside_the_gust():
    params = WindParams(enabled=True, constant_mps=(0.02, -0.3, 0.1),
                        random_amplitude_mps=(0.0, 0.0, 0.0), **GUST)
    model = WindModel.seeded(params, 0)
    assert model.velocity(5.0) == pytest.approx((0.02, -0.3, 0.1), abs=1e-15)
    assert model.velocity(25.0) == pytest.approx((0.52, -0.05, 0.1), abs=1e-12)


def test_disabled_wind_is_zero():
    params = WindParams(enabled=False, constant_mps=(1.0, 2.0, 3.0), **GUST)
    model = WindModel.seeded(params, 0)
    for t_s in (0.0, 0.05, 25.0, 30.0, 100.0):
        assert model.velocity(t_s) == (0.0, 0.0, 0.0)


def test_random_part_mean_and_variance():
    # One sample per hold period, at its middle: the U's are independent, and
    # with a 0.1 s period the sines run through 10 equally spaced phases of a
    # 1 Hz cycle, over which mean(sin²) = 1/2 and mean(sin⁴) = 3/8 exactly.
    # With W = U − ½ ~ U(−½, ½): E[W²] = 1/12, Var[W²] = 1/80 − 1/144 = 1/180, so
    #   E[v]  = 0,           Var[mean v]  = a²/(24 N)
    #   E[v²] = a²/24,       Var[mean v²] = a⁴·(3/8)/(180 N)
    # The bounds are Z_BOUND standard errors (normal approximation, N = 100 000).
    amplitude = (0.5, 0.5, 0.1)
    model = random_only(amplitude)
    n = 100_000
    samples = np.array([model.velocity((k + 0.5) * 0.1) for k in range(n)])
    for axis, a in enumerate(amplitude):
        v = samples[:, axis]
        assert np.max(np.abs(v)) <= a / 2
        assert abs(v.mean()) < Z_BOUND * math.sqrt(a * a / (24 * n))
        mean_square_error = Z_BOUND * math.sqrt(a ** 4 * 0.375 / (180 * n))
        assert abs(np.mean(v * v) - a * a / 24) < mean_square_error


def test_random_part_holds_u_over_each_period():
    model = random_only(period_s=0.5)
    phases = model.phases_rad
    held = []
    for k in (0, 1, 7, 40):
        # v / sin(2πt + φ) is the held v_a·(U − ½): the same at any time of the period.
        offsets = []
        for t_s in (k * 0.5 + 0.013, k * 0.5 + 0.21, k * 0.5 + 0.44):
            v = model.velocity(t_s)
            offsets.append([v[i] / math.sin(2 * math.pi * t_s + phases[i]) for i in range(3)])
        np.testing.assert_allclose(offsets[0], offsets[1], rtol=1e-9, atol=1e-15)
        np.testing.assert_allclose(offsets[0], offsets[2], rtol=1e-9, atol=1e-15)
        held.append(offsets[0])
    # Each period draws new U's: held values of different periods differ.
    differences = np.abs(np.diff(np.array(held), axis=0))
    assert differences.min() > 1e-12


def test_phases_are_uniform_per_axis():
    phases = np.array([random_only(run_seed=s).phases_rad for s in range(300)])
    assert phases.min() >= 0.0 and phases.max() < 2 * math.pi
    # Mean of U(0, 2π) is π, σ = 2π/√12; 900 draws give SE 0.06.
    assert abs(phases.mean() - math.pi) < Z_BOUND * (2 * math.pi / math.sqrt(12 * phases.size))


def test_same_seed_same_wind_other_seed_other_wind():
    times = [0.0137 * k for k in range(3000)]
    a = random_only(run_seed=5)
    b = random_only(run_seed=5)
    c = random_only(run_seed=6)
    va = [a.velocity(t) for t in times]
    assert va == [b.velocity(t) for t in times]
    vc = [c.velocity(t) for t in times]
    assert sum(x != y for x, y in zip(va, vc)) > 2900


def test_wind_does_not_depend_on_call_rate_or_order():
    params = WindParams(enabled=True, **GUST)
    fast = WindModel.seeded(params, 3)
    at_1khz = {k: fast.velocity(k / 1000.0) for k in range(0, 300_000)}
    probe_steps = [299_999, 250_123, 7, 123_456, 0, 150_000, 100_001, 200_000]
    # A second model asked only at a few times, in scrambled order, starting far ahead.
    sparse = WindModel.seeded(params, 3)
    for k in probe_steps:
        assert sparse.velocity(k / 1000.0) == at_1khz[k]
    # And a third at 7 Hz: the times it shares with the 1 kHz grid agree.
    slow = WindModel.seeded(params, 3)
    for j in range(0, 2100):
        t_s = j / 7.0
        v = slow.velocity(t_s)
        if j % 7 == 0:
            assert v == at_1khz[(j // 7) * 1000]


def test_velocity_is_the_sum_of_its_parts():
    # velocity() writes the parts out for speed: it must be their sum, bit for bit,
    # through the gust, on period boundaries and before t = 0.
    params = WindParams(enabled=True, **GUST)
    whole = WindModel.seeded(params, 8)
    parts = WindModel.seeded(params, 8)
    times = [-0.05, 0.0, 0.1, 0.3, 0.30000000000000004] + [0.00731 * k for k in range(7000)]
    for t_s in times:
        c = params.constant_mps
        g = parts.gradient_part(t_s)
        r = parts.random_part(t_s)
        assert whole.velocity(t_s) == (c[0] + g[0] + r[0], c[1] + g[1] + r[1],
                                       c[2] + g[2] + r[2])


def test_profile_parameters_load():
    params = WindParams.from_params(load_profile("default", "plant"))
    assert (params.gradient_t0_s, params.gradient_t1_s, params.gradient_t2_s) == (20.0, 30.0, 40.0)
    assert params.gradient_max_mps == (1.0, 0.5, 0.0)
    assert params.random_amplitude_mps == (0.5, 0.5, 0.1)
    assert params.constant_mps == (0.02, 0.02, 0.0)


@pytest.mark.parametrize("key, value", [
    ("wind.gradient_t1_s", 10.0),          # before t0
    ("wind.gradient_t2_s", 25.0),          # before t1
    ("wind.gradient_t0_s", -1.0),
    ("wind.random_period_s", 0.0),
    ("wind.random_amplitude_mps", [0.5, -0.1, 0.0]),
    ("wind.constant_mps", [0.0, 0.0]),
    ("wind.gradient_max_mps", [0.0, float("nan"), 0.0]),
    ("wind.enabled", "yes"),
    ("wind.seed", -2),
    ("wind.seed", 1.5),
])
def test_bad_parameters_name_the_key(key, value):
    values = load_profile("default", "plant")
    values[key] = value
    with pytest.raises(ParameterError, match=key.replace(".", r"\.")):
        WindParams.from_params(values)


def test_missing_parameter_names_the_key():
    values = load_profile("default", "plant")
    del values["wind.random_period_s"]
    with pytest.raises(ParameterError, match=r"wind\.random_period_s"):
        WindParams.from_params(values)
