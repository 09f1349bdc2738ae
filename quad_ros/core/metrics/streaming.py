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

"""The figures of :mod:`quad_ros.core.metrics`, accumulated chunk by chunk in bounded memory.

:class:`FlightMetrics` takes a run's time series in consecutive chunks of any
size and gives the figures of ``metrics.json`` that the array functions of
:mod:`quad_ros.core.metrics` give on the whole arrays: the same definitions,
equal to rounding (sums are compensated, so they differ from numpy's pairwise
sums by a few ulps). What it holds does not grow with the run:

- running sums and counts for the RMSEs, the NEES mean and the shares
  (within 0.15 m, inside the NEES band, rotors at a limit), and the maximum;
- for the landing figures, the previous sample (to see a contact in the
  samples, the step from z > 0 to z = 0, and the speed before it) and the first
  contact since the vehicle was last above the clearance: the last climb above
  it can only move forward in time, so nothing earlier is needed again;
- for the 95th percentile of the tracking error, which no bounded one-pass
  summary gives exactly, :class:`ExactQuantiles`: the errors go to an
  anonymous temporary file (8 bytes a sample, 2.9 MB for an hour at 100 Hz)
  through a fixed-size buffer, and the order statistics are found by radix
  selection over that file with a fixed-size histogram.

One bad figure does not take the others with it: each group of figures
(:data:`FIGURE_GROUPS`: tracking, estimation, consistency, touchdown,
saturation, final position) is accumulated on its own, and a group whose
computation fails (a singular covariance in the NEES, say) gives ``None`` for
its figures with the reason under ``null_reasons``, as a figure that comes out
non-finite does (``metrics.json`` holds no NaN).

The no-ROS loop (:meth:`quad_ros.core.closed_loop.SimulationResult.metrics`)
and the graph's bag (:mod:`quad_ros.run.recorded`) both compute their figures
here; the array functions stay the reference the tests hold this against.
"""

from __future__ import annotations

import math
import tempfile
from typing import Any, Iterator

import numpy as np

from quad_ros.core.metrics import flight as metrics

#: Samples :class:`ExactQuantiles` keeps in memory before writing them out.
QUANTILE_BUFFER_SAMPLES = 65_536

#: A radix-selection bucket at most this large is read into memory and
#: partitioned there instead of refined by another pass.
QUANTILE_CANDIDATES = 65_536

#: Bits of the sort key settled by each histogram pass (4 passes for 64 bits).
_DIGIT_BITS = 16
_DIGITS = 1 << _DIGIT_BITS
_SIGN = np.uint64(1 << 63)

#: z at or below which the vehicle is on the ground, m (as in ``landing_metrics``).
_GROUND_M = 1e-9

#: Rotor commands this close to a limit count as at the limit (as in ``saturation_pct``).
_LIMIT_TOLERANCE = 1e-12

#: The figures of each group accumulated on its own: a group that fails nulls only these.
FIGURE_GROUPS = {
    "tracking": ("tracking_rmse_m", "tracking_max_error_m", "tracking_p95_m",
                 "within_0_15m_pct"),
    "estimation": ("estimation_rmse_m", "velocity_estimation_rmse_mps"),
    "consistency": ("estimation_nees_mean", "nees_inside_pct"),
    "touchdown": ("touchdown_speed_mps", "touchdown_time_s", "first_touchdown_speed_mps"),
    "saturation": ("input_saturation_pct",),
    "final": ("landing_error_m", "final_position_m"),
}

#: The figures in the order of ``metrics.json``.
FIGURE_ORDER = (*FIGURE_GROUPS["tracking"], *FIGURE_GROUPS["estimation"],
                *FIGURE_GROUPS["consistency"], "landing_error_m", *FIGURE_GROUPS["touchdown"],
                "input_saturation_pct", "final_position_m")

#: What a group's computation may raise on the values it is given (numpy's
#: ``LinAlgError`` is a ``ValueError``); anything else is a fault of the code.
_FIGURE_ERRORS = (ValueError, ArithmeticError)


class CompensatedSum:
    """A running sum of floats with Neumaier's compensation: error independent of the count."""

    __slots__ = ("_total", "_compensation")

    def __init__(self) -> None:
        self._total = 0.0
        self._compensation = 0.0

    def add(self, value: float) -> None:
        value = float(value)
        total = self._total + value
        if abs(self._total) >= abs(value):
            self._compensation += (self._total - total) + value
        else:
            self._compensation += (value - total) + self._total
        self._total = total

    @property
    def value(self) -> float:
        return self._total + self._compensation


def _sort_keys(values: np.ndarray) -> np.ndarray:
    """uint64 keys ordered as the floats are: the sign bit flipped, negatives' bits inverted."""
    bits = np.ascontiguousarray(values, dtype=np.float64).view(np.uint64)
    return np.where(bits & _SIGN, ~bits, bits | _SIGN)


def _key_value(key: int) -> float:
    """The float of a sort key (inverse of :func:`_sort_keys`)."""
    bits = np.uint64(key)
    bits = bits ^ _SIGN if bits & _SIGN else ~bits
    return float(np.array([bits], dtype=np.uint64).view(np.float64)[0])


class ExactQuantiles:
    """Exact order statistics and percentiles of a stream of floats, in bounded memory.

    Values are converted to sortable 64-bit keys and kept in a buffer of
    ``buffer_size``; a full buffer is appended to an anonymous temporary file.
    :meth:`order_statistic` finds the ``k``-th smallest value by radix
    selection: each pass over the stored keys counts the next 16 bits of the
    keys that share the bits settled so far, in a 65 536-bucket histogram, and
    settles the bucket holding rank ``k``; once that bucket holds at most
    ``candidates`` keys they are read in and partitioned. At most four passes,
    and the memory held is the buffer, the histogram and the candidates,
    whatever the count. NaNs are counted, not stored: a percentile of values
    with a NaN is NaN, as ``np.percentile`` gives.

    Parameters
    ----------
    buffer_size : int
        Values held in memory before they are written out, ≥ 1.
    candidates : int
        Largest bucket partitioned in memory, ≥ 1.
    """

    def __init__(self, buffer_size: int = QUANTILE_BUFFER_SAMPLES,
                 candidates: int = QUANTILE_CANDIDATES) -> None:
        if buffer_size < 1 or candidates < 1:
            raise ValueError(f"buffer_size ({buffer_size}) and candidates ({candidates}) "
                             "must be >= 1")
        self._buffer = np.empty(int(buffer_size), dtype=np.uint64)
        self._buffered = 0
        self._candidates = int(candidates)
        self._file: Any = None
        self._stored = 0
        self.nan_count = 0

    @property
    def count(self) -> int:
        """Values added, NaNs included."""
        return self._stored + self._buffered + self.nan_count

    @property
    def retained(self) -> int:
        """Values held in memory now (at most ``buffer_size``)."""
        return self._buffered

    def add(self, values: np.ndarray) -> None:
        """Append values (any shape; taken flat, in order)."""
        values = np.asarray(values, dtype=np.float64).ravel()
        nan = np.isnan(values)
        if nan.any():
            self.nan_count += int(np.count_nonzero(nan))
            values = values[~nan]
        keys = _sort_keys(values)
        while keys.size:
            room = self._buffer.size - self._buffered
            take = keys[:room]
            self._buffer[self._buffered:self._buffered + take.size] = take
            self._buffered += take.size
            keys = keys[room:]
            if self._buffered == self._buffer.size:
                self._spill()

    def _spill(self) -> None:
        if self._file is None:
            self._file = tempfile.TemporaryFile(prefix="quad_ros-quantiles-")
        self._file.seek(0, 2)
        self._file.write(self._buffer[:self._buffered].tobytes())
        self._stored += self._buffered
        self._buffered = 0

    def _chunks(self) -> Iterator[np.ndarray]:
        """The stored keys, in buffer-sized chunks: the file's, then the buffer's."""
        if self._file is not None:
            self._file.seek(0)
            size = self._buffer.size * 8
            while data := self._file.read(size):
                yield np.frombuffer(data, dtype=np.uint64)
        yield self._buffer[:self._buffered]

    def order_statistic(self, k: int) -> float:
        """The ``k``-th smallest stored value (0-based; NaNs are not stored)."""
        stored = self._stored + self._buffered
        if not 0 <= k < stored:
            raise IndexError(f"rank {k} out of range for {stored} values")
        prefix, settled = 0, 0  # the key's top `settled` bits, known so far
        for shift in range(64 - _DIGIT_BITS, -1, -_DIGIT_BITS):
            counts = np.zeros(_DIGITS, dtype=np.int64)
            for keys in self._chunks():
                if settled:
                    keys = keys[(keys >> np.uint64(64 - settled)) == np.uint64(prefix)]
                digits = (keys >> np.uint64(shift)) & np.uint64(_DIGITS - 1)
                counts += np.bincount(digits.astype(np.intp), minlength=_DIGITS)
            below = np.cumsum(counts)
            digit = int(np.searchsorted(below, k, side="right"))
            k -= int(below[digit - 1]) if digit else 0
            prefix, settled = (prefix << _DIGIT_BITS) | digit, settled + _DIGIT_BITS
            if settled < 64 and counts[digit] <= self._candidates:
                top = np.uint64(prefix)
                candidates = np.concatenate(
                    [keys[(keys >> np.uint64(64 - settled)) == top] for keys in self._chunks()])
                return _key_value(int(np.partition(candidates, k)[k]))
        return _key_value(prefix)

    def percentile(self, q: float) -> float:
        """The ``q``-th percentile, as ``np.percentile(values, q)`` (linear interpolation)."""
        n = self.count
        if n == 0:
            raise ValueError("percentile of no values")
        if self.nan_count:
            return math.nan
        # numpy's "linear" method: virtual index q(n − 1), the two order
        # statistics around it, and its two-sided lerp.
        virtual = (q / 100) * (n - 1)
        if virtual >= n - 1:
            return self.order_statistic(n - 1)
        previous = max(0, math.floor(virtual))
        t = virtual - previous
        a, b = self.order_statistic(previous), self.order_statistic(previous + 1)
        difference = b - a
        return b - difference * (1 - t) if t >= 0.5 else a + difference * t

    def close(self) -> None:
        """Release the temporary file."""
        if self._file is not None:
            self._file.close()
            self._file = None


class FlightMetrics:
    """The figures of ``metrics.json`` (docs/interface.md) of a run, fed in consecutive chunks.

    Parameters
    ----------
    gamma_min, gamma_max : float
        The rotor command limits (``VehicleParams``).
    estimator : bool
        Whether chunks carry an estimate; without, the estimation figures are ``None``.
    covariance : bool, optional
        Whether they carry its covariance too (default: with the estimate).
    contacts : bool
        Whether chunks carry the plant's contacts with the ground (the touchdown
        figures at physics resolution, see :func:`quad_ros.core.metrics.flight.landing_metrics`);
        without, the touchdown is found in the samples.
    quantile_buffer : int
        In-memory buffer of the tracking-error percentile (:class:`ExactQuantiles`).
    """

    def __init__(self, gamma_min: float, gamma_max: float, *, estimator: bool,
                 covariance: bool | None = None, contacts: bool = False,
                 quantile_buffer: int = QUANTILE_BUFFER_SAMPLES) -> None:
        self.gamma_min, self.gamma_max = float(gamma_min), float(gamma_max)
        self.estimator = bool(estimator)
        self.covariance = self.estimator if covariance is None else bool(covariance)
        self.contacts = bool(contacts)
        self.samples = 0
        self._first_time_s: float | None = None
        self._last_time_s: float | None = None
        # tracking
        self._square_error = CompensatedSum()
        self._max_error = -math.inf
        self._within = 0
        self._errors = ExactQuantiles(quantile_buffer)
        # estimation
        self._position_square = CompensatedSum()
        self._velocity_square = CompensatedSum()
        self._nees = CompensatedSum()
        self._nees_inside = 0
        self._nees_low, self._nees_high = metrics.nees_band(metrics.STATE_DOF)
        # landing: the last sample, and the first contact since the last climb
        self._last_state: np.ndarray | None = None
        self._last_on_ground = False
        self._been_high = False
        self._touchdown: tuple[float, float] | None = None  # (time s, speed m/s)
        # saturation
        self._at_limit = 0
        self._commands = 0
        # why a group gave up: {group: reason}; samples whose covariance was singular
        self._failed: dict[str, str] = {}
        self._nees_singular = 0

    @property
    def retained(self) -> int:
        """Samples held in memory now: bounded, whatever the run's length."""
        return self._errors.retained + (self._last_state is not None)

    def add(self, time_s: np.ndarray, state: np.ndarray, reference_m: np.ndarray,
            gamma: np.ndarray, estimate: np.ndarray | None = None,
            covariance: np.ndarray | None = None, contacts: np.ndarray | None = None) -> None:
        """Take the next ``n`` samples.

        Parameters
        ----------
        time_s : (n,) array
        state : (n, 12) array
        reference_m : (n, 3) array, the reference position (more columns are ignored)
        gamma : (n, 4) array
        estimate : (n, 12) array, with an estimator
        covariance : (n, 12, 12) array, with a covariance
        contacts : (n, 4) array, with the plant's contacts: row ``i`` the first contact
            after sample ``i − 1`` and by sample ``i`` (time s, world velocity m/s),
            NaN where there was none
        """
        time_s = np.asarray(time_s, dtype=float)
        state = np.asarray(state, dtype=float)
        n = len(time_s)
        if n == 0:
            return
        if state.shape != (n, 12):
            raise ValueError(f"state of shape {state.shape} for {n} samples: expected ({n}, 12)")
        if (self.estimator and estimate is None) or (self.covariance and covariance is None):
            raise ValueError("this run has an estimate (and covariance): give it with each chunk")
        if self.contacts and contacts is None:
            raise ValueError("this run has the plant's contacts: give them with each chunk")
        if self._first_time_s is None:
            self._first_time_s = float(time_s[0])
        self._last_time_s = float(time_s[-1])
        self.samples += n
        self._group("tracking", self._add_tracking, state[:, 0:3],
                    np.asarray(reference_m, dtype=float)[:, 0:3])
        if self.estimator:
            estimate = np.asarray(estimate, dtype=float)
            self._group("estimation", self._add_estimation, state, estimate)
            if self.covariance:
                self._group("consistency", self._add_consistency, state, estimate,
                            np.asarray(covariance, dtype=float))
        self._group("touchdown", self._add_landing, time_s, state, None if not self.contacts
                    else np.asarray(contacts, dtype=float).reshape(n, 4))
        self._group("saturation", self._add_saturation, state,
                    np.asarray(gamma, dtype=float))
        self._last_state = state[-1].copy()
        self._last_on_ground = bool(state[-1, 2] <= _GROUND_M)

    def _group(self, group: str, add: Any, *columns: Any) -> None:
        """Accumulate one group of figures; one that fails is left out from then on."""
        if group in self._failed:
            return
        try:
            add(*columns)
        except _FIGURE_ERRORS as error:
            self._failed[group] = f"{type(error).__name__}: {error}"

    def _add_saturation(self, state: np.ndarray, gamma: np.ndarray) -> None:
        # Rotors at a limit, leaving out a landed vehicle's idle rotors (as
        # ``saturation_pct`` with the height).
        at_min = gamma <= self.gamma_min + _LIMIT_TOLERANCE
        flying = ~(np.all(at_min, axis=1) & (state[:, 2] <= _GROUND_M))
        self._at_limit += int(np.count_nonzero(
            (at_min | (gamma >= self.gamma_max - _LIMIT_TOLERANCE))[flying]))
        self._commands += 4 * int(np.count_nonzero(flying))

    def _add_tracking(self, position: np.ndarray, reference: np.ndarray) -> None:
        error = np.linalg.norm(position - reference, axis=1)
        self._square_error.add(np.sum(error ** 2))
        self._max_error = float(np.maximum(self._max_error, np.max(error)))
        self._within += int(np.count_nonzero(error <= metrics.TRACKING_BAND_M))
        self._errors.add(error)

    def _add_estimation(self, state: np.ndarray, estimate: np.ndarray) -> None:
        error = estimate[:, 0:6] - state[:, 0:6]
        self._position_square.add(np.sum(np.sum(error[:, 0:3] ** 2, axis=1)))
        self._velocity_square.add(np.sum(np.sum(error[:, 3:6] ** 2, axis=1)))

    def _add_consistency(self, state: np.ndarray, estimate: np.ndarray,
                         covariance: np.ndarray) -> None:
        nees = metrics.nees_series(state, estimate, covariance, singular_as_nan=True)
        # A singular covariance has no NEES: its samples are counted, and the NEES
        # figures are then None (a mean over the others would not be the run's). A
        # NaN from a NaN input stays in, and makes the figures non-finite.
        singular = np.isnan(nees) & np.all(np.isfinite(covariance), axis=(1, 2)) & np.all(
            np.isfinite(estimate - state), axis=1)
        self._nees_singular += int(np.count_nonzero(singular))
        nees = nees[~singular]
        self._nees.add(np.sum(nees))
        self._nees_inside += int(np.count_nonzero((nees >= self._nees_low)
                                                  & (nees <= self._nees_high)))

    def _add_landing(self, time_s: np.ndarray, state: np.ndarray,
                     contacts: np.ndarray | None) -> None:
        """Contacts and climbs above the clearance, carried across chunks."""
        z = state[:, 2]
        on_ground = z <= _GROUND_M
        if contacts is not None:
            found = np.flatnonzero(np.isfinite(contacts[:, 0]))
            times = contacts[found, 0]
            speeds = np.linalg.norm(contacts[found, 1:4], axis=1)
        else:
            # A contact in the samples: on the ground after a sample above it (the
            # first sample of all has none before it); the speed is the one before.
            before = np.r_[self._last_on_ground if self._last_state is not None else True,
                           on_ground[:-1]]
            found = np.flatnonzero(on_ground & ~before)
            previous = np.full(3, np.nan) if self._last_state is None else self._last_state[3:6]
            velocity_before = np.vstack([previous, state[:-1, 3:6]])
            times = time_s[found]
            speeds = np.linalg.norm(velocity_before[found], axis=1)
        high = np.flatnonzero(z > metrics.LANDING_CLEARANCE_M)
        if high.size:
            self._been_high = True
            self._touchdown = None
            after = found > high[-1]
            times, speeds = times[after], speeds[after]
        if self._been_high and self._touchdown is None and times.size:
            self._touchdown = (float(times[0]), float(speeds[0]))

    @property
    def sim_time_s(self) -> float:
        """Time from the first sample to the last, s (0 for fewer than two)."""
        if self.samples < 2:
            return 0.0
        return float(self._last_time_s - self._first_time_s)

    def figures(self, landing_target_m: np.ndarray) -> dict[str, Any]:
        """The figures, in the order of ``metrics.json``: tracking, estimation, landing,
        saturation and the final position.

        Raises
        ------
        ValueError
            Before any sample.
        """
        if self.samples == 0:
            raise ValueError("no samples: no figures")
        computed: dict[str, Any] = {}
        reasons: dict[str, str] = {}
        for group, names in FIGURE_GROUPS.items():
            reason = self._failed.get(group)
            if reason is None:
                try:
                    computed.update(getattr(self, f"_{group}_figures")(landing_target_m))
                    continue
                except _NoFigure as error:
                    reason = str(error)
                except _FIGURE_ERRORS as error:
                    reason = f"{type(error).__name__}: {error}"
            reasons.update(dict.fromkeys(names, reason))
        return _with_null_reasons({key: computed.get(key) for key in FIGURE_ORDER}, reasons)

    def _tracking_figures(self, _target: Any) -> dict[str, Any]:
        n = self.samples
        if self._errors.nan_count:  # the share within the band would count them outside
            raise _NoFigure(f"non-finite: NaN input at {self._errors.nan_count} of {n} samples")
        return {"tracking_rmse_m": math.sqrt(self._square_error.value / n),
                "tracking_max_error_m": self._max_error,
                "tracking_p95_m": self._errors.percentile(95),
                "within_0_15m_pct": 100.0 * (self._within / n)}

    def _estimation_figures(self, _target: Any) -> dict[str, Any]:
        if not self.estimator:
            return {}
        n = self.samples
        return {"estimation_rmse_m": math.sqrt(self._position_square.value / n),
                "velocity_estimation_rmse_mps": math.sqrt(self._velocity_square.value / n)}

    def _consistency_figures(self, _target: Any) -> dict[str, Any]:
        if not self.covariance:
            return {}
        if self._nees_singular:
            raise _NoFigure(f"singular covariance at {self._nees_singular} of "
                            f"{self.samples} samples")
        n = self.samples
        return {"estimation_nees_mean": self._nees.value / n,
                "nees_inside_pct": 100.0 * (self._nees_inside / n)}

    def _touchdown_figures(self, _target: Any) -> dict[str, Any]:
        touchdown = self._touchdown
        landed = touchdown is not None and self._last_on_ground
        return {"touchdown_speed_mps": touchdown[1] if landed else None,
                "touchdown_time_s": touchdown[0] if landed else None,
                "first_touchdown_speed_mps": None if touchdown is None else touchdown[1]}

    def _saturation_figures(self, _target: Any) -> dict[str, Any]:
        return {"input_saturation_pct": (100.0 * (self._at_limit / self._commands)
                                         if self._commands else 0.0)}

    def _final_figures(self, landing_target_m: Any) -> dict[str, Any]:
        last = self._last_state
        return {"landing_error_m": float(
                    np.linalg.norm(last[0:3] - np.asarray(landing_target_m, dtype=float))),
                "final_position_m": [float(v) for v in last[0:3]]}

    def close(self) -> None:
        """Release the percentile's temporary file."""
        self._errors.close()

    def __enter__(self) -> FlightMetrics:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


class _NoFigure(ValueError):
    """A group of figures that the run's samples do not define; the message says why."""


def _with_null_reasons(figures: dict[str, Any], reasons: dict[str, str]) -> dict[str, Any]:
    """``figures`` with those of ``reasons`` and the non-finite ones set to ``None``, and
    ``null_reasons`` (``{figure: reason}``) last when any is."""
    reasons = dict(reasons)
    for key, value in figures.items():
        if key in reasons:
            figures[key] = None
        elif isinstance(value, float) and not math.isfinite(value):
            figures[key] = None
            reasons[key] = f"non-finite: {value}"
        elif isinstance(value, list) and not all(math.isfinite(v) for v in value):
            figures[key] = None
            reasons[key] = f"non-finite: {value}"
    if reasons:
        figures["null_reasons"] = reasons
    return figures


def flight_figures(time_s: np.ndarray, state: np.ndarray, reference_m: np.ndarray,
                   gamma: np.ndarray, estimate: np.ndarray | None,
                   covariance: np.ndarray | None, *, gamma_min: float, gamma_max: float,
                   landing_target_m: np.ndarray, contacts: np.ndarray | None = None,
                   chunk: int = 8192) -> dict[str, Any]:
    """:class:`FlightMetrics` of whole arrays, fed ``chunk`` samples at a time
    (``contacts``: the plant's, as :meth:`FlightMetrics.add` takes them, or ``None``).

    Returns ``sim_time_s`` followed by :meth:`FlightMetrics.figures`.
    """
    with FlightMetrics(gamma_min, gamma_max, estimator=estimate is not None,
                       covariance=estimate is not None and covariance is not None,
                       contacts=contacts is not None) as accumulator:
        for start in range(0, len(time_s), chunk):
            part = slice(start, start + chunk)
            accumulator.add(time_s[part], state[part], reference_m[part], gamma[part],
                            None if estimate is None else estimate[part],
                            None if covariance is None else covariance[part],
                            None if contacts is None else contacts[part])
        return {"sim_time_s": accumulator.sim_time_s,
                **accumulator.figures(landing_target_m)}
