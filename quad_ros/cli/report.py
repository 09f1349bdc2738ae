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

"""``quad-ros report``: the four studies of the source reproduced as ``report.md``."""

from __future__ import annotations

import argparse
from pathlib import Path

from quad_ros.cli.arguments import check_local_workers, dashboard_address, worker_count
from quad_ros.core.params.getters import ParameterError


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``report`` to the sub-commands of ``quad-ros``."""
    parser = commands.add_parser(
        "report", help="reproduce the four studies (Q1-Q4) as report.md with figures")
    parser.add_argument("--out", default="report",
                        help="output folder for report.md and figures/ (default: report)")
    parser.add_argument("--seed", type=int, default=0, help="run seed of every flight (default 0)")
    parser.add_argument("--quick", action="store_true",
                        help="shorten every run to a few seconds and skip the seed-profile table")
    parser.add_argument("--workers", type=worker_count, default=None,
                        help="worker processes of the many-run sweeps, at most one per core "
                             "(default: one per core)")
    parser.add_argument("--dashboard", type=dashboard_address, default=None, metavar="ADDR",
                        help="serve the sweeps' Dask dashboard at ADDR (127.0.0.1:8787; "
                             ":8787 on every interface; default: none)")
    parser.set_defaults(func=command_report)


def command_report(args: argparse.Namespace) -> int:
    """``quad-ros report``: write the report; print where."""
    if args.seed < 0:
        raise ParameterError(f"--seed must be >= 0, got {args.seed}")
    check_local_workers(args.workers)
    from quad_ros.report.command import write_report  # noqa: PLC0415 (the graph's imports)
    from quad_ros.sweep.execute import local_dashboard  # noqa: PLC0415 (Dask's)

    with local_dashboard(args.dashboard):
        path = write_report(Path(args.out), seed=args.seed, quick=args.quick,
                            workers=args.workers)
    print(f"wrote {path}")
    return 0
