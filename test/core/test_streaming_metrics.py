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

"""The streamed figures against known answers and the array functions, and their bounds.

:class:`quad_ros.core.metrics.streaming.FlightMetrics` must give what the
array functions of :mod:`quad_ros.core.metrics` give on the whole run, fed in
chunks of any size, while holding a number of samples that does not grow with
the run; :class:`quad_ros.run.recorded.TickAligner` must match a bag's messages
into ticks as a whole-bag lookup by stamp does, holding at most its window.
"""

import math
import struct

import numpy as np
import pytest

from quad_ros.ros import codecs
from quad_ros.core.metrics import flight as metrics
from quad_ros.core.closed_loop import run_scenario
from quad_ros.core.metrics.streaming import ExactQuantiles, FlightMetrics, flight_figures
from quad_ros.run.recorded import COMMAND, ESTIMATE, REFERENCE, TRUTH, WIND, TickAligner

GAMMA_MIN, GAMMA_MAX = 0.0, 1.5
RELATIVE = 1e-9


def array_figures(time_s, state, reference, gamma, estimate, covariance, target):
    """The figures of the array functions, on whole arrays (the reference)."""
    figures = {}
    figures.update(metrics.tracking_metrics(state[:, 0:3], reference[:, 0:3]))
    figures.update(metrics.estimation_metrics(state, estimate, covariance))
    figures.update(metrics.landing_metrics(time_s, state, target))
    figures["input_saturation_pct"] = metrics.saturation_pct(gamma, GAMMA_MIN, GAMMA_MAX,
                                                             state[:, 2])
    figures["final_position_m"] = [float(v) for v in state[-1, 0:3]]
    return figures


def assert_same_figures(streamed, expected):
    for key, value in expected.items():
        got = streamed[key]
        if value is None:
            assert got is None, key
        elif isinstance(value, list):
            assert got == pytest.approx(value, rel=RELATIVE, abs=0), key
        else:
            assert got == pytest.approx(value, rel=RELATIVE, abs=1e-300), key


def streamed(time_s, state, reference, gamma, estimate, covariance, target, sizes,
             quantile_buffer=1000):
    """FlightMetrics fed in consecutive chunks of the given sizes (cycled)."""
    with FlightMetrics(GAMMA_MIN, GAMMA_MAX, estimator=estimate is not None,
                       quantile_buffer=quantile_buffer) as accumulator:
        start, k = 0, 0
        while start < len(time_s):
            part = slice(start, start + sizes[k % len(sizes)])
            accumulator.add(time_s[part], state[part], reference[part], gamma[part],
                            None if estimate is None else estimate[part],
                            None if covariance is None else covariance[part])
            start, k = part.stop, k + 1
        return accumulator.figures(target)


# --- the exact percentile ---------------------------------------------------------------


def test_percentile_of_1_to_100_is_the_linear_interpolation():
    quantiles = ExactQuantiles(buffer_size=7, candidates=3)
    quantiles.add(np.arange(100, 0, -1, dtype=float))  # in reverse: order does not matter
    # Virtual index 0.95·99 = 94.05: 95 + 0.05·(96 − 95).
    assert quantiles.percentile(95) == pytest.approx(95.05, rel=1e-15)
    assert quantiles.percentile(50) == pytest.approx(50.5, rel=1e-15)
    assert quantiles.percentile(0) == 1.0 and quantiles.percentile(100) == 100.0
    assert quantiles.order_statistic(0) == 1.0 and quantiles.order_statistic(99) == 100.0
    assert quantiles.retained < 7


@pytest.mark.parametrize("count", [1, 2, 3, 10, 999, 20_001])
def test_percentiles_equal_numpy_bit_for_bit(count):
    rng = np.random.default_rng(count)
    # Positive and negative, six decades, zeros of both signs and many ties.
    values = rng.normal(size=count) * rng.choice([1e-3, 1.0, 1e3], size=count)
    values[rng.random(count) < 0.1] = 0.25
    values[::17] = -0.0
    quantiles = ExactQuantiles(buffer_size=256, candidates=16)
    for start in range(0, count, 333):
        quantiles.add(values[start:start + 333])
    assert quantiles.count == count and quantiles.retained <= 256
    for q in (0, 5, 50, 95, 99.9, 100):
        assert quantiles.percentile(q) == np.percentile(values, q), q


def test_a_nan_makes_the_percentile_nan_as_numpy_does():
    quantiles = ExactQuantiles(buffer_size=4)
    quantiles.add([0.1, np.nan, 0.3, 0.2, 0.5, 0.4])
    assert math.isnan(quantiles.percentile(95))
    assert math.isnan(np.percentile([0.1, np.nan, 0.3], 95))


# --- known answers ------------------------------------------------------------------------


def known_flight(n=4000):
    """A flight whose figures are known in closed form.

    Tracking error 0.1 m (x) on even samples and 0.2 m (y) on odd ones; position
    estimate off by (0.3, 0.4, 0) m, velocity exact; a 12-state error of a·1 with
    P = I, a = 1 on the first half (NEES 12, inside the band) and 2 on the second
    (NEES 48, above it); rotor 1 at γ_max throughout. Height: climbs to 1 m, comes
    down to touch at sample n/2 at 0.3 m/s, hops at 0.01 m/s at 3n/4, rests.
    """
    time_s = np.arange(n) * 0.01
    state = np.zeros((n, 12))
    z = np.concatenate([np.linspace(0.0, 1.0, n // 4), np.linspace(1.0, 0.01, n // 4),
                        np.zeros(n // 2)])
    hop = 3 * n // 4
    z[hop] = 1e-4
    state[:, 2] = z
    reference = np.zeros((n, 12))
    reference[:, 0:3] = state[:, 0:3]
    reference[0::2, 0] -= 0.1
    reference[1::2, 1] -= 0.2
    state[n // 2 - 1, 5] = -0.3   # just before the landing contact at n/2
    state[hop, 5] = -0.01         # just before the hop's contact
    estimate = state.copy()
    estimate[:, 0:3] += [0.3, 0.4, 0.0]
    error = np.ones((n, 12))
    error[n // 2:] = 2.0
    estimate_nees = state + error   # a separate estimate for the NEES figures
    covariance = np.broadcast_to(np.eye(12), (n, 12, 12)).copy()
    gamma = np.full((n, 4), 0.7)
    gamma[:, 0] = GAMMA_MAX
    return time_s, state, reference, gamma, estimate, estimate_nees, covariance


def test_streamed_figures_of_a_known_flight():
    time_s, state, reference, gamma, estimate, estimate_nees, covariance = known_flight()
    n = len(time_s)
    target = np.array([0.0, 0.0, 0.0])
    figures = streamed(time_s, state, reference, gamma, estimate, covariance, target, [77, 1])
    assert figures["tracking_rmse_m"] == pytest.approx(math.sqrt((0.01 + 0.04) / 2), rel=1e-12)
    assert figures["tracking_max_error_m"] == pytest.approx(0.2, rel=1e-15)
    assert figures["tracking_p95_m"] == pytest.approx(0.2, rel=1e-15)
    assert figures["within_0_15m_pct"] == 50.0
    assert figures["estimation_rmse_m"] == pytest.approx(0.5, rel=1e-12)
    assert figures["velocity_estimation_rmse_mps"] == 0.0
    assert figures["input_saturation_pct"] == 25.0
    # The landing's impact, not the hop after it (nor a contact at the start).
    assert figures["touchdown_speed_mps"] == pytest.approx(0.3, rel=1e-12)
    assert figures["touchdown_time_s"] == pytest.approx(time_s[n // 2], rel=1e-12)
    assert figures["first_touchdown_speed_mps"] == pytest.approx(0.3, rel=1e-12)
    assert figures["landing_error_m"] == 0.0 and figures["final_position_m"] == [0.0, 0.0, 0.0]
    nees = streamed(time_s, state, reference, gamma, estimate_nees, covariance, target, [n])
    assert nees["estimation_nees_mean"] == pytest.approx((12 + 48) / 2, rel=1e-12)
    assert nees["nees_inside_pct"] == 50.0


@pytest.mark.parametrize("sizes", [[1], [2, 3], [999], [4000]], ids=str)
def test_streamed_figures_equal_the_array_functions_whatever_the_chunks(sizes):
    rng = np.random.default_rng(7)
    time_s, state, reference, gamma, estimate, _, covariance = known_flight()
    n = len(time_s)
    state = state + rng.normal(scale=0.05, size=state.shape) * [1, 1, 0, 1, 1, 1, 1, 1, 1, 1, 1, 1]
    estimate = state + rng.normal(scale=0.1, size=state.shape)
    estimate[:, 8] += np.where(rng.random(n) < 0.1, 2 * np.pi, 0.0)  # yaw wraps
    factor = rng.normal(size=(n, 12, 12)) * 0.1
    covariance = covariance * 0.01 + factor @ np.transpose(factor, (0, 2, 1))
    gamma = np.clip(rng.normal(0.75, 0.5, size=(n, 4)), GAMMA_MIN, GAMMA_MAX)
    target = np.array([0.02, -0.01, 0.0])
    expected = array_figures(time_s, state, reference, gamma, estimate, covariance, target)
    assert_same_figures(
        streamed(time_s, state, reference, gamma, estimate, covariance, target, sizes),
        expected)


def test_without_estimate_the_estimation_figures_are_none():
    time_s, state, reference, gamma, *_ = known_flight(100)
    figures = flight_figures(time_s, state, reference, gamma, None, None, gamma_min=GAMMA_MIN,
                             gamma_max=GAMMA_MAX, landing_target_m=np.zeros(3))
    assert figures["sim_time_s"] == pytest.approx(0.99, rel=1e-12)
    for key in ("estimation_rmse_m", "velocity_estimation_rmse_mps", "estimation_nees_mean",
                "nees_inside_pct"):
        assert figures[key] is None


def test_a_flight_that_never_climbs_has_no_touchdown():
    time_s, state, reference, gamma, *_ = known_flight(100)
    state[:, 2] = np.where(np.arange(100) % 10 == 5, 1e-3, 0.0)  # hops only, below 0.1 m
    expected = metrics.landing_metrics(time_s, state, np.zeros(3))
    figures = streamed(time_s, state, reference, gamma, None, None, np.zeros(3), [3])
    for key in ("touchdown_speed_mps", "touchdown_time_s", "first_touchdown_speed_mps"):
        assert expected[key] is None and figures[key] is None, key


def flight_with_contacts(n=400):
    """A flight with the plant's contacts: a hop at take-off (below 0.1 m), a climb
    to 1 m, a landing between samples 299 and 300 at (0.05, 0, −0.11) m/s, then a
    contact the samples never show (a hop within one period)."""
    time_s, state, reference, gamma, *_ = known_flight(n)
    z = np.zeros(n)
    z[5:8] = 1e-3                                     # the take-off hop
    z[20:300] = np.r_[np.linspace(0.0, 1.0, 140), np.linspace(1.0, 0.01, 140)]
    state[:, 2] = z
    contacts = np.full((n, 4), np.nan)
    contacts[8] = (time_s[7] + 0.004, 0.0, 0.0, -0.02)
    contacts[300] = (time_s[299] + 0.0061, 0.05, 0.0, -0.11)
    contacts[350] = (time_s[349] + 0.002, 0.0, 0.0, -0.001)
    return time_s, state, reference, gamma, contacts


@pytest.mark.parametrize("sizes", [[1], [7, 2], [299, 1], [400]], ids=str)
def test_touchdown_is_the_plants_first_contact_after_the_last_climb(sizes):
    time_s, state, reference, gamma, contacts = flight_with_contacts()
    expected = metrics.landing_metrics(time_s, state, np.zeros(3), contacts)
    assert expected["touchdown_speed_mps"] == pytest.approx(math.hypot(0.05, 0.11), rel=1e-12)
    assert expected["touchdown_time_s"] == pytest.approx(time_s[299] + 0.0061, rel=1e-12)
    assert expected["first_touchdown_speed_mps"] == expected["touchdown_speed_mps"]
    with FlightMetrics(GAMMA_MIN, GAMMA_MAX, estimator=False, contacts=True) as accumulator:
        start, k = 0, 0
        while start < len(time_s):
            part = slice(start, start + sizes[k % len(sizes)])
            accumulator.add(time_s[part], state[part], reference[part], gamma[part],
                            contacts=contacts[part])
            start, k = part.stop, k + 1
        figures = accumulator.figures(np.zeros(3))
    assert_same_figures(figures, expected)
    # Without the plant's contacts the samples give the landing a control period
    # early, at the speed of the sample before it.
    from_samples = metrics.landing_metrics(time_s, state, np.zeros(3))
    assert from_samples["touchdown_time_s"] == pytest.approx(time_s[300], rel=1e-12)


def test_a_flight_that_ends_in_the_air_has_an_impact_but_no_touchdown():
    time_s, state, reference, gamma, contacts = flight_with_contacts()
    state[-1, 2] = 0.02  # lifted off again at the end
    for figures in (metrics.landing_metrics(time_s, state, np.zeros(3), contacts),
                    flight_figures(time_s, state, reference, gamma, None, None,
                                   gamma_min=GAMMA_MIN, gamma_max=GAMMA_MAX,
                                   landing_target_m=np.zeros(3), contacts=contacts)):
        assert figures["touchdown_speed_mps"] is None and figures["touchdown_time_s"] is None
        assert figures["first_touchdown_speed_mps"] == pytest.approx(math.hypot(0.05, 0.11))


def test_chunks_without_the_contacts_of_a_run_that_has_them_are_refused():
    time_s, state, reference, gamma, _ = flight_with_contacts()
    with FlightMetrics(GAMMA_MIN, GAMMA_MAX, estimator=False, contacts=True) as accumulator:
        with pytest.raises(ValueError, match="contacts"):
            accumulator.add(time_s[:10], state[:10], reference[:10], gamma[:10])


def test_idle_rotors_of_a_landed_vehicle_are_not_saturated():
    # Rotor 1 at γ_max throughout; from sample 300 on every rotor idles at γ_min,
    # in the air for 20 samples (a fall: saturated) and then on the ground (landed).
    time_s, state, reference, gamma, _ = flight_with_contacts()
    gamma[300:] = GAMMA_MIN
    state[300:320, 2] = 0.5
    state[320:, 2] = 0.0
    expected = 100.0 * (300 * 1 + 20 * 4) / (320 * 4)
    assert metrics.saturation_pct(gamma, GAMMA_MIN, GAMMA_MAX, state[:, 2]) == pytest.approx(
        expected, rel=1e-12)
    assert metrics.saturation_pct(gamma, GAMMA_MIN, GAMMA_MAX) == pytest.approx(
        100.0 * (300 + 100 * 4) / 1600, rel=1e-12)  # without the heights: every tick
    figures = streamed(time_s, state, reference, gamma, None, None, np.zeros(3), [64])
    assert figures["input_saturation_pct"] == pytest.approx(expected, rel=1e-12)


def test_no_samples_no_figures():
    with pytest.raises(ValueError, match="no samples"):
        FlightMetrics(GAMMA_MIN, GAMMA_MAX, estimator=False).figures(np.zeros(3))


# --- bounded memory -----------------------------------------------------------------------


def test_the_samples_held_do_not_grow_with_the_run():
    """10⁵ samples through a 4096-sample percentile buffer: never more than the
    buffer and the last sample held, and still the exact figures."""
    rng = np.random.default_rng(3)
    buffer, chunk, n = 4096, 1000, 100_000
    accumulator = FlightMetrics(GAMMA_MIN, GAMMA_MAX, estimator=True, quantile_buffer=buffer)
    errors, held = [], []
    for start in range(0, n, chunk):
        time_s = (start + np.arange(chunk)) * 0.01
        state = np.zeros((chunk, 12))
        state[:, 2] = 1.0
        reference = np.zeros((chunk, 12))
        reference[:, 0:3] = rng.normal(scale=0.1, size=(chunk, 3))
        errors.append(np.linalg.norm(state[:, 0:3] - reference[:, 0:3], axis=1))
        estimate = state + rng.normal(scale=0.1, size=(chunk, 12))
        covariance = np.broadcast_to(0.01 * np.eye(12), (chunk, 12, 12))
        accumulator.add(time_s, state, reference, np.full((chunk, 4), 0.7), estimate, covariance)
        held.append(accumulator.retained)
    assert max(held) <= buffer + 1
    assert accumulator.samples == n
    figures = accumulator.figures(np.zeros(3))
    accumulator.close()
    errors = np.concatenate(errors)
    assert figures["tracking_p95_m"] == np.percentile(errors, 95)
    assert figures["tracking_max_error_m"] == np.max(errors)
    assert figures["tracking_rmse_m"] == pytest.approx(np.sqrt(np.mean(errors ** 2)), rel=1e-12)


# --- the core loop ------------------------------------------------------------------------


def test_core_loop_metrics_equal_the_array_functions():
    result = run_scenario("mission_noisy", seed=1, duration_s=30.0)
    expected = array_figures(result.time_s, result.state, result.reference, result.gamma,
                             result.estimate, result.covariance, result.landing_target_m)
    figures = result.metrics()
    assert_same_figures(figures, expected)
    assert figures["sim_time_s"] == pytest.approx(30.0, abs=1e-9)
    assert figures["estimation_nees_mean"] is not None


# --- aligning a bag's messages into ticks -------------------------------------------------


class _Store:
    """Stands in for the rosbags type store: the aligner only reads stamps from the bytes."""

    def deserialize_cdr(self, data, msgtype):  # pragma: no cover (never decoded here)
        raise AssertionError("the aligner decodes nothing")


def message(stamp_ns: int, tag: str) -> bytes:
    """CDR bytes beginning with a header stamp, then a tag to tell copies apart."""
    sec, nanosec = divmod(stamp_ns, 1_000_000_000)
    return codecs.ENCAPSULATION + struct.pack("<iI", sec, nanosec) + tag.encode()


ALL = {TRUTH, REFERENCE, COMMAND, WIND, ESTIMATE}
TICK_NS = 10_000_000


def feed(aligner, stream):
    out = []
    for part, data in stream:
        out.extend(aligner.add(part, "x/msg/X", data))
        assert aligner.retained <= 2 * aligner.window + 1
    out.extend(aligner.finish())
    return out


def test_ticks_are_matched_by_stamp_first_copy_wins_and_keep_their_order():
    stamps = [k * TICK_NS for k in range(6)]
    stream = []
    for k, stamp in enumerate(stamps):
        # The reference before its ground truth; the previous tick's command interleaved.
        stream.append((REFERENCE, message(stamp, f"ref{k}")))
        stream.append((TRUTH, message(stamp, f"truth{k}")))
        if k:
            stream.append((COMMAND, message(stamps[k - 1], f"cmd{k - 1}")))
        stream += [(WIND, message(stamp, f"wind{k}")), (ESTIMATE, message(stamp, f"est{k}"))]
        stream.append((WIND, message(stamp, f"wind{k}-again")))  # a tick offered again
    stream.append((TRUTH, message(stamps[2], "truth2-again")))  # a late repeat: dropped
    ticks = feed(TickAligner(ALL, _Store(), window=3), stream)
    assert [t.stamp_ns for t in ticks] == stamps
    for k, tick in enumerate(ticks):
        assert tick.raw[TRUTH][1].endswith(f"truth{k}".encode())
        assert tick.raw[WIND][1].endswith(f"wind{k}".encode())
        assert tick.raw[REFERENCE][1].endswith(f"ref{k}".encode())
    assert all(COMMAND in t.raw for t in ticks[:-1]) and COMMAND not in ticks[-1].raw


def test_a_tick_whose_message_never_comes_is_given_up_after_the_window():
    """10⁴ ticks none of whose commands come: each waits ``window`` ticks, the
    aligner never holds more, and every tick goes out once, in order."""
    window, count = 50, 10_000
    aligner = TickAligner({TRUTH, REFERENCE, COMMAND}, _Store(), window=window)
    stream = []
    for k in range(count):
        stream += [(TRUTH, message(k * TICK_NS, "t")), (REFERENCE, message(k * TICK_NS, "r"))]
    ticks = feed(aligner, stream)
    assert [t.stamp_ns for t in ticks] == [k * TICK_NS for k in range(count)]
    assert not any(COMMAND in t.raw for t in ticks)


def test_orphans_without_ground_truth_are_bounded_and_dropped():
    window = 20
    aligner = TickAligner({TRUTH, REFERENCE}, _Store(), window=window)
    stream = [(REFERENCE, message(k * TICK_NS, "r")) for k in range(5 * window)]
    stream.append((TRUTH, message(5 * window * TICK_NS, "t")))
    ticks = feed(aligner, stream)
    assert [t.stamp_ns for t in ticks] == [5 * window * TICK_NS]
    assert REFERENCE not in ticks[0].raw
