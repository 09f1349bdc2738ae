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

"""Argument types the commands share, each refusing a bad value as argparse does.

argparse calls a type with the option's text; an
:class:`argparse.ArgumentTypeError` becomes one line, ``quad-ros CMD: error:
argument --OPTION: WHY``, and exit code 2, before the command runs (so before
it writes anything). Standard library only (and the parameter error, itself
light): ``--help`` stays instant.
"""

from __future__ import annotations

import argparse
import math
import os
import re

from quad_ros.core.params.getters import ParameterError

#: The schemes of a Dask scheduler address (the transports of ``distributed.comm``).
SCHEDULER_SCHEMES = ("tcp", "tls", "ws", "wss", "inproc", "ucx")

#: A host name (RFC 1123 labels), an IPv4 address, or an IPv6 one in brackets.
_HOST = r"(?:\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?" \
        r"(?:\.[A-Za-z0-9](?:[A-Za-z0-9-]{0,61}[A-Za-z0-9])?)*)"
_HOST_PORT = re.compile(rf"({_HOST})?:(\d{{1,5}})")


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose errors are one line on stderr (no usage block), exit 2."""

    def error(self, message: str) -> None:  # noqa: D102 (argparse's)
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def positive_seconds(text: str) -> float:
    """A finite number of seconds greater than zero (``--watchdog 30``)."""
    try:
        seconds = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds, got {text!r}") from None
    if not (math.isfinite(seconds) and seconds > 0.0):
        raise argparse.ArgumentTypeError(
            f"must be a finite number of seconds > 0, got {text!r}")
    return seconds


def available_cores() -> int:
    """The cores this process may run on (its CPU affinity, else the machine's count)."""
    try:
        return len(os.sched_getaffinity(0)) or 1
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def worker_count(text: str) -> int:
    """A number of worker processes, at least 1 (the upper bound, the machine's
    cores or a scheduler's workers, is checked by the command: it depends on
    ``--scheduler``)."""
    try:
        count = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number, got {text!r}") from None
    if count < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {count}")
    return count


def check_local_workers(workers: int | None) -> None:
    """Refuse more local workers than this machine's cores: each is a process
    running a simulation flat out, so more only share the cores (and memory)."""
    cores = available_cores()
    if workers is not None and workers > cores:
        raise ParameterError(
            f"--workers {workers}: this machine gives at most {cores} cores to this "
            f"process, so at most {cores} workers (use --scheduler for a bigger cluster)")


def _port(text: str, what: str, lowest: int) -> int:
    port = int(text)
    if not lowest <= port <= 65535:
        raise argparse.ArgumentTypeError(f"{what}: port {port} is not in {lowest}-65535")
    return port


def scheduler_address(text: str) -> str:
    """A Dask scheduler address: ``tcp://host:port`` (also ``tls://``, ``ucx://``),
    ``host:port`` (tcp, as Dask reads it), or an ``inproc://`` address."""
    scheme, sep, rest = text.partition("://")
    if not sep:
        scheme, rest = "tcp", text
    if scheme not in SCHEDULER_SCHEMES:
        raise argparse.ArgumentTypeError(
            f"{text!r}: the scheme must be one of {', '.join(s + '://' for s in SCHEDULER_SCHEMES)}"
            f" (e.g. tcp://host:8786)")
    if scheme == "inproc":  # inproc://host/pid/n: only within one process
        if not re.fullmatch(r"[^\s/]+(?:/\d+)+", rest):
            raise argparse.ArgumentTypeError(f"{text!r}: expected inproc://host/pid/n")
        return text
    match = _HOST_PORT.fullmatch(rest)
    if not match or not match.group(1):
        raise argparse.ArgumentTypeError(f"{text!r}: expected {scheme}://host:port "
                                         f"(e.g. {scheme}://127.0.0.1:8786)")
    _port(match.group(2), repr(text), 1)
    return text


def dashboard_address(text: str) -> str:
    """Where the local cluster's dashboard listens: ``HOST:PORT`` (``127.0.0.1:8787``),
    or ``:PORT`` for every interface; port 0 picks a free one."""
    match = _HOST_PORT.fullmatch(text)
    if not match:
        raise argparse.ArgumentTypeError(
            f"{text!r}: expected HOST:PORT (127.0.0.1:8787), or :PORT for every interface")
    _port(match.group(2), repr(text), 0)
    return text
