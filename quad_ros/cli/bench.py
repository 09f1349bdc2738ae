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

"""``quad-ros bench``: real-time factors of the core loop and the graph, as ratios."""

from __future__ import annotations

import argparse
import json
from pathlib import Path


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``bench`` to the sub-commands of ``quad-ros``."""
    parser = commands.add_parser("bench", help="measure real-time factors")
    parser.add_argument("--json", help="also write the figures to this JSON file")
    parser.add_argument("--runs", type=int, default=3, help="runs per figure (median)")
    parser.add_argument("--duration", type=float, default=20.0, help="sim seconds per run")
    parser.add_argument("--quick", action="store_true",
                        help="core and in-process only (no processes, no sweeps)")
    parser.add_argument("--profile", action="store_true",
                        help="also time every bus callback of one in-process run")
    parser.set_defaults(func=command_bench)


def command_bench(args: argparse.Namespace) -> int:
    """``quad-ros bench [--json FILE] [--runs N] [--duration S]``."""
    from quad_ros.tools.bench import format_table, run_bench  # noqa: PLC0415 (the graph's imports)

    report = run_bench(runs=args.runs, duration_s=args.duration, quick=args.quick,
                       profile=args.profile)
    print(format_table(report))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0
