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

# Imports here cost every command, --help included: each command imports what it
# runs (rclpy, numpy, matplotlib take seconds), so only the standard library is here.


def _default_out(scenario: str) -> Path:
    return Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}-{scenario}"


def _metrics(result, outcome=None, extra: dict[str, Any] | None = None,
             sections: dict[str, Any] | None = None) -> dict[str, Any]:
    flown = result is not None and len(result.time_s) > 0
    figures = result.metrics() if flown else {}
    if sections is not None and flown:  # the faults of the scenario, and the estimate through them
        from types import SimpleNamespace  # noqa: PLC0415

        from quad_ros.core.metrics.faults import fault_figures  # noqa: PLC0415
        # A run read from its bag keeps every tick of the fault windows apart.
        kept = getattr(result, "kept", None)
        figures.update(fault_figures(sections, SimpleNamespace(**kept) if kept else result))
    if outcome is not None:
        figures["sim_time_s"] = outcome.sim_time_s
        figures["wall_time_s"] = outcome.wall_time_s
        figures["real_time_factor"] = (outcome.sim_time_s / outcome.wall_time_s
                                       if outcome.wall_time_s > 0 else None)
        figures["interrupted"] = outcome.interrupted
        figures["ended"] = outcome.ended
        figures["rejected_commands"] = outcome.rejected_commands
        figures["node_counts"] = outcome.node_counts
    figures.update(extra or {})
    return figures


def _write_outputs(out: Path, figures: dict[str, Any], result, plots: bool) -> None:
    (out / "metrics.json").write_text(json.dumps(figures, indent=2) + "\n")
    if plots and result is not None and len(result.time_s) > 1:
        from quad_ros.plots import write_plots  # noqa: PLC0415  (matplotlib is slow to import)
        write_plots(result, out / "plots")


def _summary(figures: dict[str, Any], out: Path) -> None:
    rtf = figures.get("real_time_factor")
    print(f"{figures.get('scenario')} (seed {figures.get('seed')}): "
          f"{figures['sim_time_s']:.1f} s sim in "
          f"{figures['wall_time_s']:.2f} s wall, real-time factor "
          f"{'-' if rtf is None else f'{rtf:.1f}'}")
    for key in ("tracking_rmse_m", "within_0_15m_pct", "tracking_p95_m", "estimation_rmse_m",
                "estimation_nees_mean", "landing_error_m", "touchdown_speed_mps"):
        value = figures.get(key)
        print(f"  {key}: {'-' if value is None else f'{value:.3f}'}")
    for sensor, kinds in figures.get("faults", {}).items():
        for kind, f in kinds.items():
            line = f"  {sensor} {kind} [{f['window_s'][0]:g}, {f['window_s'][1]:g}) s"
            if f.get("max_error_m") is not None:
                recovery = f["recovery_s"]
                line += (f": max error {f['max_error_m']:.3f} m, 3-sigma band "
                         f"{'holds' if f['inside_3sigma'] else 'misses'} the truth "
                         f"(worst {f['max_sigma_ratio']:.2f} sigma), "
                         + ("not back under 0.2 m within 5 s" if recovery is None
                            else f"back under 0.2 m {recovery:.2f} s after"))
            print(line)
    print(f"wrote {out}")


def core_figures(plan, result, profile: str) -> dict[str, Any]:
    """``metrics.json`` of a run of the core loop (``quad-ros run --core``, ``quad-ros
    sweep --core``)."""
    extra: dict[str, Any] = {"profile": profile, "mode": "core"}
    if "estimator_counts" in result.extra:
        # What the estimator node counts in a graph run: the same checks and gates.
        extra["node_counts"] = {f"{plan.namespace}/estimator": result.extra["estimator_counts"]}
    return _metrics(result, extra=extra, sections=plan.sections)


def command_run(args: argparse.Namespace) -> int:
    """Fly one scenario through the node graph (or the core loop with ``--core``)."""
    from quad_ros.core.vehicle.params import VehicleParams  # noqa: PLC0415
    from quad_ros.core.params.files import node_parameters  # noqa: PLC0415
    from quad_ros.graph import plan_run, run, write_parameter_file  # noqa: PLC0415

    plan = plan_run(args.scenario, seed=args.seed, profile=args.profile,
                    duration_s=args.duration, realtime=args.realtime, vehicles=args.vehicles,
                    without=tuple(args.without))
    out = Path(args.out) if args.out else _default_out(args.scenario)
    if args.core:
        from quad_ros.core.closed_loop import simulate  # noqa: PLC0415
        from quad_ros.run_folder import prepare_output_folder  # noqa: PLC0415
        prepare_output_folder(out)
        write_parameter_file(plan, out / "params.yaml")
        result = simulate(plan.sections, seed=plan.seed, duration_s=plan.duration_s)
        figures = core_figures(plan, result, args.profile)
        _write_outputs(out, figures, result, not args.no_plots)
        _summary(figures, out)
        return 0
    from quad_ros.core.metrics.faults import fault_spans  # noqa: PLC0415
    from quad_ros.run_metrics import read_run  # noqa: PLC0415

    outcome = run(plan, out, processes=args.processes, progress=not args.quiet,
                  transport=args.transport, watchdog_s=args.watchdog)
    if outcome.ended:
        print(f"quad-ros: run ended early: {outcome.ended}", file=sys.stderr)
    vehicle = VehicleParams.from_params(node_parameters(plan.sections, "plant"))
    results = {}
    for ns in plan.namespaces:
        try:  # one pass of the bag, in bounded memory: figures and a thinned series to plot
            results[ns] = read_run(out / "bag", scenario=plan.scenario, seed=plan.seed,
                                   vehicle=vehicle, namespace=ns,
                                   wall_time_s=outcome.wall_time_s,
                                   keep_s=fault_spans(plan.sections))
        except (ValueError, OSError) as error:  # nothing flown before the end
            print(f"quad-ros: no figures for {ns}: {error}", file=sys.stderr)
    result = results.get(plan.namespace)
    mode = "processes" if args.processes else f"in_process ({args.transport})"
    figures = _metrics(result, outcome, {
        "scenario": plan.scenario, "seed": plan.seed,
        "profile": args.profile, "mode": mode, "lockstep": not args.realtime,
        "without": list(plan.without),
        "message_counts": result.extra["message_counts"] if result else outcome.message_counts},
        sections=plan.sections)
    if len(results) > 1:
        figures["vehicles"] = {ns: _metrics(r, outcome, sections=plan.sections)
                               for ns, r in results.items()}
    try:
        _write_outputs(out, figures, result, not args.no_plots)
    except OSError as error:  # a full disk: the bag is closed, metrics.json may not fit
        print(f"quad-ros: could not write the outputs to {out}: {error.strerror or error}",
              file=sys.stderr)
        return 1
    _summary(figures, out)
    from quad_ros.stop import requested  # noqa: PLC0415

    if outcome.interrupted or requested():
        return 128 + int(outcome.signal or requested() or 2)
    return 1 if outcome.ended else 0


def command_metrics(args: argparse.Namespace) -> int:
    """Print the figures of a recorded run (``--out`` folder of ``quad-ros run``) as JSON,
    measured again from its bag in one pass; the folder is left as it is."""
    from quad_ros.core.vehicle.params import VehicleParams  # noqa: PLC0415
    from quad_ros.core.params.getters import get_str  # noqa: PLC0415
    from quad_ros.core.params.files import load_parameter_file, node_parameters  # noqa: PLC0415
    from quad_ros.core.metrics.faults import fault_spans  # noqa: PLC0415
    from quad_ros.run_metrics import read_run  # noqa: PLC0415

    folder = Path(args.run)
    sections = load_parameter_file(folder / "params.yaml")
    shared = node_parameters(sections, "plant")
    try:
        recorded = read_run(folder / "bag", scenario=get_str(shared, "scenario.name"),
                            seed=int(shared.get("run_seed", 0)),
                            vehicle=VehicleParams.from_params(shared),
                            namespace=args.namespace, plot_ticks=2,
                            keep_s=fault_spans(sections))
    except (ValueError, OSError) as error:
        print(f"quad-ros metrics: {error}", file=sys.stderr)
        return 1
    figures = _metrics(recorded, sections=sections)
    for key in ("wall_time_s", "real_time_factor"):  # of the flight, not known here
        del figures[key]
    figures["message_counts"] = recorded.extra["message_counts"]
    print(json.dumps(figures, indent=2))
    return 0


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``quad-ros``."""
    parser = argparse.ArgumentParser(prog="quad-ros", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    run = sub.add_parser("run", help="fly a scenario through the node graph")
    run.add_argument("scenario", help="a scenario of config/scenarios/ (mission_noisy, ...)")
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
    run.add_argument("--without", action="append", default=[], metavar="NODE",
                     help="leave a built-in node out (controller, estimator, gps, imu, gyro, "
                          "reference): your own node on the same topics takes its place; "
                          "may be repeated")
    run.add_argument("--transport", choices=("bus", "rclpy"), default="bus",
                     help="in one process: the local bus (default) or plain rclpy "
                          "through the middleware")
    run.add_argument("--watchdog", type=float, default=30.0, metavar="S",
                     help="end the run when no tick completes for S wall seconds (default 30)")
    run.set_defaults(func=command_run)
    figures = sub.add_parser("metrics", help="measure a recorded run's figures again from its bag")
    figures.add_argument("run", help="the run's folder (with bag/ and params.yaml)")
    figures.add_argument("--namespace", default="/quad", help="the vehicle (default /quad)")
    figures.set_defaults(func=command_metrics)
    for name, helptext, module in (
            ("report", "reproduce the four studies (Q1-Q4) as report.md with figures", "report"),
            ("bench", "measure real-time factors", "bench"),
            ("sweep", "run a scenario over many seeds and parameter values on Dask", "sweep"),
            # What ros2 topic and ros2 bag do, where there is no ros2 command.
            ("topics", "list the graph's topics and types", "graph_tools"),
            ("echo", "print a topic's messages", "graph_tools"),
            ("record", "record topics into a rosbag2 (MCAP) bag", "graph_tools"),
            ("bag", "repair a bag cut short (bag repair DIR, as ros2 bag reindex)", "bag_repair")):
        command = sub.add_parser(name, help=helptext, add_help=False)
        command.set_defaults(func=_lazy(module, name))
    return parser


#: The functions behind the commands whose options live in their own module:
#: (adds the options, runs the command), by command.
_COMMANDS = {"report": ("add_report_arguments", "cli_report"),
             "bench": ("add_bench_arguments", "cli_bench"),
             "sweep": ("add_sweep_arguments", "cli_sweep"),
             "topics": ("add_topics_arguments", "cli_topics"),
             "echo": ("add_echo_arguments", "cli_echo"),
             "record": ("add_record_arguments", "cli_record"),
             "bag": ("add_bag_arguments", "cli_bag")}


def _lazy(module: str, command: str):
    """The command ``command`` of ``quad_ros.<module>``, imported when it runs: its
    options are parsed then, from the rest of the command line."""
    def run(args: argparse.Namespace) -> int:
        import importlib  # noqa: PLC0415

        target = importlib.import_module(f"quad_ros.{module}")
        add, func = (getattr(target, name) for name in _COMMANDS[command])
        parser = add(argparse.ArgumentParser(prog=f"quad-ros {command}"))
        return func(parser.parse_args(args.rest))

    return run


def main(argv: list[str] | None = None) -> int:
    """Entry point; bad input gives one line on stderr and exit code 2, never a
    traceback; Ctrl-C and SIGTERM, at any moment, exit 130 and 143."""
    import signal  # noqa: PLC0415

    from quad_ros import stop  # noqa: PLC0415

    if threading_is_main():
        stop.install()
    try:
        args, rest = build_parser().parse_known_args(argv)
        args.rest = rest
        if rest and args.command in ("run", "metrics"):
            build_parser().parse_args(argv)  # the usual error for an unknown option
        from quad_ros.core.params.getters import ParameterError  # noqa: PLC0415
        from quad_ros.domain import DomainBusy  # noqa: PLC0415
        from quad_ros.run_folder import OutputFolderError  # noqa: PLC0415

        try:
            return args.func(args)
        except (ParameterError, OutputFolderError, DomainBusy, OSError) as error:
            print(f"quad-ros: error: {error}", file=sys.stderr)
            return 2
    except KeyboardInterrupt as error:
        signum = getattr(error, "signum", signal.SIGINT)
        print(f"quad-ros: stopped by {signal.Signals(signum).name}", file=sys.stderr)
        return 128 + signum


def threading_is_main() -> bool:
    """Signal handlers can be set from the main thread only (tests call ``main`` too)."""
    import threading  # noqa: PLC0415

    return threading.current_thread() is threading.main_thread()


if __name__ == "__main__":
    sys.exit(main())
