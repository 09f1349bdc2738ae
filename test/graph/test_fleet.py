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

"""Several vehicles on one lockstep clock."""

from __future__ import annotations

import json

import numpy as np
import pytest

from quad_ros import cli
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.closed_loop import run_scenario
from quad_ros.core.params.files import load_profile
from quad_ros.run.plan import plan_run

DURATION_S = 4.0


@pytest.fixture(scope="module")
def fleet(tmp_path_factory):
    out = tmp_path_factory.mktemp("fleet") / "run"
    code = cli.main(["run", "mission", "--vehicles", "3", "--duration", str(DURATION_S),
                     "--out", str(out), "--quiet", "--no-plots"])
    assert code == 0
    return json.loads((out / "metrics.json").read_text())


def test_each_vehicle_has_its_namespace_and_one_clock_is_shared(fleet):
    counts = fleet["message_counts"]
    ticks = plan_run("mission", vehicles=3, duration_s=DURATION_S).ticks
    # A tick offered again (its command late, on a busy machine) is recorded again.
    again = {ns: fleet["node_counts"][f"{ns}/plant"]["ticks_offered_again"]
             for ns in ("/quad1", "/quad2", "/quad3")}
    assert counts["/clock"] >= ticks
    for i in (1, 2, 3):
        for topic in ("ground_truth/odom", "reference", "rotor_cmd"):
            assert ticks <= counts[f"/quad{i}/{topic}"] <= ticks + again[f"/quad{i}"]
    assert "/quad/ground_truth/odom" not in counts


def test_vehicles_start_apart_and_fly_the_same_path_moved(fleet):
    alone = run_scenario("mission", duration_s=DURATION_S).state[-1, 0:3]
    spacing = load_profile("default", "plant")["vehicle_spacing_m"]
    for i, (name, figures) in enumerate(sorted(fleet["vehicles"].items())):
        expected = alone + np.array([i * spacing, 0.0, 0.0])
        assert np.allclose(figures["final_position_m"], expected, atol=1e-9), name
        assert figures["tracking_rmse_m"] == pytest.approx(
            fleet["vehicles"]["/quad1"]["tracking_rmse_m"], abs=1e-12)


def test_noisy_vehicles_get_their_own_noise():
    plan = plan_run("mission_noisy", vehicles=2, duration_s=1.0)
    seeds = [plan.sections[f"/quad{i}/**"]["run_seed"] for i in (1, 2)]
    assert seeds[0] != seeds[1]
    assert plan.topics().keys() >= {"/clock", "/quad1/gps/fix", "/quad2/estimate/odom"}


def test_zero_vehicles_is_refused():
    with pytest.raises(ParameterError, match="vehicles"):
        plan_run("mission", vehicles=0)
