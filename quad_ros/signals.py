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

"""Ctrl-C and SIGTERM, raised where it is safe; child processes that die with their parent.

Outside a run a signal raises :class:`Stopped` at once, wherever the program
is, so every ``finally`` runs. While a graph runs, rclpy callbacks run in the
process too, and an exception raised inside one is logged by the executor as
a fatal callback error: so there the signal is only noted (:func:`deferred`),
and the loops that spin raise it between two spins (:func:`check`) or end
when it came (:func:`requested`). The ``quad-ros`` command, a node's
executable and a sweep's child run all handle signals this way.

:func:`die_with` is what a child process of a run (a node, a sweep's graph
run) does before it starts: it ends when its parent dies. Standard library
only: every command imports this.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import signal
from typing import Any, Callable, Iterator

_pending: list[int] = []
_deferring = [0]


class Stopped(KeyboardInterrupt):
    """SIGINT or SIGTERM came; ``signum`` says which."""

    def __init__(self, signum: int) -> None:
        super().__init__(f"signal {signum}")
        self.signum = signum


def handler(signum: int, _frame: Any) -> None:
    """The process's SIGINT and SIGTERM handler."""
    if _deferring[0]:
        _pending.append(signum)
    else:
        raise Stopped(signum)


def install() -> None:
    """Make :func:`handler` the handler of SIGINT and SIGTERM (main thread only),
    with no signal pending from before."""
    _pending.clear()
    signal.signal(signal.SIGINT, handler)
    signal.signal(signal.SIGTERM, handler)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Within this block a signal is noted, not raised: :func:`check` raises it."""
    _deferring[0] += 1
    try:
        yield
    finally:
        _deferring[0] -= 1


def check() -> None:
    """Raise :class:`Stopped` if a signal came while deferred."""
    if _pending:
        raise Stopped(_pending[0])


def requested() -> int | None:
    """The first signal that came while deferred, or ``None``."""
    return _pending[0] if _pending else None


def die_with(parent_pid: int) -> Callable[[], None]:
    """What a child process does before it runs (``preexec_fn``): SIGTERM when its
    parent dies, whatever kills it (``PR_SET_PDEATHSIG``); its own session, so a
    Ctrl-C in the terminal reaches the parent alone, which stops its children in
    order."""
    def before_exec() -> None:
        os.setsid()
        try:
            ctypes.CDLL("libc.so.6", use_errno=True).prctl(1, signal.SIGTERM)  # PDEATHSIG
        except OSError:
            pass
        if os.getppid() != parent_pid:  # the parent died before the line above
            os._exit(128 + signal.SIGTERM)

    return before_exec
