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

"""``quad-ros bag repair``: a bag cut short made readable, as ``ros2 bag reindex`` does."""

from __future__ import annotations

import argparse
import sys

from quad_ros.bag import BROKEN_SUFFIX


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``bag`` (with its action ``repair``) to the sub-commands of ``quad-ros``."""
    parser = commands.add_parser(
        "bag", help="repair a bag cut short (bag repair DIR, as ros2 bag reindex)")
    sub = parser.add_subparsers(dest="action", required=True)
    repair = sub.add_parser(
        "repair", help="rebuild a readable bag (MCAP summary, metadata.yaml) from a bag "
                       "cut short, as ros2 bag reindex does")
    repair.add_argument("folder", help="the bag folder (the bag/ of a run)")
    repair.add_argument("--in-place", action="store_true",
                        help="cut and close the file itself instead of writing a repaired "
                             f"copy and keeping the original as NAME.mcap{BROKEN_SUFFIX} "
                             "(for a disk without room for a copy)")
    repair.set_defaults(func=command_repair)


def command_repair(args: argparse.Namespace) -> int:
    """``quad-ros bag repair DIR [--in-place]``: 0 when repaired; 1 when the bag is
    complete already or the repaired bag cannot be written; 2 when the folder holds
    no MCAP bag."""
    # The MCAP reader and rosbags' type store: --help does not wait for them.
    from quad_ros.bag.repair import NotABag, NothingToRepair, repair_bag  # noqa: PLC0415

    try:
        report = repair_bag(args.folder, in_place=args.in_place)
    except NotABag as error:
        print(f"quad-ros bag repair: error: {error}", file=sys.stderr)
        return 2
    except NothingToRepair as error:
        print(f"quad-ros bag repair: {error}", file=sys.stderr)
        return 1
    except OSError as error:
        print(f"quad-ros bag repair: error: cannot write the repaired bag: "
              f"{error.strerror or error}" + (
                  "; free some space, or repair with --in-place (no copy)"
                  if not args.in_place else ""), file=sys.stderr)
        return 1
    print(report.line())
    if report.messages:
        print(f"  t = {report.start_ns * 1e-9:.3f} … {report.end_ns * 1e-9:.3f} s; "
              + ", ".join(f"{topic} {count}" for topic, count in report.counts.items()))
    if report.problem:
        print(f"  stopped at {report.problem}")
    if report.kept is not None:
        print(f"  wrote {report.file} and metadata.yaml; the original is {report.kept.name}")
    else:
        print(f"  closed {report.file} in place and wrote metadata.yaml")
    return 0
