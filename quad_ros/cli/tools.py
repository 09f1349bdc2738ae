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

"""``quad-ros topics``, ``echo`` and ``record``: ``ros2 topic`` and ``ros2 bag`` without ``ros2``.

Thin equivalents of ``ros2 topic list -t``, ``ros2 topic echo`` and ``ros2 bag
record`` (:mod:`quad_ros.tools.topics`), for machines that have rclpy and the
messages from PyPI but no ROS install. And what ``quad-ros metrics RUN`` runs
(:func:`command_metrics`, the command registered with ``run``): a recorded
run's figures measured again from its bag, whatever the bag holds.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from quad_ros.ros.discovery import DISCOVERY_WAIT_S, SETTLE_S


def register(commands: argparse._SubParsersAction) -> None:
    """Add ``topics``, ``echo`` and ``record`` to the sub-commands of ``quad-ros``."""
    topics = commands.add_parser("topics", help="list the graph's topics and types",
                                 description="List topics and types, like ros2 topic list -t.")
    topics.add_argument("--wait", type=float, default=DISCOVERY_WAIT_S, metavar="S",
                        help="wait at most S seconds for discovery to settle "
                             f"(default: {DISCOVERY_WAIT_S:g}); done as soon as the "
                             "graph has not changed for --settle seconds")
    topics.add_argument("--settle", type=float, default=SETTLE_S, metavar="S",
                        help="seconds without a change after which discovery counts as "
                             f"settled (default: {SETTLE_S:g}; more for graphs of many "
                             "processes)")
    topics.set_defaults(func=command_topics)
    echo = commands.add_parser("echo", help="print a topic's messages",
                               description="Print a topic's messages, like ros2 topic echo.")
    echo.add_argument("topic", help="topic name, e.g. /quad/imu/data")
    echo.add_argument("--once", action="store_true", help="print one message and exit")
    echo.add_argument("--timeout", type=float, default=None, metavar="S",
                      help="give up after S seconds")
    echo.set_defaults(func=command_echo)
    record = commands.add_parser("record", help="record topics into a rosbag2 (MCAP) bag",
                                 description="Record topics to a bag, like ros2 bag record.")
    record.add_argument("topics", nargs="*", help="topics to record (default: all)")
    record.add_argument("-o", "--output", default=None,
                        help="bag folder (default: rosbag2_<date>-<time>)")
    record.add_argument("--duration", type=float, default=None, metavar="S",
                        help="stop after S wall-clock seconds (default: at Ctrl-C)")
    record.add_argument("--wall-clock", action="store_true",
                        help="stamp messages with wall time instead of /clock")
    record.set_defaults(func=command_record)


def command_topics(args: argparse.Namespace) -> int:
    """Print ``name [type]`` for every topic, once discovery has settled: after
    ``--settle`` seconds without a change, at most ``--wait`` seconds."""
    from quad_ros.tools.topics import topic_list  # noqa: PLC0415 (rclpy: --help does not wait)

    try:
        for name, types in topic_list(args.wait, args.settle):
            print(f"{name} [{', '.join(types)}]")
    except KeyboardInterrupt:
        return 130
    return 0


def command_echo(args: argparse.Namespace) -> int:
    """Print a topic's messages: 0, or 1 with a one-line error when nothing publishes
    the topic in time or its type cannot be imported."""
    from quad_ros.tools.topics import echo  # noqa: PLC0415 (as command_topics)

    try:
        printed = echo(args.topic, once=args.once, timeout_s=args.timeout)
    except (TimeoutError, ImportError) as error:
        print(f"quad-ros echo: error: {error}", file=sys.stderr)
        return 1
    return 0 if printed or not args.once else 1


def command_record(args: argparse.Namespace) -> int:
    """Record a bag: 0, or 1 with a one-line error if the bag folder exists already."""
    from quad_ros.tools.topics import record  # noqa: PLC0415 (as command_topics)

    output = Path(args.output or time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    if output.exists():
        print(f"quad-ros record: error: {output} exists already", file=sys.stderr)
        return 1
    counts = record(output, args.topics, args.duration, use_sim_time=not args.wall_clock)
    print(f"wrote {output}: {sum(counts.values())} messages on {len(counts)} topics")
    return 0


def command_metrics(args: argparse.Namespace) -> int:
    """Print the figures of a recorded run (``--out`` folder of ``quad-ros run``) as the
    JSON of its ``metrics.json``, measured again from its bag in one pass; the folder is
    left as it is. 0; 2 with one line when the bag cannot be read (no bag, an empty
    file, not MCAP, cut short: with the command that repairs it, damaged bytes) or
    holds no flight of ``--namespace``."""
    # numpy, rosbags and the type store take a second to import: --help does not wait.
    from quad_ros.core.metrics.faults import fault_spans  # noqa: PLC0415
    from quad_ros.core.params.files import load_parameter_file, node_parameters  # noqa: PLC0415
    from quad_ros.core.params.getters import get_str  # noqa: PLC0415
    from quad_ros.core.vehicle.params import VehicleParams  # noqa: PLC0415
    from quad_ros.run.metrics_file import metrics_text  # noqa: PLC0415
    from quad_ros.run.outputs import run_figures  # noqa: PLC0415
    from quad_ros.run.recorded import read_run  # noqa: PLC0415
    from quad_ros.run.recorded_checks import TickGrid  # noqa: PLC0415

    folder = Path(args.run)
    sections = load_parameter_file(folder / "params.yaml")
    shared = node_parameters(sections, "plant")
    try:
        recorded = read_run(folder / "bag", scenario=get_str(shared, "scenario.name"),
                            seed=int(shared.get("run_seed", 0)),
                            vehicle=VehicleParams.from_params(shared),
                            namespace=args.namespace, plot_ticks=2,
                            keep_s=fault_spans(sections), grid=TickGrid.from_sections(sections))
    except ValueError as error:  # BagUnreadable is one; a bag with no flight of the namespace
        print(f"quad-ros metrics: error: {error}", file=sys.stderr)
        return 2
    figures = run_figures(recorded, sections=sections)
    for key in ("wall_time_s", "real_time_factor"):  # of the flight, not known here
        figures.pop(key, None)
    figures["message_counts"] = recorded.extra["message_counts"]
    sys.stdout.write(metrics_text(figures))
    return 0
