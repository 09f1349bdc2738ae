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

"""The ``quad-ros`` command: run scenarios, list and echo topics, record bags.

``quad-ros run SCENARIO`` starts every node of the scenario (one process, or
one per node with ``--processes``), runs it to the end in lockstep sim time
(or paced to the wall clock with ``--realtime``) and writes the bag,
``metrics.json``, ``params.yaml`` and ``plots/`` to the output folder.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path
from typing import Any

from .core.params import ParameterError, node_parameters, scenario_names


def _default_out(scenario: str) -> Path:
    return Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}-{scenario}"


def _metrics(result, outcome=None, extra: dict[str, Any] | None = None) -> dict[str, Any]:
    figures = result.metrics()
    if outcome is not None:
        figures["sim_time_s"] = outcome.sim_time_s
        figures["wall_time_s"] = outcome.wall_time_s
        figures["real_time_factor"] = (outcome.sim_time_s / outcome.wall_time_s
                                       if outcome.wall_time_s > 0 else None)
        figures["interrupted"] = outcome.interrupted
        figures["rejected_commands"] = outcome.rejected_commands
    figures.update(extra or {})
    return figures


def _write_outputs(out: Path, figures: dict[str, Any], result, plots: bool) -> None:
    (out / "metrics.json").write_text(json.dumps(figures, indent=2) + "\n")
    if plots and len(result.time_s) > 1:
        from .plots import write_plots  # noqa: PLC0415  (matplotlib is slow to import)
        write_plots(result, out / "plots")


def _summary(figures: dict[str, Any], out: Path) -> None:
    rtf = figures.get("real_time_factor")
    print(f"{figures['scenario']} (seed {figures['seed']}): {figures['sim_time_s']:.1f} s sim in "
          f"{figures['wall_time_s']:.2f} s wall, real-time factor "
          f"{'-' if rtf is None else f'{rtf:.1f}'}")
    for key in ("tracking_rmse_m", "within_0_15m_pct", "tracking_p95_m", "estimation_rmse_m",
                "estimation_nees_mean", "landing_error_m", "touchdown_speed_mps"):
        value = figures.get(key)
        print(f"  {key}: {'-' if value is None else f'{value:.3f}'}")
    print(f"wrote {out}")


def command_run(args: argparse.Namespace) -> int:
    """Fly one scenario through the node graph (or the core loop with ``--core``)."""
    from .core.params import VehicleParams  # noqa: PLC0415
    from .graph import plan_run, run, write_parameter_file  # noqa: PLC0415

    plan = plan_run(args.scenario, seed=args.seed, profile=args.profile,
                    duration_s=args.duration, realtime=args.realtime, vehicles=args.vehicles)
    out = Path(args.out) if args.out else _default_out(args.scenario)
    if args.core:
        from .core.simulation import simulate  # noqa: PLC0415
        out.mkdir(parents=True, exist_ok=True)
        write_parameter_file(plan, out / "params.yaml")
        result = simulate(plan.sections, seed=plan.seed, duration_s=plan.duration_s)
        figures = _metrics(result, extra={"profile": args.profile, "mode": "core"})
        _write_outputs(out, figures, result, not args.no_plots)
        _summary(figures, out)
        return 0
    from .bag import sigterm_as_keyboard_interrupt  # noqa: PLC0415
    from .run_metrics import result_from_bag  # noqa: PLC0415

    # rclpy handles signals only for its default context; the run has its own.
    sigterm_as_keyboard_interrupt()
    outcome = run(plan, out, processes=args.processes, progress=not args.quiet)
    vehicle = VehicleParams.from_params(node_parameters(plan.sections, "plant"))
    results = {ns: result_from_bag(out / "bag", scenario=plan.scenario, seed=plan.seed,
                                   vehicle=vehicle, namespace=ns,
                                   wall_time_s=outcome.wall_time_s)
               for ns in plan.namespaces}
    result = results[plan.namespace]
    mode = "processes" if args.processes else "in_process"
    figures = _metrics(result, outcome, {
        "profile": args.profile, "mode": mode, "lockstep": not args.realtime,
        "message_counts": result.extra["message_counts"]})
    if len(results) > 1:
        figures["vehicles"] = {ns: _metrics(r, outcome) for ns, r in results.items()}
    _write_outputs(out, figures, result, not args.no_plots)
    _summary(figures, out)
    return 130 if outcome.interrupted else 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``quad-ros``."""
    parser = argparse.ArgumentParser(prog="quad-ros", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="fly a scenario through the node graph")
    run.add_argument("scenario", help=f"one of: {', '.join(scenario_names())}")
    run.add_argument("--out", help="output folder (default: runs/<time>-<scenario>)")
    run.add_argument("--seed", type=int, default=None, help="run seed (default: the YAML's, 0)")
    run.add_argument("--profile", default="default", help="parameter profile: default or seed")
    run.add_argument("--duration", type=float, default=None, help="sim seconds to run")
    run.add_argument("--realtime", action="store_true", help="pace /clock to the wall clock")
    run.add_argument("--processes", action="store_true", help="one OS process per node")
    run.add_argument("--vehicles", type=int, default=1,
                     help="vehicles in namespaces /quad1../quadN on one clock (default 1: /quad)")
    run.add_argument("--core", action="store_true",
                     help="run the no-ROS closed loop of the core instead of the graph")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    run.add_argument("--quiet", action="store_true", help="no progress line")
    run.set_defaults(func=command_run)
    from . import report  # noqa: PLC0415
    report.add_report_arguments(sub.add_parser(
        "report", help="reproduce the four studies (Q1-Q4) as report.md with figures")
    ).set_defaults(func=report.cli_report)
    from . import bench  # noqa: PLC0415
    bench.add_bench_arguments(sub.add_parser("bench", help="measure real-time factors")
                              ).set_defaults(func=bench.cli_bench)
    from . import graph_tools  # noqa: PLC0415  (what ros2 topic and ros2 bag do, without them)
    for name, helptext, add, func in (
            ("topics", "list the graph's topics and types", graph_tools.add_topics_arguments,
             graph_tools.cli_topics),
            ("echo", "print a topic's messages", graph_tools.add_echo_arguments,
             graph_tools.cli_echo),
            ("record", "record topics into a rosbag2 (MCAP) bag",
             graph_tools.add_record_arguments, graph_tools.cli_record)):
        add(sub.add_parser(name, help=helptext)).set_defaults(func=func)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; bad input gives one line on stderr and exit code 2, never a traceback."""
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ParameterError, FileExistsError) as error:
        print(f"quad-ros: error: {error}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
