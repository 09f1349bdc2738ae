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

"""``quad-ros sweep`` and the consistency over runs (ANEES, ANIS).

A small ``--core`` sweep (3 seeds x 2 values of one parameter, 5 s each) runs
on a local Dask cluster of 2 worker processes through ``--scheduler``; its
rows, summary and resume are checked against the runs' own files, and its
statistics against numpy on the rows. The χ² bounds are checked against
scipy, and the averages on synthetic filters whose consistency is known. A
graph sweep (2 seeds x 2 s, a local cluster of the command's own) gives the
figures of the core loop.
"""

from __future__ import annotations

import contextlib
import csv
import io
import json
import logging
import math
import os
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import chi2

from quad_ros import cli
from quad_ros.cli.arguments import available_cores
from quad_ros.sweep.spec import (SweepSpec, check_combinations, combinations, parse_seeds,
                                 parse_setting)
from quad_ros.sweep.consistency import (POSE_INDEX, TWIST_INDEX, AverageSeries, Consistency, Series,
                                        nees_of_run)
from quad_ros.core.params.getters import ParameterError
from quad_ros.run.plan import plan_run

from helpers import ros_domain_id, subprocess_env, wait_for, wait_for_exit

SEEDS = [0, 1, 2]
VALUES = ["true", "false"]
SETTING = "estimator.use_specific_force"
DURATION_S = 5.0
CORE_ARGS = ["sweep", "mission_noisy", "--core", "--seeds", f"{SEEDS[0]}-{SEEDS[-1]}",
             "--duration", str(DURATION_S), "--set", f"{SETTING}={','.join(VALUES)}", "--quiet"]
#: Figures whose worst run is the smallest (the others': the largest).
HIGHER_IS_BETTER = {"within_0_15m_pct", "nees_inside_pct", "real_time_factor"}


@pytest.fixture(scope="module")
def cluster():
    from distributed import LocalCluster  # noqa: PLC0415

    # On 127.0.0.1, as the sweep's own cluster: the tests open no port to the network.
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0", silence_logs=logging.ERROR) as local:
        yield local


def quad_ros(*argv: str) -> tuple[int, str, str]:
    """``quad-ros ARGV`` in this process: exit code, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(list(argv))
    return code, out.getvalue(), err.getvalue()


def read_rows(folder: Path) -> list[dict[str, str]]:
    with open(folder / "runs.csv", newline="") as file:
        return list(csv.DictReader(file))


def cell(value) -> str:
    """A metrics.json value as runs.csv writes it."""
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    return repr(value) if isinstance(value, float) else str(value)


def flat(figures: dict, prefix: str = "") -> dict:
    """metrics.json flattened independently of the sweep's code: a.b, a.0."""
    result = {}
    for key, value in figures.items():
        if isinstance(value, dict):
            result.update(flat(value, f"{prefix}{key}."))
        elif isinstance(value, list):
            result.update(flat({str(i): v for i, v in enumerate(value)}, f"{prefix}{key}."))
        else:
            result[f"{prefix}{key}"] = value
    return result


@pytest.fixture(scope="module")
def core_sweep(cluster, tmp_path_factory):
    out = tmp_path_factory.mktemp("core") / "sweep"
    code, stdout, _ = quad_ros(*CORE_ARGS, "--scheduler", cluster.scheduler_address,
                               "--out", str(out))
    assert code == 0, stdout
    return out


def test_core_sweep_writes_one_row_per_run_with_every_figure_of_its_metrics(core_sweep):
    rows = read_rows(core_sweep)
    assert len(rows) == len(SEEDS) * len(VALUES)
    assert {(int(r["seed"]), r[SETTING]) for r in rows} == {(s, v) for s in SEEDS for v in VALUES}
    assert all(r["status"] == "ok" and r["error"] == "" for r in rows)
    for row in rows:
        folder = core_sweep / "runs" / row["run"]
        figures = json.loads((folder / "metrics.json").read_text())
        assert figures["seed"] == int(row["seed"])
        assert figures["sim_time_s"] == pytest.approx(5.0)
        for key, value in flat(figures).items():
            assert row[key] == cell(value), (row["run"], key)
    # The parameter changed the runs: the figures of the two values differ.
    by_value = {v: sorted(float(r["tracking_rmse_m"]) for r in rows if r[SETTING] == v)
                for v in VALUES}
    assert by_value["true"] != by_value["false"]
    assert len({r["tracking_rmse_m"] for r in rows}) == len(rows)  # and so did the seed


def expected_statistics(values: list[float], higher_is_better: bool) -> dict:
    array = np.array(values)
    return {"count": len(values), "mean": array.mean(), "std": array.std(ddof=1),
            "p5": np.percentile(array, 5), "p50": np.median(array),
            "p95": np.percentile(array, 95),
            "worst": array.min() if higher_is_better else array.max()}


def test_summary_statistics_are_those_of_the_rows(core_sweep):
    rows = read_rows(core_sweep)
    summary = json.loads((core_sweep / "summary.json").read_text())
    assert summary["runs"] == summary["ok"] == 6 and summary["mode"] == "core"
    names = ["tracking_rmse_m", "tracking_p95_m", "within_0_15m_pct", "estimation_rmse_m",
             "estimation_nees_mean", "nees_inside_pct", "final_position_m.2"]
    groups = {"metrics": rows,
              **{f"by:{v}": [r for r in rows if r[SETTING] == v] for v in VALUES}}
    for group, members in groups.items():
        stats = (summary["metrics"] if group == "metrics"
                 else summary["by_parameter"][SETTING][group[3:]])
        for name in names:
            expected = expected_statistics([float(r[name]) for r in members],
                                           name in HIGHER_IS_BETTER)
            got = stats[name]
            for key, value in expected.items():
                assert got[key] == pytest.approx(value, rel=1e-12, abs=1e-15), (group, name, key)
    # Per combination: one value of one parameter, so the same groups.
    for combo in summary["combinations"]:
        assert combo["runs"] == 3
        value = combo["values"][SETTING]
        assert combo["metrics"] == summary["by_parameter"][SETTING][value]
    worst = summary["metrics"]["tracking_rmse_m"]
    assert next(r for r in rows if r["run"] == worst["worst_run"])["tracking_rmse_m"] == \
        repr(worst["worst"])


def test_anees_of_the_sweep_is_the_average_of_its_runs_nees(core_sweep):
    summary = json.loads((core_sweep / "summary.json").read_text())
    ticks = plan_run("mission_noisy", duration_s=DURATION_S).ticks  # a NEES per tick
    with np.load(core_sweep / "consistency.npz") as sweep_arrays:
        for combo in summary["combinations"]:
            runs = [core_sweep / "runs" / combo["folder"] / f"seed-{s}" for s in SEEDS]
            for block, dof in (("pose", 6), ("twist", 6), ("total", 12)):
                series = []
                for folder in runs:
                    with np.load(folder / "consistency.npz") as run:
                        series.append(run[f"nees.{block}.values"])
                        assert int(run[f"nees.{block}.dof"]) == dof
                average = np.mean(np.array(series, dtype=float), axis=0)
                name = f"{combo['folder']}/nees.{block}"
                assert np.allclose(sweep_arrays[f"{name}.average"], average, rtol=1e-12)
                runs_n = len(SEEDS)
                assert np.all(sweep_arrays[f"{name}.runs"] == runs_n)
                low, high = chi2.ppf([0.025, 0.975], runs_n * dof) / runs_n
                assert np.allclose(sweep_arrays[f"{name}.low"], low)
                assert np.allclose(sweep_arrays[f"{name}.high"], high)
                inside = 100.0 * np.mean((average >= low) & (average <= high))
                block_summary = combo["consistency"][f"nees.{block}"]
                assert block_summary["inside_pct"] == pytest.approx(inside)
                assert block_summary["runs"] == runs_n
                assert block_summary["steps"] == len(average) == ticks
    # ANIS: one NIS per update whose innovation the filter computed, fused or gated.
    for combo in summary["combinations"]:
        channels = {"gps", "imu_orientation", "gyro"} | (
            {"imu_specific_force"} if combo["values"][SETTING] == "true" else set())
        assert {n for n in combo["consistency"] if n.startswith("nis.")} == \
            {f"nis.{c}" for c in channels}
        for seed in SEEDS:
            folder = core_sweep / "runs" / combo["folder"] / f"seed-{seed}"
            counts = json.loads((folder / "metrics.json").read_text())["node_counts"][
                "/quad/estimator"]
            with np.load(folder / "consistency.npz") as run:
                for channel in channels:
                    values = run[f"nis.{channel}.values"]
                    assert int(run[f"nis.{channel}.dof"]) == 3
                    assert values.size == counts[f"{channel}_accepted"] + counts.get(
                        f"{channel}_rejected_innovation", 0)
                    assert np.all(values >= 0.0)
                gps_time = run["nis.gps.time_s"]
                assert gps_time.size == 51 and np.allclose(np.diff(gps_time), 0.1)
        # The sensors' noise is what the filter assumes: the ANIS near its 3 dof.
        for channel in channels:
            assert 2.0 < combo["consistency"][f"nis.{channel}"]["mean"] < 4.5, channel
    # The block NEES of one sample is the NEES of that block's marginal.
    from quad_ros.core.closed_loop import run_scenario  # noqa: PLC0415

    result = run_scenario("mission_noisy", seed=2, duration_s=1.0)
    series = nees_of_run(result.time_s, result.state, result.estimate, result.covariance)
    for k in (10, 99):
        for name, index in (("pose", POSE_INDEX), ("twist", TWIST_INDEX)):
            block = np.ix_(index, index)
            error = result.estimate[k] - result.state[k]
            error[6:9] = np.arctan2(np.sin(error[6:9]), np.cos(error[6:9]))  # Euler angles
            error = error[list(index)]
            expected = error @ np.linalg.solve(result.covariance[k][block], error)
            assert series[f"nees.{name}"].values[k] == pytest.approx(expected, rel=1e-9)


def test_a_rerun_skips_every_finished_run_and_redoes_a_deleted_one(core_sweep, cluster):
    metrics = sorted(core_sweep.glob("runs/*/seed-*/metrics.json"))
    assert len(metrics) == 6
    stamps = {path: path.stat().st_mtime_ns for path in metrics}
    before = read_rows(core_sweep)
    code, stdout, _ = quad_ros(*CORE_ARGS, "--scheduler", cluster.scheduler_address,
                               "--out", str(core_sweep))
    assert code == 0
    summary = json.loads((core_sweep / "summary.json").read_text())
    assert (summary["executed"], summary["skipped"]) == (0, 6)
    assert "0 run now, 6 finished before" in stdout
    assert {path: path.stat().st_mtime_ns for path in metrics} == stamps
    assert read_rows(core_sweep) == before

    redo = metrics[4].parent
    original = json.loads((redo / "metrics.json").read_text())
    for path in redo.iterdir():
        path.unlink()
    redo.rmdir()
    code, _, _ = quad_ros(*CORE_ARGS, "--scheduler", cluster.scheduler_address,
                          "--out", str(core_sweep))
    assert code == 0
    summary = json.loads((core_sweep / "summary.json").read_text())
    assert (summary["executed"], summary["skipped"]) == (1, 5)
    again = json.loads((redo / "metrics.json").read_text())
    assert {k: v for k, v in again.items() if "wall" not in k and k != "real_time_factor"} == \
        {k: v for k, v in original.items() if "wall" not in k and k != "real_time_factor"}
    assert {p: p.stat().st_mtime_ns for p in metrics if p.parent != redo} == \
        {p: t for p, t in stamps.items() if p.parent != redo}


def test_plots_show_the_histograms_the_parameter_and_the_anees(core_sweep):
    plots = {p.name for p in (core_sweep / "plots").glob("*.png")}
    assert {"hist_tracking_rmse_m.png", "hist_estimation_nees_mean.png",
            f"{SETTING}.png", f"anees_{SETTING}=true.png", f"anees_{SETTING}=false.png"} <= plots
    for name in plots:
        assert (core_sweep / "plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_folder_of_another_sweep_is_refused(core_sweep, cluster):
    code, _, err = quad_ros("sweep", "mission_noisy", "--core", "--seeds", "0", "--duration", "3",
                            "--scheduler", cluster.scheduler_address, "--out", str(core_sweep),
                            "--quiet")
    assert code == 2
    assert err.count("\n") == 1 and "duration_s 5.0 (now 3.0)" in err


# --- the grid ------------------------------------------------------------------------


def test_set_keys_are_checked_with_the_closest_name_and_values_read_as_ros_reads_them():
    code, out, err = quad_ros("sweep", "mission_noisy", "--core", "--out", "/nonexistent/x",
                              "--set", "estimator.use_specific_forc=true,false")
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and "did you mean 'use_specific_force'" in err
    setting = parse_setting("controller.q_diag=[10, 10, 1, 1, 1, 1, 1, 1, 1, 0.1, 0.1, 0.1],"
                                  "[1, 1, 1, 1, 1, 1, 1, 1, 1, 0.1, 0.1, 0.1]")
    assert setting.section == "/**/controller" and setting.name == "q_diag"
    assert setting.values[0][0] == 10.0 and isinstance(setting.values[0][0], float)
    shared = parse_setting("vehicle.mass_kg=0.3,1e-1,1")
    assert (shared.section, shared.values) == ("/**", [0.3, 0.1, 1.0])
    assert parse_setting("plant.wind.enabled=true,false").values == [True, False]
    with pytest.raises(ParameterError, match="belongs to /\\*\\*/controller"):
        parse_setting("estimator.q_diag=[1]")
    with pytest.raises(ParameterError, match="--seeds"):
        parse_setting("run_seed=1,2")
    assert parse_seeds("0-3,2,9") == [0, 1, 2, 3, 9]
    with pytest.raises(ParameterError):
        parse_seeds("5-1")
    # A value the run refuses is refused before anything runs, naming the combination.
    spec = SweepSpec("mission_noisy", [0], [parse_setting("vehicle.mass_kg=0.3,-1")],
                           core=True, duration_s=1.0)
    with pytest.raises(ParameterError, match="vehicle.mass_kg=-1.0"):
        check_combinations(spec, combinations(spec.settings))


# --- ANEES and ANIS --------------------------------------------------------------------


@pytest.mark.parametrize("runs,dof", [(1, 12), (20, 6), (100, 3)])
def test_average_bounds_are_the_two_sided_chi2_band_of_n_runs(runs, dof):
    rng = np.random.default_rng(runs)
    average = AverageSeries(dof, period_s=0.01)
    for _ in range(runs):
        average.add(np.arange(5) * 0.01, rng.chisquare(dof, 5))
    low, high = average.bounds()
    assert np.allclose(low, chi2.ppf(0.025, runs * dof) / runs, rtol=1e-14)
    assert np.allclose(high, chi2.ppf(0.975, runs * dof) / runs, rtol=1e-14)
    assert np.all(average.runs == runs)
    # A step reached by fewer runs has the band of its own count.
    average.add(np.array([0.05]), np.array([float(dof)]))
    low, high = average.bounds()
    assert low[-1] == pytest.approx(chi2.ppf(0.025, dof)) and average.runs[-1] == 1
    assert math.isclose(average.average[-1], dof)


def synthetic_innovations(runs: int, steps: int, inflation: float, seed: int = 7):
    """NIS of a Kalman filter on a 3-axis random walk measured with noise, over
    ``runs`` independent runs; the filter's Q and R are ``inflation`` times the
    truth's (1: a consistent filter)."""
    rng = np.random.default_rng(seed)
    q, r = 0.04, 0.25
    x = np.zeros((runs, 3))
    x_est = np.zeros((runs, 3))
    P = np.zeros(runs)  # the prior is exact: x starts at 0
    values = np.empty((runs, steps))
    for k in range(steps):
        x = x + rng.normal(0.0, math.sqrt(q), x.shape)
        z = x + rng.normal(0.0, math.sqrt(r), x.shape)
        P = P + inflation * q
        S = P + inflation * r
        y = z - x_est
        values[:, k] = np.sum(y * y, axis=1) / S
        gain = P / S
        x_est = x_est + gain[:, None] * y
        P = (1.0 - gain) * P
    return values


@pytest.mark.parametrize("inflation", [1.0, 1.5])
def test_anis_of_a_consistent_filter_is_inside_and_of_an_inflated_one_below(inflation):
    runs, steps, period = 50, 400, 0.1
    values = synthetic_innovations(runs, steps, inflation)
    consistency = Consistency(period)
    time_s = (np.arange(steps) + 1) * period
    for run in values:
        consistency.add_run({"nis.gps": Series(3, time_s, run)})
    summary = consistency.summary()["nis.gps"]
    assert summary["runs"] == runs and summary["steps"] == steps and summary["dof"] == 3
    if inflation == 1.0:
        assert 90.0 <= summary["inside_pct"] <= 99.0, summary
        assert summary["mean"] == pytest.approx(3.0, rel=0.03)
    else:  # the covariance 1.5 times too large: the average sits near 3/1.5 = 2 < 2.36
        assert summary["below_pct"] > 90.0 and summary["above_pct"] == 0.0, summary
        assert summary["mean"] == pytest.approx(2.0, rel=0.05)


# --- the graph -------------------------------------------------------------------------

#: Figures the graph gets differently by design: the wall-clock ones, the full-state
#: NEES (Odometry carries no cross-covariance between pose and twist) and the
#: landing target (the reference at the last recorded tick, in a 2 s run mid-climb).
GRAPH_ONLY = ("wall_time_s", "real_time_factor", "estimation_nees_mean", "nees_inside_pct",
              "landing_error_m", "mode")


def test_a_graph_sweep_gives_the_figures_of_the_core_loop(cluster, tmp_path):
    graph_out, core_out = tmp_path / "graph", tmp_path / "core"
    common = ["sweep", "mission_noisy", "--seeds", "3-4", "--duration", "2", "--quiet",
              "--no-plots"]
    workers = str(min(2, available_cores()))  # --workers is at most the cores
    code, stdout, err = quad_ros(*common, "--workers", workers, "--out", str(graph_out))
    assert code == 0, stdout + err
    code, _, _ = quad_ros(*common, "--core", "--scheduler", cluster.scheduler_address,
                          "--out", str(core_out))
    assert code == 0
    graph_rows, core_rows = read_rows(graph_out), read_rows(core_out)
    assert [r["run"] for r in graph_rows] == [r["run"] for r in core_rows] == \
        ["base/seed-3", "base/seed-4"]
    for graph_row, core_row in zip(graph_rows, core_rows):
        graph_figures = json.loads((graph_out / "runs" / graph_row["run"] / "metrics.json")
                                   .read_text())
        assert graph_figures["mode"] == "in_process (bus)" and not graph_figures["ended"]
        assert 1 <= graph_figures["ros_domain_id"] <= 100
        assert graph_figures["ros_domain_id"] != ros_domain_id()
        assert (graph_out / "runs" / graph_row["run"] / "bag" / "metadata.yaml").is_file()
        compared = [k for k, v in core_row.items() if k not in GRAPH_ONLY and v != ""
                    and k not in ("run", "status", "error")]
        assert "tracking_rmse_m" in compared and "estimation_rmse_m" in compared
        for key in compared:
            try:
                expected = float(core_row[key])
            except ValueError:  # the scenario's name, a flag
                assert graph_row[key] == core_row[key], key
            else:
                assert float(graph_row[key]) == pytest.approx(expected, rel=1e-9,
                                                              abs=1e-12), key
        with np.load(graph_out / "runs" / graph_row["run"] / "consistency.npz") as g, \
                np.load(core_out / "runs" / core_row["run"] / "consistency.npz") as c:
            for block in ("pose", "twist"):
                # Single precision on disk: one rounding step apart at most.
                assert np.allclose(g[f"nees.{block}.values"], c[f"nees.{block}.values"],
                                   rtol=3e-7, atol=1e-9)
                assert np.allclose(g[f"nees.{block}.time_s"], c[f"nees.{block}.time_s"])


def test_ctrl_c_ends_a_sweep_and_its_workers(tmp_path):
    """Ctrl-C in the terminal (SIGINT to the process group) while graph runs fly:
    exit 130 with one line, no traceback of a worker, no process left behind."""
    import psutil  # noqa: PLC0415 (Dask's dependency; only here)

    out = tmp_path / "sweep"
    sweep = subprocess.Popen(
        [sys.executable, "-m", "quad_ros.cli", "sweep", "hover", "--seeds", "0-1",
         "--duration", "60", "--workers", "1", "--out", str(out), "--quiet", "--no-plots"],
        env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        start_new_session=True)
    try:
        process = psutil.Process(sweep.pid)

        def flying() -> list[psutil.Process]:
            tree = process.children(recursive=True)
            return tree if any("--run-one" in p.cmdline() for p in tree
                               if p.is_running()) else []

        wait_for(flying, "graph run under way", 120.0, sweep)
        tree = flying()
        os.killpg(sweep.pid, signal.SIGINT)
        _, err = sweep.communicate(timeout=60)
    finally:
        if sweep.poll() is None:
            os.killpg(sweep.pid, signal.SIGKILL)
            sweep.wait()
    assert sweep.returncode == 130, err
    assert err.strip().splitlines()[-1] == "quad-ros: stopped by SIGINT", err
    assert "Traceback" not in err, err
    assert wait_for_exit([p.pid for p in tree], timeout_s=30.0) == []
