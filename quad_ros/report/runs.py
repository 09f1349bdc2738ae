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

"""Running the report's flights: each through the node graph, in this process, read back.

:class:`Runner` plans a scenario (:func:`quad_ros.run.plan.plan_run`), optionally
changes its parameters, runs it (:func:`quad_ros.run.graph.run`) into a scratch
folder and rebuilds its time series from the bag
(:func:`quad_ros.run.recorded.result_from_bag`) as a :class:`Flight`.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from quad_ros.bag.reader import read_bag
from quad_ros.core.params.files import node_parameters
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.run.graph import run
from quad_ros.run.plan import plan_run
from quad_ros.run.recorded import result_from_bag, state_of

#: Sim seconds of every run in quick mode (free fall keeps its own 3 s).
QUICK_DURATION_S = 4.0


@dataclass
class Flight:
    """One run of the graph, read back from its bag.

    Attributes
    ----------
    label : str
        Row name (the scenario, or the scenario and what was changed).
    profile : str
        ``default`` or ``seed``.
    plan : RunPlan
    result : SimulationResult
        Time series rebuilt from the bag.
    metrics : dict
        The figures of ``metrics.json`` for this run.
    twin : (N, 12) array or None
        The linear twin's state at the same ticks (``linear_vs_nonlinear`` only).
    """

    label: str
    profile: str
    plan: Any
    result: Any
    metrics: dict[str, Any]
    twin: np.ndarray | None = None

    @property
    def vehicle(self) -> VehicleParams:
        return self.result.vehicle


def _stamps_ns(time_s: np.ndarray) -> np.ndarray:
    return np.rint(np.asarray(time_s) * 1e9).astype(np.int64)


def _odometry_states(bag: Path, topic: str) -> dict[int, np.ndarray]:
    """Stamp (ns) -> 12-state vector of every Odometry recorded on ``topic``."""
    states = {}
    for record in read_bag(bag):
        if record.topic == topic:
            stamp = record.message.header.stamp
            states[int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)] = state_of(record.message)
    return states


class Runner:
    """Flies scenarios through the graph, in this process, into a scratch folder."""

    def __init__(self, work: Path, seed: int, quick: bool,
                 log: Callable[[str], None] | None = None) -> None:
        self.work, self.seed, self.quick = work, seed, quick
        self.log = log or (lambda line: None)
        self.count = 0

    def fly(self, scenario: str, *, label: str | None = None, profile: str = "default",
            change: Callable[[dict[str, dict[str, Any]]], None] | None = None) -> Flight:
        """Run ``scenario`` (its sections changed by ``change``) and read it back."""
        label = label or scenario
        plan = plan_run(scenario, seed=self.seed, profile=profile)
        if self.quick:
            plan = plan_run(scenario, seed=self.seed, profile=profile,
                            duration_s=min(plan.duration_s, QUICK_DURATION_S))
        if change is not None:
            change(plan.sections)
        self.count += 1
        out = self.work / f"{self.count:02d}-{profile}-{scenario}"
        self.log(f"{label} ({profile} profile, {plan.duration_s:g} s sim)")
        outcome = run(plan, out, progress=False)
        if outcome.interrupted:
            raise KeyboardInterrupt
        vehicle = VehicleParams.from_params(node_parameters(plan.sections, "plant"))
        result = result_from_bag(out / "bag", scenario=label, seed=plan.seed, vehicle=vehicle,
                                 namespace=plan.namespace, wall_time_s=outcome.wall_time_s)
        figures = result.metrics()
        figures.update(sim_time_s=outcome.sim_time_s, wall_time_s=outcome.wall_time_s,
                       real_time_factor=(outcome.sim_time_s / outcome.wall_time_s
                                         if outcome.wall_time_s > 0 else None),
                       profile=profile, message_counts=result.extra["message_counts"])
        twin = None
        if plan.linear_twin:
            states = _odometry_states(out / "bag", f"{plan.namespace}/linear/ground_truth/odom")
            twin = np.array([states[s] for s in _stamps_ns(result.time_s)])
        return Flight(label=label, profile=profile, plan=plan, result=result, metrics=figures,
                      twin=twin)


def set_parameter(section: str, key: str, value: Any) -> Callable[[dict], None]:
    """A change for :meth:`Runner.fly`: ``sections[section][key] = value`` before the run."""
    def change(sections: dict[str, dict[str, Any]]) -> None:
        sections.setdefault(section, {})[key] = value
    return change
