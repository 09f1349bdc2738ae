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

"""The report's figures over many runs: every scenario whose flight depends on
the seed, swept over seeds on the core loop in both filter configurations, and
one scenario flown with each control law of :data:`quad_ros.core.control.LAWS`.

The core loop gives the graph's numbers (``test/test_graph.py`` compares them to 1e-9), and it
is what fits the report's time on a small machine. One Dask cluster serves
every sweep (:func:`sweep_cluster`); each sweep's folder is a plain ``quad-ros sweep`` output.
"""

from __future__ import annotations

import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Iterator

from quad_ros.core.control import LAWS
from quad_ros.core.params.files import load_run_parameters, node_parameters
from quad_ros.core.params.getters import get_bool, get_str
from quad_ros.core.trajectory import trajectory_from_params
from quad_ros.sweep.execute import dask_client, run_sweep
from quad_ros.sweep.spec import SweepSpec, parse_setting

#: The two filter configurations the report tables, by ``estimator.use_specific_force``:
#: the source's 9×12 C (GPS position, IMU orientation, gyro rates) on its own, and
#: with the IMU's specific force as a fourth update.
FILTER_CONFIGURATIONS = {
    "true": "with the specific-force update",
    "false": "the source's 9×12 C",
}
SETTING = "estimator.use_specific_force"

#: The scenario flown with each control law, and the parameter that chooses the law.
LAW_SCENARIO = "mission_noisy"
LAW_SETTING = "controller.law"


def depends_on_seed(sections: dict[str, dict[str, Any]]) -> bool:
    """Whether a run of these parameters draws random numbers: sensors in the loop
    (``scenario.estimator``) or wind. A run that draws none flies the same numbers
    on every seed."""
    shared = node_parameters(sections, "plant")
    return get_bool(shared, "scenario.estimator") or get_bool(shared, "wind.enabled")


def seeded_scenarios(order: list[str]) -> list[str]:
    """The scenarios of ``order`` whose flight depends on the seed."""
    return [name for name in order if depends_on_seed(load_run_parameters(name, "default"))]


def ends_on_the_ground(sections: dict[str, dict[str, Any]]) -> bool:
    """Whether the reference path of these parameters ends on the ground (z = 0): a
    landing. ``landing_error_m`` is the distance from the path's last point, so for
    a path that ends in the air (``circle``, a hover setpoint) it is no landing's."""
    path = trajectory_from_params(node_parameters(sections, "reference"))
    return path.sample(path.duration_s).position_m[2] <= 0.0


@dataclass
class SweepTable:
    """One scenario swept over seeds, per filter configuration."""

    scenario: str
    folder: Path
    summary: dict[str, Any]
    #: One row per run (``runs.csv``'s), in the sweep's order: seed by seed.
    rows: list[dict[str, Any]] = field(default_factory=list)
    #: Whether the scenario's path ends on the ground (:func:`ends_on_the_ground`).
    lands: bool = True

    def combination(self, value: str) -> dict[str, Any]:
        """The summary of the runs with ``use_specific_force`` at ``value``."""
        for combo in self.summary["combinations"]:
            if combo["values"].get(SETTING) == value:
                return combo
        raise KeyError(f"{self.scenario}: no runs with {SETTING}={value}")

    def runs_of(self, value: str) -> list[dict[str, Any]]:
        """The rows of the runs with ``use_specific_force`` at ``value``, seed by seed."""
        return [row for row in self.rows if row.get(SETTING) == value]


@dataclass
class LawRuns:
    """One control law on the scenario's own parameters over the seeds."""

    law: str
    #: The runs' summary, as a combination of ``summary.json`` has it (``runs``, ``metrics``).
    summary: dict[str, Any]
    #: One row per run, seed by seed.
    rows: list[dict[str, Any]]
    #: The ``quad-ros sweep`` that flew them: its ``--set`` and the combination's value.
    sweep: str


@dataclass
class LawComparison:
    """The scenario over the seeds with each control law, its own law first."""

    scenario: str
    own: str
    laws: list[LawRuns]
    #: Runs flown for the comparison (the own law's are the filter sweep's), and their wall time, s.
    runs: int
    wall_time_s: float
    lands: bool = True

    def of(self, law: str) -> LawRuns:
        return next(runs for runs in self.laws if runs.law == law)


@contextmanager
def sweep_cluster(workers: int | None = None) -> Iterator[Any]:
    """A Dask client on a local cluster of ``workers`` processes (default: one per
    core) for every sweep of the report, closed at the end."""
    client, cluster = dask_client(workers, None)
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _sweep(client: Any, spec: SweepSpec, folder: Path, plots: bool) -> Any:
    outcome = run_sweep(spec, folder, client=client, progress=False, plots=plots)
    if outcome.failed:
        raise RuntimeError(f"sweep of {spec.scenario}: {outcome.failed} runs failed "
                           f"(see {folder / 'runs.csv'})")
    return outcome


def run_sweeps(client: Any, work: Path, scenarios: list[str], seeds: list[int],
               duration_s: float | None, log: Callable[[str], None]) -> list[SweepTable]:
    """Sweep each of ``scenarios`` over ``seeds`` in both filter configurations into
    ``work/<scenario>/`` on ``client``'s cluster; ANEES plots are drawn."""
    setting = parse_setting(f"{SETTING}={','.join(FILTER_CONFIGURATIONS)}")
    tables = []
    for scenario in scenarios:
        log(f"sweep of {scenario}: {len(seeds)} seeds x {len(setting.values)} "
            "filter configurations (core loop)")
        spec = SweepSpec(scenario, seeds, [setting], core=True, duration_s=duration_s)
        outcome = _sweep(client, spec, work / scenario, plots=True)
        tables.append(SweepTable(scenario, work / scenario, outcome.summary, outcome.rows,
                                 ends_on_the_ground(load_run_parameters(scenario, "default"))))
    return tables


def compare_laws(client: Any, work: Path, scenario: str, tables: list[SweepTable],
                 seeds: list[int], duration_s: float | None,
                 log: Callable[[str], None]) -> LawComparison:
    """``scenario`` over ``seeds`` on its own parameters with each law of
    :data:`~quad_ros.core.control.LAWS` (``--set controller.law=NAME``), core loop.

    The scenario's own law on its own filter configuration is the filter sweep's
    combination of that configuration when ``tables`` holds the scenario: the same
    parameters and seeds, so the same runs, not flown again.
    """
    sections = load_run_parameters(scenario, "default")
    own = get_str(node_parameters(sections, "controller"), "law", choices=tuple(LAWS))
    configuration = "true" if get_bool(node_parameters(sections, "estimator"),
                                       "use_specific_force") else "false"
    swept = next((t for t in tables if t.scenario == scenario), None)
    started = time.perf_counter()
    laws, flown = [], 0
    for law in sorted(LAWS, key=lambda name: name != own):
        if law == own and swept is not None and configuration in FILTER_CONFIGURATIONS:
            laws.append(LawRuns(law, swept.combination(configuration), swept.runs_of(configuration),
                                f"{SETTING}={configuration}"))
            continue
        log(f"sweep of {scenario}: {len(seeds)} seeds with {LAW_SETTING}={law} (core loop)")
        spec = SweepSpec(scenario, seeds, [parse_setting(f"{LAW_SETTING}={law}")], core=True,
                         duration_s=duration_s)
        outcome = _sweep(client, spec, work / f"{scenario}-{law}", plots=False)
        laws.append(LawRuns(law, outcome.summary["combinations"][0], outcome.rows,
                            f"{LAW_SETTING}={law}"))
        flown += outcome.executed
    return LawComparison(scenario, own, laws, flown, time.perf_counter() - started,
                         ends_on_the_ground(sections))
