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

"""``quad-ros sweep``: one scenario over many seeds and parameter values, on Dask."""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from quad_ros.cli.arguments import (check_local_workers, dashboard_address, scheduler_address,
                                    worker_count)
from quad_ros.core.params.getters import ParameterError


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``sweep`` to the sub-commands of ``quad-ros``."""
    parser = commands.add_parser(
        "sweep", help="run a scenario over many seeds and parameter values on Dask",
        description="Run a scenario over many seeds and parameter values on Dask.")
    parser.add_argument("scenario", help="a scenario of config/scenarios/ (mission_noisy, ...)")
    parser.add_argument("--seeds", default="0-9", help="seeds: 0-99, 0,5,7 or 0-9,20-29 "
                                                        "(default 0-9; at most 100 000 runs)")
    parser.add_argument("--set", action="append", default=[], dest="settings",
                        metavar="KEY=V1,V2",
                        help="run every value of a parameter: node.param (estimator.filter"
                             "=kf,ekf) or a shared one (vehicle.mass_kg=0.3,0.35); "
                             "may be repeated: every combination runs")
    parser.add_argument("--workers", type=worker_count, default=None,
                        help="worker processes of the local cluster, at most one per core "
                             "(default: one per core, no more than runs); with --scheduler, "
                             "runs at a time, at most the scheduler's workers")
    parser.add_argument("--dashboard", type=dashboard_address, default=None, metavar="ADDR",
                        help="serve the local cluster's Dask dashboard at ADDR "
                             "(127.0.0.1:8787; :8787 on every interface; default: none)")
    parser.add_argument("--scheduler", type=scheduler_address, default=None, metavar="ADDRESS",
                        help="a running Dask scheduler (tcp://host:8786) instead of a local "
                             "cluster; its workers need quad_ros installed (graph runs leave "
                             "their bags under the same DIR path on the worker's host)")
    parser.add_argument("--core", action="store_true",
                        help="run the no-ROS closed loop of the core instead of the graph")
    parser.add_argument("--profile", default="default", help="parameter profile: default or seed")
    parser.add_argument("--duration", type=float, default=None, help="sim seconds per run")
    parser.add_argument("--out", required=True, help="output folder (a rerun resumes it)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    parser.set_defaults(func=command_sweep)


def command_sweep(args: argparse.Namespace) -> int:
    """``quad-ros sweep``: exit 0 when every run completed, 1 when some failed."""
    if args.scheduler is None:
        check_local_workers(args.workers)
    elif args.dashboard is not None:
        raise ParameterError("--dashboard: the scheduler at --scheduler serves its own "
                             "dashboard; --dashboard is for the local cluster")
    # Dask, numpy and the graph take seconds to import: --help (and a refused
    # option above) does not wait for them.
    from quad_ros.sweep.execute import local_dashboard, run_sweep  # noqa: PLC0415
    from quad_ros.sweep.spec import (SweepSpec, check_run_count, known_sections,  # noqa: PLC0415
                                     parse_seeds, parse_setting)

    seeds = parse_seeds(args.seeds)  # bounded before the list is made
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise ParameterError(f"--duration must be > 0, got {args.duration}")
    known = known_sections()
    settings = [parse_setting(text, known) for text in args.settings]
    keys = [s.key for s in settings]
    if len(set(keys)) != len(keys):
        raise ParameterError(f"--set: a parameter is given twice ({', '.join(keys)})")
    check_run_count(len(seeds), settings)
    spec = SweepSpec(args.scenario, seeds, settings, profile=args.profile,
                     core=args.core, duration_s=args.duration)
    out = Path(args.out)
    with local_dashboard(args.dashboard):
        outcome = run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler,
                            progress=not args.quiet, plots=not args.no_plots)
    print_summary(outcome, out)
    return 1 if outcome.failed or outcome.summary["ended"] else 0


def print_summary(outcome: Any, out: Path) -> None:
    summary = outcome.summary
    throughput = summary["throughput"]
    rate = ""
    if throughput["runs_per_min"]:
        rate = f", {throughput['runs_per_min']:.1f} runs/min"
    if throughput["cpu_s_per_run"] is not None:
        rate += (f" ({throughput['cpu_s_per_run']:.1f} CPU s a run, "
                 f"{throughput['cores_used']:.2f} cores busy)")
    print(f"{summary['scenario']} ({summary['mode']}): {summary['runs']} runs, "
          f"{outcome.executed} run now, {outcome.skipped} finished before, "
          f"{outcome.failed} failed, {summary['ended']} ended early; "
          f"{outcome.wall_time_s:.1f} s{rate}")
    for combo in summary["combinations"]:
        name = ", ".join(f"{k}={v}" for k, v in combo["values"].items()) or "all runs"
        print(f"  {name} ({combo['runs']} runs):")
        for key in ("tracking_rmse_m", "tracking_p95_m", "estimation_rmse_m",
                    "estimation_nees_mean", "landing_error_m"):
            stats = combo["metrics"].get(key)
            if stats and stats.get("count"):
                print(f"    {key}: mean {stats['mean']:.3f}, std {stats['std']:.3f}, "
                      f"p95 {stats['p95']:.3f}, worst {stats['worst']:.3f}")
        for name_, block in combo["consistency"].items():
            if block["steps"]:
                low, high = block["band"]
                print(f"    A{name_.split('.')[0].upper()} {name_.split('.', 1)[1]} "
                      f"({block['dof']} dof): {block['inside_pct']:.1f} % of steps inside "
                      f"[{low:.2f}, {high:.2f}], {block['below_pct']:.1f} % below, "
                      f"{block['above_pct']:.1f} % above")
    print(f"wrote {out}")
