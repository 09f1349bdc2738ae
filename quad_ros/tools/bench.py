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

"""``quad-ros bench``: real-time factors of the core loop and of the graph.

Every figure is the median of several runs of ``mission_noisy`` on the
``default`` profile (physics 1 kHz, control 100 Hz, GPS 10 Hz, recording on),
measured in this one process so that the ratios compare like with like. The
lockstep round latency is the wall time between two ticks of the plant.
"""

from __future__ import annotations

import os
import platform
import statistics
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from quad_ros.core import sensors
from quad_ros.core.closed_loop import run_scenario
from quad_ros.run.graph import run
from quad_ros.run.in_process import run_in_process
from quad_ros.run.plan import plan_run, write_parameter_file


SCENARIO = "mission_noisy"


def _core_rtf(duration_s: float) -> float:
    result = run_scenario(SCENARIO, duration_s=duration_s)
    return duration_s / result.wall_time_s


def _graph_run(duration_s: float, *, processes: bool = False, vehicles: int = 1,
               control_rate_hz: float | None = None) -> dict[str, Any]:
    plan = plan_run(SCENARIO, duration_s=duration_s, vehicles=vehicles)
    if control_rate_hz is not None:
        shared = plan.sections["/**"]
        shared["control_rate_hz"] = float(control_rate_hz)
        # A sensor samples a tick's truth at most once: no faster than the ticks.
        for sensor in sensors.NAMES:
            key = f"{sensor}_rate_hz"
            shared[key] = min(float(shared[key]), float(control_rate_hz))
        plan.control_period_s = 1.0 / control_rate_hz
    with tempfile.TemporaryDirectory(prefix="quad_ros_bench_") as folder:
        outcome = run(plan, Path(folder) / "run", processes=processes, progress=False)
    ticks = np.diff(np.asarray(outcome.tick_wall_s)) if outcome.tick_wall_s else np.array([])
    return {"rtf": outcome.sim_time_s / outcome.wall_time_s,
            "round_ms": ticks * 1e3}


def profile_in_process(duration_s: float) -> dict[str, float]:
    """One in-process run with every bus callback timed: µs per tick by callback
    (nested deliveries are queued, not nested, so the figures do not overlap)."""
    plan = plan_run(SCENARIO, duration_s=duration_s)
    with tempfile.TemporaryDirectory(prefix="quad_ros_profile_") as folder:
        params_file = write_parameter_file(plan, Path(folder) / "params.yaml")
        outcome = run_in_process(plan, params_file, Path(folder) / "bag", timed_bus=True)
    ticks = outcome.sim_time_s / plan.control_period_s
    per_tick = {key: 1e6 * seconds / ticks for key, seconds in outcome.callback_time_s.items()}
    per_tick = dict(sorted(per_tick.items(), key=lambda item: -item[1]))
    per_tick["(wall time of a tick)"] = 1e6 * outcome.wall_time_s / ticks
    return per_tick


def _median(values: list[float]) -> float:
    return float(statistics.median(values))


def run_bench(runs: int = 3, duration_s: float = 20.0, quick: bool = False,
              profile: bool = False) -> dict[str, Any]:
    """Measure every figure; ``quick`` skips the processes and the sweeps (for tests);
    ``profile`` adds where an in-process tick's time goes (``profile_us_per_tick``)."""
    started = time.perf_counter()
    report: dict[str, Any] = {
        "scenario": SCENARIO, "profile": "default", "sim_duration_s": duration_s,
        "runs_per_figure": runs,
        "machine": {"python": platform.python_version(), "processor": platform.processor(),
                    "machine": platform.machine(), "cpus": _cpus()},
    }
    every: dict[str, list[float]] = {}  # each run's figure, beside the medians
    every["rtf_core"] = [_core_rtf(duration_s) for _ in range(runs)]
    report["rtf_core"] = _median(every["rtf_core"])
    in_process = [_graph_run(duration_s) for _ in range(runs)]
    every["rtf_in_process"] = [r["rtf"] for r in in_process]
    report["rtf_in_process"] = _median(every["rtf_in_process"])
    rounds = np.concatenate([r["round_ms"] for r in in_process])
    report["round_latency_ms"] = {"p50": float(np.percentile(rounds, 50)),
                                  "p99": float(np.percentile(rounds, 99))}
    report["graph_overhead"] = report["rtf_core"] / report["rtf_in_process"]
    if not quick:
        processes = [_graph_run(duration_s, processes=True) for _ in range(runs)]
        every["rtf_processes"] = [r["rtf"] for r in processes]
        report["rtf_processes"] = _median(every["rtf_processes"])
        rounds = np.concatenate([r["round_ms"] for r in processes])
        report["round_latency_processes_ms"] = {"p50": float(np.percentile(rounds, 50)),
                                                "p99": float(np.percentile(rounds, 99))}
        every["rtf_10_vehicles"] = [_graph_run(duration_s, vehicles=10)["rtf"]
                                    for _ in range(runs)]
        report["rtf_10_vehicles"] = _median(every["rtf_10_vehicles"])
        report["sweep_control_rate_hz"] = {
            str(rate): _graph_run(duration_s, control_rate_hz=rate)["rtf"]
            for rate in (50, 100, 200)}
        report["sweep_vehicles"] = {
            str(n): _graph_run(duration_s, vehicles=n)["rtf"] for n in (1, 2, 4, 10)}
    if profile:
        report["profile_us_per_tick"] = profile_in_process(duration_s)
    report["every_run"] = every
    report["bench_wall_time_s"] = time.perf_counter() - started
    return report


def _cpus() -> int:
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()


def format_table(report: dict[str, Any]) -> str:
    """The report as a plain-text table."""
    lines = [f"quad-ros bench: {report['scenario']}, {report['sim_duration_s']:g} s sim, "
             f"median of {report['runs_per_figure']} runs, {report['machine']['cpus']} CPUs"]
    every = report.get("every_run", {})
    for key in ("rtf_core", "rtf_in_process", "rtf_processes", "rtf_10_vehicles"):
        if key in report:
            runs = ", ".join(f"{v:.1f}" for v in every.get(key, []))
            lines.append(f"  {key:24s} {report[key]:8.1f}" + (f"   (runs: {runs})" if runs else ""))
    lines.append(f"  {'graph_overhead':24s} {report['graph_overhead']:8.2f}")
    lat = report["round_latency_ms"]
    lines.append(f"  {'round p50 / p99 (ms)':24s} {lat['p50']:8.3f} / {lat['p99']:.3f}")
    if "round_latency_processes_ms" in report:
        lat = report["round_latency_processes_ms"]
        lines.append(f"  {'processes p50 / p99':24s} {lat['p50']:8.3f} / {lat['p99']:.3f}")
    for key in ("sweep_control_rate_hz", "sweep_vehicles"):
        if key in report:
            cells = ", ".join(f"{k}: {v:.1f}" for k, v in report[key].items())
            lines.append(f"  {key:24s} {cells}")
    if "profile_us_per_tick" in report:
        lines.append("  in-process tick, µs by bus callback (one timed run):")
        for name, us in report["profile_us_per_tick"].items():
            lines.append(f"    {us:8.1f}  {name}")
    return "\n".join(lines)
