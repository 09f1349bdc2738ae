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

"""A filter's consistency over many runs: the average NEES and NIS at each time step.

Bar-Shalom's test (Bar-Shalom, Li, Kirubarajan, *Estimation with
Applications to Tracking and Navigation*, §5.4): over N independent runs of
a consistent filter, the NEES of each run at time step k is χ² with n degrees
of freedom (n the size of the error), so their sum is χ² with N·n and the
average, the ANEES, lies in the two-sided 95 % band
``[χ²⁻¹(0.025; N·n), χ²⁻¹(0.975; N·n)] / N`` at each step with probability
0.95 (:func:`quad_ros.core.metrics.flight.nees_band` with ``samples=N``). About 95 %
of the steps then lie inside; an overconfident filter (covariance too small)
sits above the band, a cautious one below. The normalised innovation squared
of each sensor (NIS, n = the size of its measurement) is tested the same way:
its average over runs is the ANIS.

The averages are kept as running sums per time step (:class:`AverageSeries`),
so a sweep of 10 000 runs holds one array per series, never the runs' own.
A step's average counts the runs that have a value there: a run cut short
adds to the steps it reached only, and the band of each step is that of its
own count.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from quad_ros.core.metrics.flight import NEES_CONFIDENCE, nees_band, nees_series

#: The state entries of each NEES block: pose is position and Euler angles
#: (as ``nav_msgs/Odometry`` groups them), twist velocity and body rates.
POSE_INDEX = (0, 1, 2, 6, 7, 8)
TWIST_INDEX = (3, 4, 5, 9, 10, 11)
NEES_BLOCKS = {"pose": POSE_INDEX, "twist": TWIST_INDEX, "total": tuple(range(12))}


@dataclass
class Series:
    """One run's normalised errors of one kind: ``values[i]`` at ``time_s[i]``, each
    χ² with ``dof`` degrees of freedom when the filter is consistent."""

    dof: int
    time_s: np.ndarray
    values: np.ndarray


def nees_of_run(time_s: np.ndarray, state: np.ndarray, estimate: np.ndarray | None,
                covariance: np.ndarray | None) -> dict[str, Series]:
    """The NEES series of a run per block, named ``nees.pose``, ``nees.twist`` and
    ``nees.total``; empty without an estimator."""
    if estimate is None or covariance is None or len(time_s) == 0:
        return {}
    time_s = np.asarray(time_s, dtype=float)
    series = {}
    for name, index in NEES_BLOCKS.items():
        values = nees_series(state, estimate, covariance, index=np.array(index))
        series[f"nees.{name}"] = Series(len(index), time_s, values)
    return series


class AverageSeries:
    """The average over runs, per time step, of one normalised error (NEES or NIS).

    Parameters
    ----------
    dof : int
        Degrees of freedom of one value (6 for a NEES block, 3 for a GPS NIS).
    period_s : float
        The time step: a value at ``t`` belongs to step ``round(t / period_s)``.
    """

    def __init__(self, dof: int, period_s: float) -> None:
        if not period_s > 0.0:
            raise ValueError(f"period_s must be > 0, got {period_s}")
        self.dof = int(dof)
        self.period_s = float(period_s)
        self._sum = np.zeros(0)
        self._count = np.zeros(0, dtype=np.int64)

    def add(self, time_s: np.ndarray, values: np.ndarray) -> None:
        """Add one run's values (non-finite ones are left out, as missing)."""
        time_s = np.asarray(time_s, dtype=float)
        values = np.asarray(values, dtype=float)
        if time_s.shape != values.shape:
            raise ValueError(f"time_s and values differ in shape: {time_s.shape}, {values.shape}")
        keep = np.isfinite(values) & np.isfinite(time_s)
        steps = np.rint(time_s[keep] / self.period_s).astype(np.int64)
        if steps.size == 0:
            return
        if steps.min() < 0:
            raise ValueError("time_s must not be negative")
        size = int(steps.max()) + 1
        if size > self._sum.size:
            self._sum = np.concatenate([self._sum, np.zeros(size - self._sum.size)])
            self._count = np.concatenate([self._count,
                                          np.zeros(size - self._count.size, dtype=np.int64)])
        np.add.at(self._sum, steps, values[keep])
        np.add.at(self._count, steps, 1)

    @property
    def steps(self) -> np.ndarray:
        """The time steps with at least one value."""
        return np.flatnonzero(self._count > 0)

    @property
    def time_s(self) -> np.ndarray:
        """Time of each step in :attr:`steps`, s."""
        return self.steps * self.period_s

    @property
    def runs(self) -> np.ndarray:
        """Number of runs averaged at each step in :attr:`steps`."""
        return self._count[self.steps]

    @property
    def average(self) -> np.ndarray:
        """The average over runs at each step in :attr:`steps` (the ANEES or ANIS)."""
        steps = self.steps
        return self._sum[steps] / self._count[steps]

    def bounds(self, confidence: float = NEES_CONFIDENCE) -> tuple[np.ndarray, np.ndarray]:
        """The two-sided χ² band of the average at each step in :attr:`steps`, for that
        step's number of runs N: ``χ²⁻¹(tails; N·dof) / N``."""
        runs = self.runs
        low, high = np.empty(runs.size), np.empty(runs.size)
        for count in np.unique(runs):
            band = nees_band(self.dof, confidence, samples=int(count))
            low[runs == count], high[runs == count] = band
        return low, high

    def summary(self, confidence: float = NEES_CONFIDENCE) -> dict[str, Any]:
        """Share of steps inside, below and above the band (in %), with the runs,
        the steps and the band at the most runs."""
        average = self.average
        if average.size == 0:
            return {"dof": self.dof, "runs": 0, "steps": 0, "inside_pct": None,
                    "below_pct": None, "above_pct": None, "mean": None, "band": None}
        low, high = self.bounds(confidence)
        runs = int(self.runs.max())
        return {
            "dof": self.dof,
            "runs": runs,
            "steps": int(average.size),
            "inside_pct": float(100.0 * np.mean((average >= low) & (average <= high))),
            "below_pct": float(100.0 * np.mean(average < low)),
            "above_pct": float(100.0 * np.mean(average > high)),
            "mean": float(np.mean(average)),
            "band": list(nees_band(self.dof, confidence, samples=runs)),
            "confidence": confidence,
        }


class Consistency:
    """The :class:`AverageSeries` of every named series of a set of runs of one
    configuration: ``nees.pose``, ``nees.twist``, ``nees.total``, ``nis.<sensor>``."""

    def __init__(self, period_s: float) -> None:
        self.period_s = float(period_s)
        self.series: dict[str, AverageSeries] = {}
        self.runs = 0

    def add_run(self, series: Mapping[str, Series]) -> None:
        """Add every series of one run."""
        for name, one in series.items():
            average = self.series.get(name)
            if average is None:
                average = self.series[name] = AverageSeries(one.dof, self.period_s)
            elif average.dof != one.dof:
                raise ValueError(f"{name}: {one.dof} degrees of freedom, earlier runs had "
                                 f"{average.dof}")
            average.add(one.time_s, one.values)
        self.runs += 1

    def names(self) -> list[str]:
        """The series' names: the NEES blocks (pose, twist, total), then the NIS by sensor."""
        blocks = [f"nees.{block}" for block in NEES_BLOCKS]
        return sorted(self.series, key=lambda n: (blocks.index(n) if n in blocks
                                                  else len(blocks), n))

    def summary(self, confidence: float = NEES_CONFIDENCE) -> dict[str, dict[str, Any]]:
        """:meth:`AverageSeries.summary` of every series, by name (see :meth:`names`)."""
        return {name: self.series[name].summary(confidence) for name in self.names()}

    def arrays(self, prefix: str = "", confidence: float = NEES_CONFIDENCE
               ) -> dict[str, np.ndarray]:
        """Every series' steps as arrays for ``numpy.savez``: ``<prefix><name>.time_s``,
        ``.average``, ``.runs``, ``.low``, ``.high``."""
        arrays = {}
        for name, average in sorted(self.series.items()):
            low, high = average.bounds(confidence)
            arrays.update({f"{prefix}{name}.time_s": average.time_s,
                           f"{prefix}{name}.average": average.average,
                           f"{prefix}{name}.runs": average.runs,
                           f"{prefix}{name}.low": low, f"{prefix}{name}.high": high,
                           f"{prefix}{name}.dof": np.array(average.dof)})
        return arrays


def series_to_arrays(series: Mapping[str, Series]) -> dict[str, np.ndarray]:
    """One run's series as arrays for ``numpy.savez`` (``<name>.time_s``, ``.values``,
    ``.dof``); :func:`series_from_arrays` reads them back.

    The values are single precision (7 digits, far finer than a χ² band): half the
    bytes a run sends to the client and keeps on disk, 10 000 runs of a 100 s
    mission being some 10 GB in double. Done here, at the source, so a run read
    back from its folder adds exactly what it added when it came from its worker.
    """
    arrays = {}
    for name, one in series.items():
        arrays[f"{name}.time_s"] = np.asarray(one.time_s, dtype=float)
        arrays[f"{name}.values"] = np.asarray(one.values, dtype=np.float32)
        arrays[f"{name}.dof"] = np.array(int(one.dof))
    return arrays


def series_from_arrays(arrays: Mapping[str, np.ndarray]) -> dict[str, Series]:
    """The series written by :func:`series_to_arrays`."""
    names = sorted({key.rsplit(".", 1)[0] for key in arrays})
    return {name: Series(int(arrays[f"{name}.dof"]), np.asarray(arrays[f"{name}.time_s"]),
                         np.asarray(arrays[f"{name}.values"])) for name in names}
