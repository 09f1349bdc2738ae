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

"""The one executor of the project, and spinning it until something holds."""

from __future__ import annotations

import time
from typing import Any, Callable

import rclpy
from rclpy.executors import SingleThreadedExecutor

try:  # rclpy's events executor, where the installed rclpy has it (Jazzy does, as experimental)
    from rclpy.experimental import EventsExecutor
except ImportError:
    EventsExecutor = None



def make_executor(context: rclpy.context.Context) -> Any:
    """Return the fastest executor rclpy offers for ``context``.

    This is the project's one executor helper, the one with the fallback:
    code that spins nodes should take its executor from here rather than
    build one, so that the choice and its fallback live in one function.

    That is ``rclpy.experimental.EventsExecutor`` (about five times less
    overhead per callback than ``SingleThreadedExecutor``), or
    ``SingleThreadedExecutor`` where rclpy has no events executor. Drive
    either with ``spin_once`` in a loop, as :func:`spin_until` does: the
    events executor's ``spin()`` has been seen to ignore signals.

    Parameters
    ----------
    context : rclpy.context.Context
        An initialised context; the executor serves nodes of this context.

    Returns
    -------
    rclpy executor
        A new executor, with no node added yet.
    """
    if EventsExecutor is None:
        return SingleThreadedExecutor(context=context)
    return EventsExecutor(context=context)


def spin_until(executor: Any, done: Callable[[], bool], deadline: float | None = None) -> None:
    """Spin until ``done()`` is true, the deadline passes or the context shuts down.

    Parameters
    ----------
    executor : rclpy executor
        Spun with ``spin_once`` and a short timeout, so that Ctrl-C and the
        deadline are noticed whatever the executor.
    done : callable
        Checked after every callback.
    deadline : float, optional
        A ``time.monotonic()`` value.
    """
    context = executor.context
    while context.ok() and not done():
        if deadline is None:
            executor.spin_once(timeout_sec=0.1)
        else:
            left = deadline - time.monotonic()
            if left <= 0:
                return
            executor.spin_once(timeout_sec=min(0.1, left))
