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

"""Ctrl-C and SIGTERM in the ``quad-ros`` process, raised where it is safe.

Outside a run a signal raises :class:`Stopped` at once, wherever the program
is, so every ``finally`` runs. While the graph runs, rclpy callbacks run in
this process too, and an exception raised inside one is logged by the
executor as a fatal callback error: so there the signal is only noted
(:func:`deferred`), and the run's loops raise it between two spins
(:func:`check`). Standard library only: every command imports this.
"""

from __future__ import annotations

import contextlib
import signal
from typing import Any, Iterator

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
