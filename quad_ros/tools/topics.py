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

"""List, echo and record topics where there is no ``ros2`` command.

Thin equivalents of ``ros2 topic list -t``, ``ros2 topic echo`` and
``ros2 bag record``, for machines that have rclpy and the messages from PyPI
but no ROS install. ``quad-ros topics``, ``quad-ros echo`` and
``quad-ros record`` call :func:`cli_topics`, :func:`cli_echo` and
:func:`cli_record`.

A tool joins a graph it knows nothing of, so ``topics`` and ``echo`` first
wait for discovery to settle (:func:`wait_until_settled`): until the graph
they see has stopped changing for a moment, bounded by a maximum wait.
:func:`make_executor` is the one executor helper of the project.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Callable, TextIO

import rclpy
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node, NodeNameNonExistentError

from quad_ros.nodes.recorder import Recorder
from quad_ros.ros.discovery import (DISCOVERY_WAIT_S, POLL_S, PUBLISHERS_SETTLE_S, SETTLE_S,
                                    use_discovery_profile)
from quad_ros.ros.executor import make_executor, spin_until
from quad_ros.ros.message_types import import_message_type, message_to_yaml
from quad_ros.ros.qos import echo_qos


def wait_until_settled(look: Callable[[], Any], begun: Callable[[Any], bool],
                       max_wait_s: float, settle_s: float) -> Any:
    """Poll ``look()`` until its answer has stopped changing; return the last answer.

    Discovery has no end to wait for, only a graph that stops changing: this
    returns once ``begun(answer)`` holds and the answer has stayed the same
    for ``settle_s`` seconds, or when ``max_wait_s`` seconds have passed,
    whichever comes first. ``begun`` keeps a graph in which discovery has not
    started yet (only this process's own endpoints, stable as they are) from
    counting as settled.

    Parameters
    ----------
    look : callable
        Returns a comparable view of what is discovered (e.g. a frozenset).
    begun : callable
        Whether that view shows that discovery has found something.
    max_wait_s : float
        Upper bound, in seconds.
    settle_s : float
        Seconds the view must stay the same.
    """
    deadline = time.monotonic() + max_wait_s
    answer = look()
    since = time.monotonic() if begun(answer) else None
    while True:
        now = time.monotonic()
        if now >= deadline or (since is not None and now - since >= settle_s):
            return answer
        time.sleep(min(POLL_S, deadline - now))
        latest = look()
        if latest != answer:
            answer = latest
            since = time.monotonic() if begun(answer) else None


def _own_topics(node: Node) -> set[str]:
    """Topics that ``node`` itself publishes or subscribes (``/parameter_events``, ...)."""
    own: set[str] = set()
    for query in (node.get_publisher_names_and_types_by_node,
                  node.get_subscriber_names_and_types_by_node):
        try:
            own.update(name for name, _ in query(node.get_name(), node.get_namespace()))
        except NodeNameNonExistentError:
            pass
    return own


def list_topics(node: Node, wait_s: float = DISCOVERY_WAIT_S,
                settle_s: float = SETTLE_S) -> list[tuple[str, list[str]]]:
    """List the topics of the graph with their types, like ``ros2 topic list -t``.

    A node that has just joined knows little of the graph, and discovery of
    the others can take over a second. So this looks at the graph until
    discovery has settled: once some other node, or a topic this node does
    not use itself, is known, and the topics, their types and the nodes have
    then stayed the same for ``settle_s`` seconds. In a graph that is already
    known (another node of the same context) that is ``settle_s`` seconds;
    in an empty graph it is ``wait_s``. A process whose participant missed
    the first exchange with this one is found only at its next periodic
    announcement, seconds later: with many processes a longer ``settle_s``
    makes a complete list likelier.

    Parameters
    ----------
    node : rclpy.node.Node
        Any node; it needs no spinning.
    wait_s : float
        The longest wait for discovery to settle, in seconds.
    settle_s : float
        Seconds without a change after which discovery counts as settled.

    Returns
    -------
    list of (str, list of str)
        ``(name, types)`` sorted by name.
    """
    me = (node.get_name(), node.get_namespace())
    own = _own_topics(node)

    def look() -> tuple[frozenset, frozenset]:
        topics = frozenset((name, tuple(types))
                           for name, types in node.get_topic_names_and_types())
        return topics, frozenset(node.get_node_names_and_namespaces())

    def begun(graph: tuple[frozenset, frozenset]) -> bool:
        topics, nodes = graph
        return bool(nodes - {me}) or any(name not in own for name, _ in topics)

    topics, _ = wait_until_settled(look, begun, wait_s, settle_s)
    return sorted((name, list(types)) for name, types in topics)


def wait_for_publishers(node: Node, topic: str, timeout_s: float | None,
                        settle_s: float = PUBLISHERS_SETTLE_S) -> tuple[str, list]:
    """Wait until ``topic`` has a publisher; return its type and the publishers.

    Once one publisher is known, the others may still be being discovered,
    and the QoS to subscribe with depends on all of them: so this returns
    when the publishers have stayed the same for ``settle_s`` seconds (or
    when ``timeout_s`` is up, with those known by then).

    Raises
    ------
    TimeoutError
        If nothing publishes ``topic`` within ``timeout_s`` seconds.
    """
    deadline = None if timeout_s is None else time.monotonic() + timeout_s

    def look() -> list:
        return sorted(node.get_publishers_info_by_topic(topic),
                      key=lambda p: tuple(p.endpoint_gid))

    while True:
        while not node.get_publishers_info_by_topic(topic):
            if deadline is not None and time.monotonic() >= deadline:
                raise TimeoutError(f"no publisher on {topic} after {timeout_s:g} s")
            time.sleep(POLL_S)
        left = DISCOVERY_WAIT_S if deadline is None else max(0.0, deadline - time.monotonic())
        publishers = wait_until_settled(look, bool, left, settle_s)
        if publishers:
            return publishers[0].topic_type, publishers


class _RosContext:
    """The rclpy context of a command: the caller's, or the global one.

    The global context is initialised (with rclpy's Ctrl-C and SIGTERM
    handlers) and shut down again here when nobody else did.
    """

    def __init__(self, context: rclpy.context.Context | None) -> None:
        self.owned = context is None and not rclpy.ok()
        if self.owned:
            use_discovery_profile()
            rclpy.init()
        self.context = context or rclpy.get_default_context()

    def __enter__(self) -> _RosContext:
        return self

    def __exit__(self, *exc_info: Any) -> None:
        if self.owned:
            rclpy.try_shutdown()


def _tool_node(kind: str, context: rclpy.context.Context) -> Node:
    """A hidden node for a command line tool, as the ``ros2`` commands make."""
    return Node(f"_quad_ros_{kind}_{os.getpid()}", context=context,
                start_parameter_services=False, enable_rosout=False)


def topic_list(wait_s: float = DISCOVERY_WAIT_S, settle_s: float = SETTLE_S, *,
               context: rclpy.context.Context | None = None) -> list[tuple[str, list[str]]]:
    """``(name, types)`` of every topic of the graph, like ``ros2 topic list -t``, once
    discovery has settled (:func:`list_topics`), from a node of its own."""
    with _RosContext(context) as ros:
        node = _tool_node("topics", ros.context)
        try:
            return list_topics(node, wait_s, settle_s)
        finally:
            node.destroy_node()


def echo(topic: str, once: bool = False, timeout_s: float | None = None,
         out: TextIO = sys.stdout, *, context: rclpy.context.Context | None = None,
         on_joining: Callable[[], None] | None = None) -> int:
    """Print the messages of a topic as YAML, like ``ros2 topic echo``.

    The type is the one the publishers announce. Once the publishers known
    have stopped changing (see :func:`wait_for_publishers`), the
    subscription takes the QoS ``ros2 topic echo`` would (:func:`echo_qos`):
    keep last 5, reliable or transient local only when every publisher is.
    So a volatile stream prints only messages published after this joined,
    while a transient-local (latched) one also hands over the last messages
    it keeps, up to 5. Each message is followed by a ``---`` line.

    Parameters
    ----------
    topic : str
        Topic name; a relative name is taken from ``/``.
    once : bool
        Stop after the first message.
    timeout_s : float, optional
        Give up after this many seconds (waiting for a publisher included).
    out : file-like
        Where to print.
    context : rclpy.context.Context, optional
        An initialised context; by default the global one (initialised and
        shut down here if needed).
    on_joining : callable, optional
        Called right before the subscription is made: of a volatile stream,
        only what is published after this call can be printed.

    Returns
    -------
    int
        The number of messages printed.

    Raises
    ------
    TimeoutError
        If no publisher of ``topic`` appeared within ``timeout_s``.
    """
    deadline = None if timeout_s is None else time.monotonic() + timeout_s
    printed = 0
    with _RosContext(context) as ros:
        node = _tool_node("echo", ros.context)
        executor = make_executor(ros.context)
        executor.add_node(node)
        try:
            name = node.resolve_topic_name(topic)
            msgtype, publishers = wait_for_publishers(node, name, timeout_s)
            msg_class = import_message_type(msgtype)

            def on_message(msg: Any) -> None:
                nonlocal printed
                if once and printed:
                    return
                out.write(message_to_yaml(msg) + "---\n")
                out.flush()
                printed += 1

            def warn(text: str) -> None:
                print(f"quad-ros echo: {text}", file=sys.stderr)

            qos = echo_qos(publishers, warn)
            if on_joining is not None:
                on_joining()
            node.create_subscription(msg_class, name, on_message, qos)
            spin_until(executor, lambda: once and printed > 0, deadline)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            executor.shutdown(timeout_sec=0)
            node.destroy_node()
    return printed


def record(output: str | Path, topics: Sequence[Any] | None = None,
           duration_s: float | None = None, *, use_sim_time: bool = True,
           context: rclpy.context.Context | None = None) -> dict[str, int]:
    """Record topics into a rosbag2 bag until Ctrl-C or ``duration_s``.

    Nothing waits for discovery first: the recorder subscribes to each topic
    as soon as a publisher of it is discovered, looking at the graph again
    every few tenths of a second, so topics found late are recorded from then on.

    Parameters
    ----------
    output : str or pathlib.Path
        Bag folder to create.
    topics : sequence, optional
        Topic names or ``(name, type)`` pairs; every topic of the graph when
        empty or ``None``.
    duration_s : float, optional
        Stop after this many wall-clock seconds.
    use_sim_time : bool
        Stamp messages with ``/clock`` time (the project's default) rather
        than wall time.
    context : rclpy.context.Context, optional
        An initialised context; by default the global one.

    Returns
    -------
    dict of str to int
        Messages recorded, by topic.
    """
    deadline = None if duration_s is None else time.monotonic() + duration_s
    with _RosContext(context) as ros:
        recorder = Recorder(output, topics, use_sim_time=use_sim_time, context=ros.context)
        executor = make_executor(ros.context)
        executor.add_node(recorder)
        try:
            spin_until(executor, lambda: False, deadline)
        except (KeyboardInterrupt, ExternalShutdownException):
            pass
        finally:
            recorder.close()
            executor.shutdown(timeout_sec=0)
            recorder.destroy_node()
    return recorder.message_counts
