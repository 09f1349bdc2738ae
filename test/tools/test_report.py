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

"""``quad-ros report``: a quick report through the graph, its links, tables and numbers."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

from quad_ros import report
from quad_ros.cli import build_parser
from quad_ros.report.analytic import free_fall_analytic
from quad_ros.core.metrics import flight as metrics
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.params.files import load_run_parameters, node_parameters, scenario_names
from quad_ros.report.sections import LAW_COLUMNS, METRIC_COLUMNS, SWEEP_COLUMNS

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
IMAGE_LINK = re.compile(r"!\[[^\]]*\]\(([^)\s]+)\)")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    path = report.write_report(out, seed=0, quick=True)
    return path, path.read_text()


def _table_rows(text: str, heading: str) -> dict[str, list[str]]:
    """Rows (first cell without backticks -> the other cells) of the table after ``heading``."""
    lines = text[text.index(heading):].splitlines()[1:]
    start = next(i for i, line in enumerate(lines) if line.startswith("|"))
    rows = {}
    for line in lines[start + 2:]:
        if not line.startswith("|"):
            break
        cells = [c.strip() for c in line.strip("|").split(" | ")]
        rows[cells[0].strip("`")] = cells[1:]
    return rows


def test_report_has_every_section(quick):
    path, text = quick
    assert path.name == report.REPORT_FILE and path.is_file()
    for heading in ("## Q1", "### Hover", "### Free fall", "### Yaw spin", "## Q2",
                    "### What the source's operating point gives", "## Q3",
                    "### The mission on ground truth", "## Q4", "### Wind",
                    "### Consistency: NEES", "## EKF against the linear Kalman filter",
                    "## Every scenario's metrics", "## Many runs", "### `controller.law`",
                    "## One run of each scenario", "### `default` profile", "### `seed` profile",
                    "## What the source got wrong"):
        assert heading in text, heading
    corrections = text[text.index("## What the source got wrong"):]
    assert all(f"\n{i}. **" in corrections for i in range(1, 6))


def test_every_image_link_is_a_png_in_the_report_folder(quick):
    path, text = quick
    links = IMAGE_LINK.findall(text)
    assert len(links) >= 18
    for link in links:
        assert not link.startswith("/") and ".." not in link, link
        target = path.parent / link
        assert target.is_file(), link
        assert target.read_bytes()[:8] == PNG_SIGNATURE, link
        assert target.stat().st_size > 10_000, link  # drawn, not blank
    written = {p.name for p in (path.parent / report.FIGURE_FOLDER).glob("*.png")}
    assert written == {link.split("/")[-1] for link in links}


def test_no_absolute_paths(quick):
    path, text = quick
    folder = str(path.parent)
    for document in (text, (path.parent / "report.json").read_text()):
        assert folder not in document
        assert not re.search(r"(^|[\s(\"'`])/(tmp|home|root|work|usr|opt|var)/", document)
        assert not re.search(r"[A-Za-z]:\\\\", document)


def test_metrics_table_has_numbers_for_every_scenario(quick):
    _, text = quick
    rows = _table_rows(text, "## One run of each scenario")
    for name in scenario_names():
        assert name in rows, name
        cells = rows[name]
        assert len(cells) == len(METRIC_COLUMNS)
        float(cells[0])  # tracking RMSE
        float(cells[-1])  # real-time factor
    noisy = rows["mission_noisy"]
    assert 0.0 < float(noisy[3]) < 1.0  # estimation RMSE, m
    assert float(noisy[4]) > 0.0  # NEES mean
    assert rows["hover"][3] == "–"  # no estimator in the open-loop runs
    assert "*Skipped in quick mode.*" in text


SPREAD = re.compile(r"^(-?[0-9.]+) ± ([0-9.]+) \((-?[0-9.]+)\)$")


def test_many_run_tables_give_each_seeded_scenario_in_both_configurations(quick):
    # One table per filter configuration, a row per scenario that draws random
    # numbers; each cell the mean ± std (worst) over the seeds, as report.json has it
    # and as the core loop flies those seeds.
    from quad_ros.core.closed_loop import simulate
    from quad_ros.run.plan import plan_run
    from quad_ros.report.runs import QUICK_DURATION_S

    path, text = quick
    data = json.loads((path.parent / "report.json").read_text())["many_runs"]
    assert data["seeds"] == [0, 1]
    assert set(data["scenarios"]) == {"mission_noisy", "gps_outage", "circle"}
    for value in ("true", "false"):
        rows = _table_rows(text, f"### `estimator.use_specific_force: {value}`")
        assert set(rows) == set(data["scenarios"])
        for scenario, cells in rows.items():
            tracking = SPREAD.match(cells[0])
            assert tracking, cells[0]
            mean, std, worst = (float(g) for g in tracking.groups())
            assert 0.0 < mean <= worst and std >= 0.0
            stats = data["scenarios"][scenario][value]["metrics"]["tracking_rmse_m"]
            assert (mean, worst) == pytest.approx((stats["mean"], stats["worst"]), abs=5e-4)
        flown = []
        for seed in (0, 1):
            plan = plan_run("mission_noisy", seed=seed, duration_s=QUICK_DURATION_S,
                            overrides={"/**/estimator": {"use_specific_force": value == "true"}})
            flown.append(simulate(plan.sections, seed=plan.seed,
                                  duration_s=plan.duration_s).metrics()["tracking_rmse_m"])
        stats = data["scenarios"]["mission_noisy"][value]["metrics"]["tracking_rmse_m"]
        assert stats["mean"] == pytest.approx(np.mean(flown), rel=1e-12)
        assert stats["worst"] == pytest.approx(max(flown), rel=1e-12)
        assert flown[0] != flown[1]  # the seed matters to these scenarios
        total = data["scenarios"]["mission_noisy"][value]["consistency"]["nees.total"]
        assert total["runs"] == 2 and total["inside_pct"] + total["below_pct"] + \
            total["above_pct"] == pytest.approx(100.0)


def test_control_law_table_gives_each_law_over_the_seeds(quick):
    # One row per law of controller.law on mission_noisy's own parameters, each cell
    # the mean ± std (worst) of report.json; the own law's runs are the many-run
    # table's (not flown again), the others' as the core loop flies those seeds.
    from quad_ros.core.closed_loop import simulate
    from quad_ros.core.control import LAWS
    from quad_ros.run.plan import plan_run
    from quad_ros.report.runs import QUICK_DURATION_S

    path, text = quick
    data = json.loads((path.parent / "report.json").read_text())
    laws = data["control_laws"]
    assert (laws["scenario"], laws["seeds"], laws["own"]) == ("mission_noisy", [0, 1], "lqr")
    assert set(laws["laws"]) == set(LAWS)
    assert laws["runs_flown"] == 2 * (len(LAWS) - 1)
    swept = sum(combo["runs"] for scenario in data["many_runs"]["scenarios"].values()
                for combo in scenario.values())
    assert f"{swept + laws['runs_flown']} runs of the core loop" in text  # the header's count
    rows = _table_rows(text, "### `controller.law`")
    assert set(rows) == set(LAWS)
    keys = [key for key, _, _ in LAW_COLUMNS]
    assert keys == ["tracking_rmse_m", "tracking_p95_m", "estimation_rmse_m", "landing_error_m",
                    "touchdown_speed_mps"]
    many = data["many_runs"]["scenarios"]["mission_noisy"]["true"]["metrics"]
    assert laws["laws"]["lqr"]["metrics"] == {key: many[key] for key in keys}
    flown = {}
    for law in LAWS:
        flown[law] = []
        for seed in (0, 1):
            plan = plan_run("mission_noisy", seed=seed, duration_s=QUICK_DURATION_S,
                            overrides={"/**/controller": {"law": law}})
            flown[law].append(simulate(plan.sections, seed=plan.seed,
                                       duration_s=plan.duration_s).metrics())
        stats = laws["laws"][law]["metrics"]
        assert len(rows[law]) == len(keys)
        for key, cell in zip(keys[:3], rows[law]):
            values = [figures[key] for figures in flown[law]]
            assert stats[key]["mean"] == pytest.approx(np.mean(values), rel=1e-12)
            assert stats[key]["worst"] == pytest.approx(max(values), rel=1e-12)
            mean, std, worst = (float(g) for g in SPREAD.match(cell).groups())
            assert (mean, worst) == pytest.approx((stats[key]["mean"], stats[key]["worst"]),
                                                  abs=5e-4)
            assert 0.0 < mean <= worst < 0.05  # 4 s of the climb, on the estimate
    tracking = {law: [f["tracking_rmse_m"] for f in flown[law]] for law in LAWS}
    assert tracking["se3"] != tracking["lqr"]  # the law changes the flight
    paired = laws["paired"]["se3"]["tracking_rmse_m"]
    assert paired["count"] == 2
    assert paired["smaller"] == sum(s < q for s, q in zip(tracking["se3"], tracking["lqr"]))
    assert paired["mean"] == pytest.approx(np.mean(tracking["se3"]) - np.mean(tracking["lqr"]),
                                           rel=1e-9)
    # The sentence under the table quotes report.json's means.
    found = re.search(r"SE\(3\) against LQR, the means: tracking RMSE ([0-9.]+) m against "
                      r"([0-9.]+) m", text)
    assert found, "no sentence under the control-law table"
    assert float(found.group(1)) == pytest.approx(
        laws["laws"]["se3"]["metrics"]["tracking_rmse_m"]["mean"], abs=5e-5)
    assert float(found.group(2)) == pytest.approx(
        laws["laws"]["lqr"]["metrics"]["tracking_rmse_m"]["mean"], abs=5e-5)


def test_sensor_table_is_the_catalog(quick):
    # A row per sensor of the catalog, in its order, with the rate and the fusion the
    # profiles' parameters give.
    from quad_ros.core import sensors

    _, text = quick
    rows = _table_rows(text, "## Q4")
    assert list(rows) == list(sensors.NAMES)
    default = load_run_parameters("mission_noisy")
    seed = load_run_parameters("mission_noisy", "seed")
    estimator = node_parameters(default, "estimator")
    for spec in sensors.specs():
        cells = rows[spec.name]
        for sections, cell in ((default, cells[1]), (seed, cells[3])):
            rate = spec.params.from_params(node_parameters(sections, spec.name)).rate_hz
            assert float(cell) == rate
        for channel in spec.channels:
            assert channel.label in cells[5]
            assert ("off" in cells[5]) == (not channel.enabled(estimator))
        assert spec.topic in cells[6]
    assert "`baro`" in text and "1.2 Pa" in rows["baro"][2]


def test_landing_error_only_where_the_path_lands(quick):
    # circle ends in the air (config/default.yaml's circle.*: a lap at 5 m, then hold):
    # the tables give it no landing error, report.json keeps the figure.
    path, text = quick
    landing = [key for key, _, _ in METRIC_COLUMNS].index("landing_error_m")
    one_run = _table_rows(text, "## One run of each scenario")
    assert one_run["circle"][landing] == "–" and one_run["hover"][landing] == "–"
    float(one_run["mission_noisy"][landing])
    swept = [key for key, _, _ in SWEEP_COLUMNS].index("landing_error_m")
    many = _table_rows(text, "### `estimator.use_specific_force: true`")
    assert many["circle"][swept] == "–" and SPREAD.match(many["mission_noisy"][swept])
    data = json.loads((path.parent / "report.json").read_text())["many_runs"]["scenarios"]
    assert data["circle"]["true"]["lands"] is False and data["mission_noisy"]["true"]["lands"]
    assert data["circle"]["true"]["metrics"]["landing_error_m"]["count"] == 2
    assert "ends in the air (`circle`)" in text


def test_q3_names_what_computes_the_gain(quick):
    # The text says what lqr_gain calls, and what the tests check it against.
    import inspect

    from quad_ros.core.control.design import lqr_gain

    _, text = quick
    q3 = text[text.index("## Q3"):text.index("## Q4")]
    assert "solve_discrete_are" in inspect.getsource(lqr_gain)
    assert "`scipy.linalg.solve_discrete_are`" in q3
    assert "computes K with `control.dlqr`" not in q3
    assert "python-control's `control.dlqr` (to 1e-12" in q3


def test_printed_numbers(quick):
    path, text = quick
    free_fall = re.search(r"Free-fall max error .*?\*\*([0-9.e+-]+) m\*\*", text, re.S)
    assert free_fall and float(free_fall.group(1)) < 1e-6
    rank = re.search(r"Reachability: rank .*? = \*\*(\d+)\*\* of 12", text)
    assert rank and int(rank.group(1)) == 12
    source_rank = re.search(r"reachability matrix has rank \*\*(\d+)\*\* of 12", text)
    assert source_rank and int(source_rank.group(1)) < 12
    data = json.loads((path.parent / "report.json").read_text())
    assert data["free_fall_max_error_m"] == pytest.approx(float(free_fall.group(1)), rel=0.1)
    assert data["reachability_rank"] == 12
    assert data["seed_model_height_m"] > data["true_hover_height_m"] + 10.0


def test_free_fall_curve_solves_the_drag_equation():
    vehicle = VehicleParams()
    t = np.linspace(0.0, 1.0, 2001)
    z = free_fall_analytic(t, 5.0, vehicle)
    h = t[1] - t[0]
    velocity = np.gradient(z, h)
    acceleration = np.gradient(velocity, h)
    expected = -vehicle.gravity_mps2 - vehicle.linear_drag_nspm / vehicle.mass_kg * velocity
    assert z[0] == 5.0
    assert np.max(np.abs(acceleration[5:-5] - expected[5:-5])) < 1e-3


def test_nees_band_and_blocks():
    low, high = metrics.nees_band(6)
    assert low == pytest.approx(1.2373, abs=1e-3) and high == pytest.approx(14.449, abs=1e-2)
    state = np.zeros((1, 12))
    estimate = np.zeros((1, 12))
    estimate[0, 0] = 2.0   # position error 2, σ 1 -> 4 in the pose block
    estimate[0, 8] = 2 * np.pi + 0.1  # a yaw error of 0.1 once wrapped
    covariance = np.eye(12)[None] * 1.0
    covariance[0, 8, 8] = 0.01
    pose = metrics.nees_series(state, estimate, covariance, metrics.POSE_INDEX)
    twist = metrics.nees_series(state, estimate, covariance, metrics.TWIST_INDEX)
    assert pose[0] == pytest.approx(4.0 + 1.0)
    assert twist[0] == pytest.approx(0.0)


def test_yaw_spin_text_gives_the_torque_of_the_parameters(quick):
    # τ_z = b(γ1 − γ2 + γ3 − γ4) from the yaw_spin scenario's own files: hover inputs
    # plus the controller's open-loop offsets, b and I_zz of the plant.
    _, text = quick
    sections = load_run_parameters("yaw_spin")
    vehicle = VehicleParams.from_params(node_parameters(sections, "plant"))
    controller = node_parameters(sections, "controller")
    gamma = [controller["open_loop_hover_scale"] * vehicle.hover_gamma + d
             for d in controller["open_loop_offset"]]
    torque = vehicle.yaw_torque_coefficient * (gamma[0] - gamma[1] + gamma[2] - gamma[3])
    assert torque == pytest.approx(0.4)  # b = 0.2 N·m, four offsets of ±0.5
    found = re.search(r"a yaw torque b\(γ1 − γ2 \+ γ3 − γ4\) = ([0-9.]+) N·m .*?"
                      r"ψ̈ = τ_z/I_zz = ([0-9.]+) rad/s²", text)
    assert found, "no yaw torque in the yaw spin section"
    assert float(found.group(1)) == pytest.approx(torque, rel=1e-3)
    assert float(found.group(2)) == pytest.approx(torque / vehicle.inertia_kgm2[2], rel=1e-3)
    assert "2b·0.5" not in text


def test_consistency_section_judges_the_time_average(quick):
    # The table's verdict is the time average against the band of its effective
    # samples, and report.json carries the same figures.
    path, text = quick
    rows = _table_rows(text, "### Consistency: NEES")
    data = json.loads((path.parent / "report.json").read_text())["nees"]["consistency"]
    for key, row in zip(("pose", "twist", "all_12"), rows.values()):
        check = data[key]
        dof, mean, effective = int(row[0]), float(row[1]), int(row[3])
        low, high = (float(v) for v in row[4].strip("[]").split(", "))
        assert dof == check["dof"] == (12 if key == "all_12" else 6)
        assert mean == pytest.approx(check["mean"], abs=0.01)
        assert effective == check["effective_samples"] >= 1
        assert (low, high) == pytest.approx(metrics.nees_band(dof, samples=effective), abs=0.01)
        verdict = "cautious" if mean < low else "overconfident" if mean > high else "consistent"
        assert row[5] == check["verdict"] == verdict


def test_command_line_options():
    parser = build_parser()
    args = parser.parse_args(["report"])
    assert (args.out, args.seed, args.quick) == ("report", 0, False)
    args = parser.parse_args(["report", "--out", "elsewhere", "--seed", "3", "--quick"])
    assert (args.out, args.seed, args.quick) == ("elsewhere", 3, True)
    with pytest.raises(ParameterError, match="--seed"):
        args.func(parser.parse_args(["report", "--seed", "-1"]))
