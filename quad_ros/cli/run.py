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

"""``quad-ros run`` and ``quad-ros metrics``: fly a scenario, or measure a recorded run again.

``quad-ros run SCENARIO`` starts every node of the scenario (one process, or
one per node with ``--processes``), runs it to the end in lockstep sim time
(or paced to the wall clock with ``--realtime``) and writes the bag,
``metrics.json``, ``params.yaml`` and ``plots/`` to the output folder.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from quad_ros import signals
from quad_ros.cli.arguments import positive_seconds
from quad_ros.cli.tools import command_metrics  # what quad-ros metrics runs
from quad_ros.ros import registry
from quad_ros.run import TRANSPORTS, WATCHDOG_S


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``run`` and ``metrics`` to the sub-commands of ``quad-ros``."""
    run = commands.add_parser("run", help="fly a scenario through the node graph")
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
                     help=f"leave a built-in node out ({', '.join(registry.REPLACEABLE_ROLES)}): "
                          "your own node on the same topics takes its place; may be repeated")
    run.add_argument("--transport", choices=TRANSPORTS, default=TRANSPORTS[0],
                     help="in one process: the local bus (default) or plain rclpy "
                          "through the middleware")
    run.add_argument("--watchdog", type=positive_seconds, default=WATCHDOG_S, metavar="S",
                     help="end the run when no tick completes for S wall seconds "
                          f"(default {WATCHDOG_S:g})")
    run.set_defaults(func=command_run)
    metrics = commands.add_parser("metrics",
                                  help="measure a recorded run's figures again from its bag")
    metrics.add_argument("run", help="the run's folder (with bag/ and params.yaml)")
    metrics.add_argument("--namespace", default="/quad", help="the vehicle (default /quad)")
    metrics.set_defaults(func=command_metrics)


def _default_out(scenario: str) -> Path:
    return Path("runs") / f"{time.strftime('%Y%m%d-%H%M%S')}-{scenario}"


def command_run(args: argparse.Namespace) -> int:
    """Fly one scenario through the node graph (or the core loop with ``--core``)."""
    # rclpy, numpy and the rest take a second or more to import: --help does not wait.
    from quad_ros.core.closed_loop import simulate  # noqa: PLC0415
    from quad_ros.run import outputs  # noqa: PLC0415
    from quad_ros.run.folder import prepare_output_folder  # noqa: PLC0415
    from quad_ros.run.graph import run  # noqa: PLC0415
    from quad_ros.run.plan import plan_run, write_parameter_file  # noqa: PLC0415

    plan = plan_run(args.scenario, seed=args.seed, profile=args.profile,
                    duration_s=args.duration, realtime=args.realtime, vehicles=args.vehicles,
                    without=tuple(args.without))
    out = Path(args.out) if args.out else _default_out(args.scenario)
    if args.core:
        prepare_output_folder(out)
        write_parameter_file(plan, out / "params.yaml")
        result = simulate(plan.sections, seed=plan.seed, duration_s=plan.duration_s)
        figures = outputs.core_figures(plan, result, args.profile)
        outputs.write_outputs(out, figures, result, not args.no_plots)
        outputs.print_summary(figures, out)
        return 0
    # From the run to metrics.json a signal is noted, not raised: whenever it comes,
    # the run leaves its figures, then ends with the signal's exit code.
    with signals.deferred():
        outcome = run(plan, out, processes=args.processes, progress=not args.quiet,
                      transport=args.transport, watchdog_s=args.watchdog)
        if outcome.ended:
            print(f"quad-ros: run ended early: {outcome.ended}", file=sys.stderr)
        flights = outputs.read_flights(plan, out, wall_time_s=outcome.wall_time_s)
        mode = "processes" if args.processes else f"in_process ({args.transport})"
        figures = outputs.graph_figures(plan, outcome, flights, {
            "profile": args.profile, "mode": mode, "lockstep": not args.realtime,
            "without": list(plan.without)})
        try:
            outputs.write_outputs(out, figures, flights.get(plan.namespace), False)
        except OSError as error:  # a full disk: the bag is closed, metrics.json may not fit
            print(f"quad-ros: could not write the outputs to {out}: "
                  f"{error.strerror or error}", file=sys.stderr)
            return exit_code(outcome, failed=True)
    if signals.requested() is None and not args.no_plots:
        outputs.write_plots_of(out, flights.get(plan.namespace))  # a signal now stops them
    outputs.print_summary(figures, out)
    return exit_code(outcome)


def exit_code(outcome, failed: bool = False) -> int:
    """A run's exit code: 128 + the signal that came (130, 143), else 1 when it
    did not complete (or its outputs could not be written), else 0."""
    signum = outcome.signal or signals.requested()
    if signum:
        return 128 + int(signum)
    return 1 if failed or outcome.ended else 0

