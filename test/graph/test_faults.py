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

"""The ``gps_outage`` scenario (docs/faults.md): its targets over ten seeds, flown in
the core loop (which reproduces the graph's numbers), and a flight through the
graph, the fixes of the outage marked on the wire and the figures of the core
loop (the faults themselves: ``core/test_faults.py``)."""

from __future__ import annotations

import contextlib
import io
import json
import math

import numpy as np
import pytest

from quad_ros import cli
from quad_ros.bag.reader import read_bag
from quad_ros.core.closed_loop import simulate
from quad_ros.core.metrics.faults import fault_figures
from quad_ros.core.params.files import load_profile, load_run_parameters
from quad_ros.core.sensors.gps import COVARIANCE_TYPE_UNKNOWN, STATUS_NO_FIX
from quad_ros.run.plan import plan_run

from helpers import stamp_ns

#: The outage of the gps_outage scenario, s.
OUTAGE = (40.0, 50.0)
#: Seeds of the gps_outage targets.
TARGET_SEEDS = range(10)


def in_window(stamp: int, window) -> bool:
    return round(window[0] * 1e9) <= stamp < round(window[1] * 1e9)


# --- gps_outage: the targets ----------------------------------------------------------------
#
# These need an estimator that predicts through a fix flagged NO_FIX instead of
# fusing it (docs/faults.md).


def outage_figures(seed: int) -> tuple[dict, object]:
    sections = load_run_parameters("gps_outage")
    result = simulate(sections, seed=seed)
    return fault_figures(sections, result)["faults"]["gps"]["outage"], result


@pytest.fixture(scope="module")
def outage_runs():
    return {seed: outage_figures(seed) for seed in TARGET_SEEDS}


@pytest.mark.parametrize("seed", TARGET_SEEDS)
def test_gps_outage_is_flown_on_prediction_and_recovers(outage_runs, seed):
    figures, result = outage_runs[seed]
    print(seed, {k: v for k, v in figures.items() if k != "window_s"})
    inside = (result.time_s >= OUTAGE[0] - 1e-9) & (result.time_s < OUTAGE[1] - 1e-9)
    # Every tick of the outage, at the control rate.
    control_rate_hz = load_profile("default", "estimator")["control_rate_hz"]
    assert figures["samples"] == inside.sum() == round((OUTAGE[1] - OUTAGE[0]) * control_rate_hz)
    assert figures["max_error_m"] < 1.0
    assert figures["inside_3sigma"] is True  # the 3σ band holds the truth at every sample
    assert figures["recovery_s"] is not None and figures["recovery_s"] <= 5.0
    # The position covariance grows through the outage, and once fixes return it
    # gives back at least three quarters of that growth within 5 s.
    sigma = np.sqrt(result.covariance[inside][:, [0, 1, 2], [0, 1, 2]])
    assert np.all(np.diff(sigma, axis=0) >= -1e-12)
    assert figures["sigma_end_m"] > 1.3 * figures["sigma_start_m"]
    after = np.flatnonzero(result.time_s >= OUTAGE[1] + 5.0 - 1e-9)[0]
    sigma_after = np.max(np.sqrt(np.diag(result.covariance[after])[0:3]))
    growth = figures["sigma_end_m"] - figures["sigma_start_m"]
    assert sigma_after - figures["sigma_start_m"] < 0.25 * growth
    assert result.metrics()["landing_error_m"] < 0.2


# --- through the graph ---------------------------------------------------------------------


def test_gps_outage_through_the_graph_marks_the_fixes_and_agrees_with_the_core(tmp_path):
    duration = OUTAGE[1] + 6.0
    out = tmp_path / "out"
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = cli.main(["run", "gps_outage", "--out", str(out), "--quiet", "--no-plots",
                         "--seed", "0", "--duration", str(duration)])
    assert code == 0
    figures = json.loads((out / "metrics.json").read_text())
    assert figures["ended"] is None and figures["scenario"] == "gps_outage"
    fixes = {}  # the first of each stamp (a tick offered again repeats its messages)
    for record in read_bag(out / "bag"):
        if record.topic == "/quad/gps/fix":
            fixes.setdefault(stamp_ns(record.message), record.message)
    stamps, fixes = list(fixes), list(fixes.values())
    plan = plan_run("gps_outage", seed=0, duration_s=duration)
    rate_hz = plan.values("gps")["gps_rate_hz"]
    assert stamps == [round(k * 1e9 / rate_hz)
                      for k in range(math.floor(duration * rate_hz + 1e-9) + 1)]
    for stamp, fix in zip(stamps, fixes):
        lost = in_window(stamp, OUTAGE)
        assert (fix.status.status == STATUS_NO_FIX) == lost, stamp
        assert (fix.position_covariance_type == COVARIANCE_TYPE_UNKNOWN) == lost, stamp
        assert all(math.isnan(v) for v in (fix.latitude, fix.longitude, fix.altitude)) == lost
    # Every fix of the outage's span flagged, at the GPS's rate.
    assert sum(in_window(s, OUTAGE) for s in stamps) == round((OUTAGE[1] - OUTAGE[0]) * rate_hz)
    # The graph flies what the core loop flies, and reports the same figures.
    core = simulate(plan.sections, seed=0, duration_s=duration)
    core_figures = fault_figures(plan.sections, core)["faults"]["gps"]["outage"]
    graph_figures = figures["faults"]["gps"]["outage"]
    assert graph_figures.keys() == core_figures.keys()
    for key, value in core_figures.items():
        if isinstance(value, float):
            assert graph_figures[key] == pytest.approx(value, abs=1e-9), key
        else:
            assert graph_figures[key] == value, key
    assert graph_figures["max_error_m"] < 1.0 and graph_figures["inside_3sigma"] is True
    assert "gps outage [40, 50) s: max error" in stdout.getvalue()

