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

One module per command (:mod:`.run`, :mod:`.sweep`, :mod:`.report`,
:mod:`.bench`, :mod:`.tools`, :mod:`.bag`) adds its options and runs it. They
import the standard library and the light modules that name their choices
only; what a command runs is imported when it runs, so ``quad-ros --help`` and
every ``quad-ros COMMAND --help`` are instant.
"""

from __future__ import annotations

import argparse
import signal
import sys
import threading

from quad_ros import signals
from quad_ros.cli import bag, bench, report, run, sweep, tools
from quad_ros.cli.arguments import OneLineParser
from quad_ros.core.params.getters import ParameterError
from quad_ros.ros.domain import DomainBusy
from quad_ros.run.folder import OutputFolderError

#: The command modules, in the order ``--help`` lists their commands.
COMMANDS = (run, report, bench, sweep, tools, bag)


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``quad-ros``."""
    # Sub-command parsers are of the same class: every usage error is one line.
    parser = OneLineParser(prog="quad-ros", description=__doc__.splitlines()[0])
    commands = parser.add_subparsers(dest="command", required=True)
    for module in COMMANDS:
        module.register(commands)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point; bad input gives one line on stderr and exit code 2, never a
    traceback; Ctrl-C and SIGTERM, at any moment, exit 130 and 143."""
    if threading.current_thread() is threading.main_thread():  # tests call main too
        signals.install()
    try:
        try:
            args = build_parser().parse_args(argv)
        except SystemExit as done:  # --help (0) or a refused argument (2): returned
            return done.code if isinstance(done.code, int) else 2
        try:
            return args.func(args)
        except (ParameterError, OutputFolderError, DomainBusy, OSError) as error:
            print(f"quad-ros: error: {error}", file=sys.stderr)
            return 2
    except KeyboardInterrupt as error:
        signum = getattr(error, "signum", signal.SIGINT)
        print(f"quad-ros: stopped by {signal.Signals(signum).name}", file=sys.stderr)
        return 128 + signum
