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

"""The flight figures' building blocks against tables and known series: the NEES
band of one sample and of a mean, the share of a consistent filter's NEES inside
it, and the touchdown of a landing that hops (the missions' figures over seeds:
``graph/test_quality.py``)."""

import numpy as np
import pytest

from quad_ros.core.metrics import flight as metrics


# --- the NEES band ----------------------------------------------------------------------


@pytest.mark.parametrize("dof, confidence, low, high", [
    # Two-sided quantiles from the χ² tables.
    (12, 0.95, 4.404, 23.337),
    (3, 0.95, 0.216, 9.348),
    (2, 0.95, 0.0506, 7.378),
    (1, 0.95, 0.000982, 5.024),
    (12, 0.99, 3.074, 28.300),
])
def test_nees_band_is_the_chi_square_quantiles(dof, confidence, low, high):
    band = metrics.nees_band(dof, confidence)
    assert band == pytest.approx((low, high), rel=2e-3)  # the tables' rounding


def test_nees_band_of_a_mean_narrows_around_the_dof():
    # The mean of 40 runs of 12 dof: χ²(480)/40.
    assert metrics.nees_band(12, 0.95, samples=40) == pytest.approx((10.530, 13.565), abs=1e-3)
    assert metrics.nees_band(12, samples=5) == pytest.approx((8.096, 16.660), abs=1e-3)
    widths = [np.subtract(*metrics.nees_band(12, samples=n)[::-1]) for n in (1, 10, 100, 1000)]
    assert all(a > b for a, b in zip(widths, widths[1:]))
    low, high = metrics.nees_band(12, samples=10_000)
    assert low < 12.0 < high and high - low < 0.2


@pytest.mark.parametrize("kwargs", [{"dof": 0}, {"dof": 2.5}, {"dof": 12, "samples": 0},
                                    {"dof": 12, "confidence": 1.0},
                                    {"dof": 12, "confidence": 0.0}])
def test_nees_band_rejects_bad_arguments(kwargs):
    with pytest.raises(ValueError):
        metrics.nees_band(**kwargs)


def test_nees_inside_pct_is_the_confidence_for_a_consistent_filter():
    rng = np.random.default_rng(7)
    root = rng.normal(size=(12, 12))
    P = 0.01 * (root @ root.T / 12 + 0.1 * np.eye(12))  # small: no yaw error to wrap
    errors = rng.standard_normal((40_000, 12)) @ np.linalg.cholesky(P).T
    covariance = np.broadcast_to(P, (len(errors), 12, 12))
    state = np.zeros((len(errors), 12))
    consistent = metrics.nees_series(state, errors, covariance)
    assert metrics.nees_inside_pct(consistent) == pytest.approx(95.0, abs=0.5)
    # A filter that claims twice the variance puts its NEES under the band,
    # one that claims half of it over the band.
    assert metrics.nees_inside_pct(consistent / 2) < 80.0
    assert metrics.nees_inside_pct(consistent * 2) < 80.0


def test_touchdown_is_the_landing_impact_not_a_later_hop():
    z = np.r_[0.0, 0.0, np.linspace(0.0, 2.0, 20)[1:], np.linspace(2.0, 0.02, 20), 0.0,
              0.0, 3e-4, 0.0, 0.0]
    state = np.zeros((len(z), 12))
    state[:, 2] = z
    state[:, 5] = -0.01  # hops are slow
    impact = len(z) - 5  # the first sample at z = 0 after the descent
    state[impact - 1, 5] = -0.12
    figures = metrics.landing_metrics(np.arange(len(z)) * 0.1, state, np.zeros(3))
    assert figures["touchdown_speed_mps"] == pytest.approx(0.12)
    assert figures["touchdown_time_s"] == pytest.approx(impact * 0.1)
    assert figures["first_touchdown_speed_mps"] == pytest.approx(0.12)
