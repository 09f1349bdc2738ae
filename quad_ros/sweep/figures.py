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

"""PNG figures of a sweep, written to its ``plots/``.

* ``hist_<figure>.png``: the distribution of a headline figure over the runs,
  one histogram per combination of the ``--set`` values;
* ``<parameter>.png``: each headline figure against a ``--set`` parameter
  (a box per value: median, quartiles, 5th and 95th percentiles);
* ``anees_<combination>.png``: the average NEES over the runs at each time
  step, per block and in total, with its two-sided 95 % χ² bounds (and the
  average NIS per sensor when the runs carry it).

Drawn on :class:`matplotlib.figure.Figure` objects on the Agg canvas, as the
run plots are (:mod:`quad_ros.run.plots`): no display, no pyplot state.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

#: Resolution of the written PNGs, dots per inch.
DPI = 110

#: The figures drawn, with their axis labels.
HEADLINE = {
    "tracking_rmse_m": "tracking RMSE [m]",
    "tracking_p95_m": "tracking error p95 [m]",
    "within_0_15m_pct": "time within 0.15 m [%]",
    "estimation_rmse_m": "estimation RMSE [m]",
    "estimation_nees_mean": "NEES mean (12 dof)",
    "landing_error_m": "landing error [m]",
    "touchdown_speed_mps": "touchdown speed [m/s]",
}


def _save(figure: Figure, path: Path) -> Path:
    FigureCanvasAgg(figure)
    figure.savefig(path, dpi=DPI)
    return path


def _values(rows: Sequence[Mapping[str, Any]], name: str) -> np.ndarray:
    values = [row.get(name) for row in rows if row.get("status") == "ok"]
    return np.array([v for v in values if isinstance(v, (int, float)) and not isinstance(v, bool)
                     and np.isfinite(v)], dtype=float)


def _combination_name(labels: Mapping[str, str]) -> str:
    return ", ".join(f"{k}={v}" for k, v in labels.items()) or "all runs"


def write_histograms(folder: Path, combos: Sequence[Any],
                     rows: Sequence[Mapping[str, Any]]) -> list[Path]:
    """One histogram per headline figure, the combinations overlaid."""
    written = []
    for name, label in HEADLINE.items():
        groups = [(combo, _values([r for r in rows if r["run"].startswith(combo.slug + "/")],
                                  name)) for combo in combos]
        groups = [(combo, values) for combo, values in groups if values.size]
        if not groups:
            continue
        figure = Figure(figsize=(6.4, 4.0))
        axes = figure.add_subplot()
        every = np.concatenate([values for _, values in groups])
        edges = np.histogram_bin_edges(every, bins=min(30, max(5, every.size // 3)))
        for combo, values in groups:
            axes.hist(values, bins=edges, alpha=0.55 if len(groups) > 1 else 0.9,
                      label=f"{_combination_name(combo.labels)} ({values.size})")
        axes.set_xlabel(label)
        axes.set_ylabel("runs")
        axes.set_title(f"{name} over {every.size} runs")
        axes.legend(fontsize="small")
        figure.tight_layout()
        written.append(_save(figure, folder / f"hist_{name}.png"))
    return written


def write_parameter_plots(folder: Path, settings: Sequence[Any],
                          rows: Sequence[Mapping[str, Any]]) -> list[Path]:
    """Per ``--set`` parameter: each headline figure against its values."""
    written = []
    for setting in settings:
        labels = [setting.label(v) for v in setting.values]
        names = [n for n in HEADLINE if _values(rows, n).size]
        if not names:
            continue
        figure = Figure(figsize=(4.0 * min(len(names), 4), 3.6 * ((len(names) + 3) // 4)))
        for i, name in enumerate(names):
            axes = figure.add_subplot((len(names) + 3) // 4, min(len(names), 4), i + 1)
            data = [_values([r for r in rows if r.get(setting.key) == label], name)
                    for label in labels]
            shown = [(label, values) for label, values in zip(labels, data) if values.size]
            if shown:
                axes.boxplot([values for _, values in shown], whis=(5, 95), showfliers=True)
                axes.set_xticks(range(1, len(shown) + 1),
                                [label if len(label) <= 12 else label[:11] + "…"
                                 for label, _ in shown], fontsize="small")
            axes.set_xlabel(setting.key, fontsize="small")
            axes.set_ylabel(HEADLINE[name], fontsize="small")
        figure.suptitle(f"figures against {setting.key} (box: quartiles, whiskers p5-p95)")
        figure.tight_layout()
        safe = "".join(c if c.isalnum() or c in "._-" else "_" for c in setting.key)
        written.append(_save(figure, folder / f"{safe}.png"))
    return written


def write_consistency_plots(folder: Path, combos: Sequence[Any],
                            consistency: Mapping[str, Any]) -> list[Path]:
    """Per combination: each average (ANEES per block, ANIS per sensor) over time
    with its χ² bounds, on a log scale."""
    written = []
    for combo in combos:
        series = consistency[combo.slug].series
        if not series:
            continue
        names = consistency[combo.slug].names()
        figure = Figure(figsize=(8.0, 2.4 * len(names) + 0.6))
        for i, name in enumerate(names):
            average = series[name]
            axes = figure.add_subplot(len(names), 1, i + 1)
            time_s, mean = average.time_s, average.average
            low, high = average.bounds()
            summary = average.summary()
            axes.fill_between(time_s, low, high, color="tab:green", alpha=0.2, step="mid",
                              label="95 % χ² bounds")
            axes.plot(time_s, mean, lw=0.8, color="tab:blue",
                      label=f"average over {summary['runs']} runs")
            axes.axhline(average.dof, color="tab:green", lw=0.6, ls="--")
            positive = mean[mean > 0]
            if positive.size:
                axes.set_yscale("log")
            kind = "ANEES" if name.startswith("nees") else "ANIS"
            axes.set_ylabel(f"{kind} {name.split('.', 1)[1]}\n({average.dof} dof)")
            axes.set_title(f"{name}: {summary['inside_pct']:.1f} % of steps inside, "
                           f"{summary['below_pct']:.1f} % below, "
                           f"{summary['above_pct']:.1f} % above", fontsize="small")
            if i == 0:
                axes.legend(fontsize="small", loc="upper left")
        figure.axes[-1].set_xlabel("time [s]")
        figure.suptitle(_combination_name(combo.labels), fontsize="small")
        figure.tight_layout(rect=(0.0, 0.0, 1.0, 1.0 - 0.25 / figure.get_figheight()))
        written.append(_save(figure, folder / f"anees_{combo.slug}.png"))
    return written


def write_sweep_plots(folder: Path, settings: Sequence[Any], combos: Sequence[Any],
                      rows: Sequence[Mapping[str, Any]],
                      consistency: Mapping[str, Any]) -> list[Path]:
    """Every figure of a sweep into ``folder``; returns the files written."""
    folder.mkdir(parents=True, exist_ok=True)
    return [*write_histograms(folder, combos, rows),
            *write_parameter_plots(folder, settings, rows),
            *write_consistency_plots(folder, combos, consistency)]
