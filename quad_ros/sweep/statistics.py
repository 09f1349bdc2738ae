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

"""Statistics of a figure over many runs: mean, spread, percentiles and the worst run."""

from __future__ import annotations

from typing import Any, Mapping, Sequence

import numpy as np

#: Figures where more is better: their worst run is the smallest value. For every
#: other figure (errors, NEES, speeds at touchdown) the worst is the largest.
HIGHER_IS_BETTER = frozenset({"within_0_15m_pct", "nees_inside_pct", "real_time_factor"})

#: The percentiles reported, in %.
PERCENTILES = (5, 50, 95)


def describe(values: Sequence[float], *, higher_is_better: bool = False,
             labels: Sequence[Any] | None = None) -> dict[str, Any]:
    """Count, mean, standard deviation, 5th/50th/95th percentiles and worst of ``values``.

    ``std`` is the sample standard deviation (``ddof=1``; 0 for one value);
    percentiles interpolate linearly between order statistics (numpy's default).
    ``worst`` is the largest value, or the smallest with ``higher_is_better``;
    ``worst_run`` its label from ``labels`` (the run's key) when given.
    """
    array = np.asarray(values, dtype=float)
    if array.size == 0:
        return {"count": 0}
    p5, p50, p95 = np.percentile(array, PERCENTILES)
    worst = int(np.argmin(array) if higher_is_better else np.argmax(array))
    result = {
        "count": int(array.size),
        "mean": float(np.mean(array)),
        "std": float(np.std(array, ddof=1)) if array.size > 1 else 0.0,
        "p5": float(p5),
        "p50": float(p50),
        "p95": float(p95),
        "worst": float(array[worst]),
    }
    if labels is not None:
        result["worst_run"] = labels[worst]
    return result


def numeric_columns(rows: Sequence[Mapping[str, Any]], exclude: Sequence[str] = ()) -> list[str]:
    """Columns whose values are numbers (not booleans) in every row that has them."""
    names: dict[str, bool] = {}
    for row in rows:
        for name, value in row.items():
            if name in exclude or value is None:
                continue
            number = isinstance(value, (int, float)) and not isinstance(value, bool)
            names[name] = names.get(name, True) and number
    return [name for name, number in names.items() if number]


def describe_rows(rows: Sequence[Mapping[str, Any]], columns: Sequence[str],
                  label: str = "run") -> dict[str, dict[str, Any]]:
    """:func:`describe` of each column over the rows that have a finite value in it."""
    result = {}
    for name in columns:
        present = [row for row in rows
                   if row.get(name) is not None and np.isfinite(row[name])]
        result[name] = describe([row[name] for row in present],
                                higher_is_better=name in HIGHER_IS_BETTER,
                                labels=[row.get(label) for row in present])
    return result
