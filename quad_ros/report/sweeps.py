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
the seed, swept over seeds on the core loop in both filter configurations.

The core loop gives the graph's numbers (``test/test_graph.py`` compares them to 1e-9), and it
is what fits the report's time on a small machine. One Dask cluster serves
every sweep; each sweep's folder is a plain ``quad-ros sweep`` output.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from quad_ros.core.params.files import load_run_parameters, node_parameters
from quad_ros.core.params.getters import get_bool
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
    #: Whether the scenario's path ends on the ground (:func:`ends_on_the_ground`).
    lands: bool = True

    def combination(self, value: str) -> dict[str, Any]:
        """The summary of the runs with ``use_specific_force`` at ``value``."""
        for combo in self.summary["combinations"]:
            if combo["values"].get(SETTING) == value:
                return combo
        raise KeyError(f"{self.scenario}: no runs with {SETTING}={value}")


def run_sweeps(work: Path, scenarios: list[str], seeds: list[int], duration_s: float | None,
               log: Callable[[str], None], workers: int | None = None) -> list[SweepTable]:
    """Sweep each of ``scenarios`` over ``seeds`` in both filter configurations into
    ``work/<scenario>/``, on one local cluster; ANEES plots are drawn."""
    setting = parse_setting(f"{SETTING}={','.join(FILTER_CONFIGURATIONS)}")
    client, cluster = dask_client(workers, None)
    tables = []
    try:
        for scenario in scenarios:
            log(f"sweep of {scenario}: {len(seeds)} seeds x {len(setting.values)} "
                "filter configurations (core loop)")
            spec = SweepSpec(scenario, seeds, [setting], core=True, duration_s=duration_s)
            outcome = run_sweep(spec, work / scenario, client=client, progress=False)
            if outcome.failed:
                raise RuntimeError(f"sweep of {scenario}: {outcome.failed} runs failed "
                                   f"(see {work / scenario / 'runs.csv'})")
            lands = ends_on_the_ground(load_run_parameters(scenario, "default"))
            tables.append(SweepTable(scenario, work / scenario, outcome.summary, lands))
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    return tables
