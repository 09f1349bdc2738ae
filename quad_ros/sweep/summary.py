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

"""A sweep's rows and summary: one row per run, statistics per figure, the ANEES over runs."""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from quad_ros.sweep.runs import SERIES_FILE, write_atomically
from quad_ros.sweep.spec import Combination, SweepSpec
from quad_ros.sweep.statistics import describe_rows, numeric_columns


ROWS_FILE = "runs.csv"
SUMMARY_FILE = "summary.json"
PLOTS_DIR = "plots"

#: Numbers of a row that say which run it is, not how it went: no statistics of them.
NOT_FIGURES = ("seed", "ros_domain_id")


def summarise(spec: SweepSpec, combos: list[Combination], rows: list[dict[str, Any]],
              consistency: Mapping[str, Any]) -> dict[str, Any]:
    """``summary.json``: statistics of every figure over the runs that completed,
    overall, per value of each ``--set`` parameter and per combination, with the
    ANEES of each combination against its χ² bounds."""
    ok = [row for row in rows if row["status"] == "ok"]
    columns = numeric_columns(ok, exclude=[*NOT_FIGURES, *(s.key for s in spec.settings)])
    by_parameter = {}
    for setting in spec.settings:
        by_parameter[setting.key] = {
            setting.label(value): describe_rows(
                [row for row in ok if row[setting.key] == setting.label(value)], columns)
            for value in setting.values}
    by_combination = []
    for combo in combos:
        mine = [row for row in ok if all(row[k] == v for k, v in combo.labels.items())]
        by_combination.append({"values": combo.labels, "folder": combo.slug, "runs": len(mine),
                               "metrics": describe_rows(mine, columns),
                               "consistency": consistency[combo.slug].summary()})
    return {
        **spec.identity(),
        "seeds": {"count": len(spec.seeds), "first": spec.seeds[0], "last": spec.seeds[-1]},
        "settings": {s.key: [s.label(v) for v in s.values] for s in spec.settings},
        "runs": len(rows),
        "ok": len(ok),
        "ended": sum(row["status"] == "ended" for row in rows),
        "metrics": describe_rows(ok, columns),
        "by_parameter": by_parameter,
        "combinations": by_combination,
    }


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def write_rows(path: Path, rows: list[dict[str, Any]], first: list[str]) -> None:
    """``runs.csv``: one row per run, ``first`` columns first, then every figure in the
    order first seen; an empty cell where a run has no value."""
    columns = list(first)
    for row in rows:
        columns.extend(name for name in row if name not in columns)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(name)) for name in columns])
    write_atomically(path, lambda file: file.write(buffer.getvalue().encode()))


def write_outputs(out: Path, spec: SweepSpec, combos: list[Combination],
                  rows: list[dict[str, Any]], summary: dict[str, Any],
                  consistency: Mapping[str, Any], plots: bool) -> None:
    """``runs.csv``, ``summary.json``, ``consistency.npz`` and ``plots/``."""
    write_rows(out / ROWS_FILE, rows, ["run", "seed", *(s.key for s in spec.settings),
                                       "status", "error"])
    text = json.dumps(summary, indent=2, allow_nan=False, default=_no_nan) + "\n"
    write_atomically(out / SUMMARY_FILE, lambda file: file.write(text.encode()))
    arrays = {}
    for combo in combos:
        arrays.update(consistency[combo.slug].arrays(prefix=f"{combo.slug}/"))
    write_atomically(out / SERIES_FILE, lambda file: np.savez(file, **arrays))
    if plots:
        from quad_ros.sweep.figures import write_sweep_plots  # noqa: PLC0415 (matplotlib)

        write_sweep_plots(out / PLOTS_DIR, spec.settings, combos, rows, consistency)


def _no_nan(value: Any) -> Any:
    raise TypeError(f"not JSON: {value!r}")

