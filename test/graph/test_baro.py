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

"""The barometer through the graph: its pressures on the wire and their fusion, as
the core loop has them (the rest of the barometer: ``core/test_baro.py``)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from quad_ros.bag.reader import read_bag
from quad_ros.core.closed_loop import simulate
from quad_ros.core.params.files import node_parameters
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.run import graph
from quad_ros.run.plan import plan_run
from quad_ros.run.recorded import result_from_bag

from helpers import stamp_ns

USE_BARO = {"/**/estimator": {"use_baro": True}}


def test_the_graph_fuses_the_barometer_as_the_core_loop_does(tmp_path):
    plan = plan_run("mission_noisy", seed=0, duration_s=3.0, overrides=USE_BARO)
    outcome = graph.run(plan, tmp_path / "out", progress=False)
    assert not outcome.interrupted and outcome.ended is None
    pressures = {}
    for record in read_bag(tmp_path / "out" / "bag"):
        if record.topic == f"{plan.namespace}/baro/pressure":
            pressures.setdefault(stamp_ns(record.message), record.message)
    rate_hz = plan.values("baro")["baro_rate_hz"]
    samples = math.floor(plan.duration_s * rate_hz + 1e-9) + 1  # t = 0 to the end
    assert list(pressures) == [round(k * 1e9 / rate_hz) for k in range(samples)]
    variance = plan.values("baro")["sigma_pa"] ** 2
    assert all(m.variance == pytest.approx(variance) for m in pressures.values())
    core = simulate(plan.sections, seed=0, duration_s=3.0)
    vehicle = VehicleParams.from_params(node_parameters(plan.sections, "plant"))
    recorded = result_from_bag(tmp_path / "out" / "bag", scenario=plan.scenario, seed=0,
                               vehicle=vehicle, namespace=plan.namespace)
    assert np.max(np.abs(recorded.estimate - core.estimate)) < 1e-9
    assert np.max(np.abs(recorded.state - core.state)) < 1e-9
    counts = outcome.node_counts[f"{plan.namespace}/estimator"]
    expected = core.extra["estimator_counts"]
    assert {key: counts[key] for key in expected} == expected
    assert expected["baro_accepted"] == samples and expected["baro_rejected"] == 0
