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

"""``quad-ros report``: fly the studies' runs, analyse them, draw and write the report.

:func:`write_report` flies every run (:mod:`.runs`), then writes each section
(:mod:`.sections`, with :mod:`quad_ros.report` for the numbers computed
offline and :mod:`.figures` for the report's own figures) into ``report.md``
and ``report.json``. Only the standard library is imported up front, so
``quad-ros report --help`` is instant.
"""

from __future__ import annotations

import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from quad_ros.core.params.files import load_run_parameters, node_parameters, scenario_names
from quad_ros.core.vehicle.wind import WindParams
from quad_ros.report import sections
from quad_ros.report.document import REPORT_FILE, Document
from quad_ros.report.filter_cost import filter_costs_isolated
from quad_ros.report.runs import QUICK_DURATION_S, Runner, set_parameter
from quad_ros.report.sweeps import (LAW_SCENARIO, compare_laws, run_sweeps, seeded_scenarios,
                                    sweep_cluster)


def default_order() -> list[str]:
    """Every shipped scenario, the studies' order first."""
    studies = ["hover", "free_fall", "yaw_spin", "linear_vs_nonlinear", "mission",
               "mission_noisy"]
    names = scenario_names()
    return [n for n in studies if n in names] + [n for n in names if n not in studies]


#: Seeds of the many-run tables (quick mode: the first two).
SWEEP_SEEDS = range(100)


def write_report(out: Path, *, seed: int = 0, quick: bool = False,
                 workers: int | None = None) -> Path:
    """Fly the studies through the graph and write ``out/report.md`` with ``out/figures/``.

    Parameters
    ----------
    out : Path
        Output folder (created if missing; files in it are replaced).
    seed : int
        Run seed of every flight.
    quick : bool
        Every run shortened to a few seconds, the ``seed``-profile table skipped
        (every section and figure is still written); the many-run tables over two
        seeds.
    workers : int, optional
        Worker processes of the many-run sweeps (default: one per core).

    Returns
    -------
    Path
        The ``report.md`` written.
    """
    # The report's modules pull in numpy, matplotlib and the graph: only when it runs.

    started = time.perf_counter()
    out = Path(out)
    doc = Document(out)
    data: dict[str, Any] = {"seed": seed, "quick": quick}

    def log(line: str) -> None:
        print(f"quad-ros report: {line}", file=sys.stderr, flush=True)

    large_error = sections.LARGE_ERROR
    with tempfile.TemporaryDirectory(prefix="quad_ros_report_") as scratch:
        runner = Runner(Path(scratch), seed, quick, log)
        flights = {name: runner.fly(name) for name in default_order()}
        large = runner.fly("linear_vs_nonlinear",
                           label=f"linear_vs_nonlinear, γ1 + {large_error:g}",
                           change=set_parameter("/**/controller", "open_loop_offset",
                                                [large_error, 0.0, 0.0, 0.0]))
        placed = runner.fly("mission", label="mission, pole placement",
                            change=set_parameter("/**/controller", "method", "place"))
        ekf = runner.fly("mission_noisy", label="mission_noisy, EKF",
                         change=set_parameter("/**/estimator", "filter", "ekf"))
        seed_flights = [] if quick else [runner.fly(name, profile="seed")
                                         for name in default_order()]
        sweep_seeds = list(SWEEP_SEEDS)[:2] if quick else list(SWEEP_SEEDS)
        work, duration_s = Path(scratch) / "sweeps", QUICK_DURATION_S if quick else None
        with sweep_cluster(workers) as client:
            sweeps = run_sweeps(client, work, seeded_scenarios(default_order()), sweep_seeds,
                                duration_s, log)
            laws = compare_laws(client, work, LAW_SCENARIO, sweeps, sweep_seeds, duration_s, log)
        log(f"control laws on {laws.scenario}: {laws.runs} runs in {laws.wall_time_s:.0f} s")
        # The headline: written first, read first.
        headline = Document(out)
        sections.many_runs(headline, sweeps, sweep_seeds, data)
        sections.control_laws(headline, laws, sweep_seeds, data)
    runs_wall = time.perf_counter() - started
    noisy = flights["mission_noisy"]
    log("figures and tables")

    sections.q1(doc, flights["hover"], flights["free_fall"], flights["yaw_spin"], data)
    links = {"operating_point": sections.q2(doc, flights["linear_vs_nonlinear"], large,
                                            flights["hover"], data)}
    sections.q3(doc, flights["mission"], placed, data)
    seed_sections = load_run_parameters("mission_noisy", "seed")
    links["nees"] = sections.q4(doc, noisy, seed_sections, data)
    costs = filter_costs_isolated(noisy.vehicle, node_parameters(noisy.plan.sections, "estimator"),
                                  noisy.plan.control_period_s, quick)
    sections.filters(doc, noisy, ekf, costs, data)
    default_rows = [*flights.values(), large, placed, ekf]
    sections.every_scenario(doc, default_rows, seed_flights, noisy, seed_sections)
    sections.corrections(doc, links, noisy.vehicle,
                         WindParams.from_params(node_parameters(noisy.plan.sections, "plant")))

    total = time.perf_counter() - started
    data.update(wall_time_s=total, runs_wall_time_s=runs_wall, runs=runner.count,
                metrics={"default": [f.metrics for f in default_rows],
                         "seed": [f.metrics for f in seed_flights]})
    duration = ("every run shortened to at most "
                f"{QUICK_DURATION_S:g} s of sim time (quick mode)" if quick
                else "every run at its full duration")
    sweep_runs = sum(sweep.summary["runs"] for sweep in sweeps) + laws.runs
    lines = (sections.header(runner.count, sweep_runs, seed, duration, total) + headline.lines
             + sections.one_run_each(seed, default_rows) + doc.lines
             + sections.footer(seed, quick))
    path = out / REPORT_FILE
    path.write_text("\n".join(lines))
    (out / "report.json").write_text(json.dumps(data, indent=2, default=_json_default) + "\n")
    log(f"wrote {path} in {total:.0f} s")
    return path


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")
