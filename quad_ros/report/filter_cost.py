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

"""Cost per call of the core filters' steps: a micro-benchmark, in a process of its own.

:func:`filter_costs_isolated` runs :func:`main` in a fresh Python process: the
arguments go in as JSON on stdin, the costs come back as JSON on stdout.
"""

from __future__ import annotations

import dataclasses
import json
import os
import statistics
import subprocess
import sys
import timeit
from typing import Any

import numpy as np

from quad_ros.core.estimation.settings import (extended_kalman_filter_from_params,
                                               kalman_filter_from_params)
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.run.processes import PACKAGE_ROOT


def filter_costs_isolated(vehicle: VehicleParams, estimator: dict[str, Any], dt_s: float,
                          quick: bool) -> dict[str, dict[str, float]]:
    """:func:`filter_costs` in a fresh Python process with BLAS limited to one thread.

    A 12×12 product gains nothing from BLAS threads, and when the machine is busy
    their hand-offs cost milliseconds per call: one thread measures the filters,
    not the scheduler. A fresh process also leaves the graph runs' state out.
    """
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    payload = json.dumps({"vehicle": dataclasses.asdict(vehicle), "estimator": estimator,
                          "dt_s": dt_s, "quick": quick})
    code = (f"import sys; sys.path.insert(0, {str(PACKAGE_ROOT)!r}); "
            "from quad_ros.report.filter_cost import main; main()")
    done = subprocess.run([sys.executable, "-c", code], input=payload, capture_output=True,
                          text=True, env=env, timeout=900, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"filter micro-benchmark failed: {done.stderr.strip()[-500:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def main() -> None:
    """Entry of :func:`filter_costs_isolated`'s process: JSON arguments in, JSON costs out."""
    args = json.loads(sys.stdin.read())
    fields = args["vehicle"]
    fields["inertia_kgm2"] = tuple(fields["inertia_kgm2"])
    costs = filter_costs(VehicleParams(**fields), args["estimator"], args["dt_s"], args["quick"])
    print(json.dumps(costs))


def filter_costs(vehicle: VehicleParams, estimator: dict[str, Any], dt_s: float,
                 quick: bool) -> dict[str, dict[str, float]]:
    """Median wall time per call, µs, of each step of the core filters (micro-benchmark).

    Each figure is the median over ``repeat`` batches of the time per call in a
    batch of ``number`` calls, on a state near hover (slightly tilted and moving,
    so the EKF's Jacobians are generic).
    """
    number, repeat = (20, 3) if quick else (300, 9)
    x0 = [0.0, 0.0, 5.0, 0.2, -0.1, 0.05, 0.02, -0.01, 0.1, 0.01, 0.0, -0.01]
    gamma = [vehicle.hover_gamma + d for d in (0.01, -0.01, 0.005, 0.0)]
    r3 = np.diag([0.25, 0.25, 0.25])
    costs: dict[str, dict[str, float]] = {}
    for name, build in (("kf", kalman_filter_from_params),
                        ("ekf", extended_kalman_filter_from_params)):
        f = build(vehicle, estimator, dt_s, x0)
        steps = {
            "predict": lambda: f.predict(gamma),
            "update_position": lambda: f.update_position([0.1, -0.1, 5.1], r3),
            "update_attitude": lambda: f.update_attitude([0.02, -0.01, 0.1], r3 * 4e-4),
            "update_specific_force": lambda: f.update_specific_force([0.1, 0.0, 9.8], gamma,
                                                                     r3 * 0.01),
            "update_rates": lambda: f.update_rates([0.01, 0.0, -0.01], r3 * 1e-4),
        }
        costs[name] = {}
        for step, call in steps.items():
            f.reset(x0, np.eye(12) * 0.1)
            batches = timeit.repeat(call, number=number, repeat=repeat)
            costs[name][step] = statistics.median(batches) / number * 1e6
    return costs
