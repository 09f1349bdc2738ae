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

import argparse
import copy
import importlib
import math
import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any, Callable, TextIO

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node, NodeNameNonExistentError
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
import yaml

from quad_ros.dds import use_discovery_profile

#: Seconds between two looks at the graph while waiting for a topic.
POLL_S = 0.05
#: Seconds the graph must stay unchanged before discovery counts as settled.
#: Participants that answer a newcomer at once are found within a few tenths
#: of a second of each other; one that misses that exchange is found only at
#: its next periodic announcement, seconds later (``--settle`` is for graphs
#: of many processes).
SETTLE_S = 1.0
#: Seconds a topic's publishers must stay the same before ``echo`` picks its
#: QoS from them (the endpoints of one process are discovered together).
PUBLISHERS_SETTLE_S = 0.5
#: Default upper bound, in seconds, of the wait for discovery to settle.
DISCOVERY_WAIT_S = 5.0


def import_message_type(name: str) -> type:
    """Import the rclpy message class of a type name.

    Parameters
    ----------
    name : str
        ``pkg/msg/Name`` as the graph reports it, or ``pkg/Name``.

    Returns
    -------
    type
        E.g. ``sensor_msgs.msg.Imu`` for ``"sensor_msgs/msg/Imu"``.

    Raises
    ------
    ImportError
        If the package is not installed or has no such message.
    """
    parts = name.strip("/").split("/")
    if len(parts) == 2:
        parts.insert(1, "msg")
    if len(parts) != 3 or parts[1] != "msg" or not all(parts):
        raise ImportError(f"not a message type name: {name!r}")
    package, _, message = parts
    module = importlib.import_module(f"{package}.msg")
    try:
        return getattr(module, message)
    except AttributeError:
        raise ImportError(f"{package} has no message {message}") from None


def _scalar(value: Any) -> str:
    """Write one field value the way YAML (and ``ros2 topic echo``) does."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        return repr(float(value))
    if isinstance(value, int):
        return str(value)
    text = yaml.safe_dump(value, default_flow_style=True, width=math.inf)
    return text.removesuffix("\n").removesuffix("\n...").strip()


def _is_message(value: Any) -> bool:
    return hasattr(value, "get_fields_and_field_types")


def _message_lines(msg: Any) -> list[str]:
    """Lines of a message at indent 0; nested blocks are indented by two spaces."""
    lines = []
    for field in msg.get_fields_and_field_types():
        value = getattr(msg, field)
        if _is_message(value):
            nested = _message_lines(value)
            if nested:
                lines.append(f"{field}:")
                lines.extend("  " + line for line in nested)
            else:
                lines.append(f"{field}: {{}}")
        elif isinstance(value, str):
            lines.append(f"{field}: {_scalar(value)}")
        elif hasattr(value, "__len__"):
            items = list(value)
            if items and _is_message(items[0]):
                lines.append(f"{field}:")
                for item in items:
                    nested = _message_lines(item) or ["{}"]
                    lines.append("- " + nested[0])
                    lines.extend("  " + line for line in nested[1:])
            else:
                text = ", ".join(_scalar(_plain(item)) for item in items)
                lines.append(f"{field}: [{text}]")
        else:
            lines.append(f"{field}: {_scalar(_plain(value))}")
    return lines


def _plain(value: Any) -> Any:
    """Turn numpy scalars and one-byte ``bytes`` into Python numbers."""
    if isinstance(value, bytes) and len(value) == 1:
        return value[0]
    if hasattr(value, "item") and not isinstance(value, (int, float, str)):
        return value.item()
    return value


def message_to_yaml(msg: Any) -> str:
    """Write a message as YAML text, as ``ros2 topic echo`` prints it.

    Nested messages are blocks, sequences of messages are block lists and
    arrays of numbers are written on one line (``[0.0, 0.0, 1.0]``).

    Parameters
    ----------
    msg : rclpy message
        Any generated message (it has ``get_fields_and_field_types()``).

    Returns
    -------
    str
        The text, ending with a newline.
    """
    lines = _message_lines(msg)
    return "\n".join(lines or ["{}"]) + "\n"


def compatible_qos(publishers: Sequence[Any], depth: int = 10) -> QoSProfile:
    """Return a subscription QoS that every given publisher can serve.

    Reliable unless a publisher is best effort; transient local (so latched
    messages such as the planned ``path`` are delivered) only when every
    publisher offers it, as a transient-local reader cannot match a volatile
    writer.

    Parameters
    ----------
    publishers : sequence of rclpy.topic_endpoint_info.TopicEndpointInfo
        From ``Node.get_publishers_info_by_topic``.
    depth : int
        Keep-last history depth of the subscription.
    """
    offered = [p.qos_profile for p in publishers]
    reliable = all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered)
    latched = bool(offered) and all(
        q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered)
    return QoSProfile(
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


def echo_qos(publishers: Sequence[Any],
             warn: Callable[[str], None] | None = None) -> QoSProfile:
    """Return the QoS ``ros2 topic echo`` subscribes with when given no QoS option.

    This mirrors ``EchoVerb.choose_qos`` of ``ros2topic/verb/echo.py`` in
    ros2cli (Jazzy): start from the ``sensor_data`` preset (best effort,
    volatile, keep last 5); ask for reliable when every publisher is
    reliable, and for transient local when every publisher is transient
    local. With no publisher the preset is returned unchanged. Unlike
    :func:`compatible_qos` it stays best effort with no publisher, and keeps
    only 5 messages.

    Parameters
    ----------
    publishers : sequence of rclpy.topic_endpoint_info.TopicEndpointInfo
        From ``Node.get_publishers_info_by_topic``.
    warn : callable, optional
        Called with a line of text when only some publishers offer reliable
        or transient local, as ``ros2 topic echo`` then says.

    Returns
    -------
    rclpy.qos.QoSProfile
        A new profile (the preset itself is left as it is).
    """
    profile = copy.copy(qos_profile_sensor_data)
    if not publishers:
        return profile
    offered = [p.qos_profile for p in publishers]
    for policy, wanted, fallback in (
            ("reliability", ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT),
            ("durability", DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE)):
        offering = sum(getattr(q, policy) == wanted for q in offered)
        setattr(profile, policy, wanted if offering == len(offered) else fallback)
        if 0 < offering < len(offered) and warn is not None:
            warn(f"some, but not all, publishers offer {policy} {wanted.name}: "
                 f"subscribing with {fallback.name}, which connects to all of them")
    return profile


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
    try:
        from rclpy.experimental import EventsExecutor
    except ImportError:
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
    from quad_ros.nodes.recorder import Recorder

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


def _namespace(argv: Sequence[str] | argparse.Namespace | None,
               parser: argparse.ArgumentParser) -> argparse.Namespace:
    if isinstance(argv, argparse.Namespace):
        return argv
    return parser.parse_args(argv)


def add_topics_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the options of ``quad-ros topics`` to ``parser``."""
    parser.add_argument("--wait", type=float, default=DISCOVERY_WAIT_S, metavar="S",
                        help="wait at most S seconds for discovery to settle "
                             f"(default: {DISCOVERY_WAIT_S:g}); done as soon as the "
                             "graph has not changed for --settle seconds")
    parser.add_argument("--settle", type=float, default=SETTLE_S, metavar="S",
                        help="seconds without a change after which discovery counts as "
                             f"settled (default: {SETTLE_S:g}; more for graphs of many "
                             "processes)")
    return parser


def add_echo_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the arguments of ``quad-ros echo`` to ``parser``."""
    parser.add_argument("topic", help="topic name, e.g. /quad/imu/data")
    parser.add_argument("--once", action="store_true", help="print one message and exit")
    parser.add_argument("--timeout", type=float, default=None, metavar="S",
                        help="give up after S seconds")
    return parser


def add_record_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Add the arguments of ``quad-ros record`` to ``parser``."""
    parser.add_argument("topics", nargs="*", help="topics to record (default: all)")
    parser.add_argument("-o", "--output", default=None,
                        help="bag folder (default: rosbag2_<date>-<time>)")
    parser.add_argument("--duration", type=float, default=None, metavar="S",
                        help="stop after S wall-clock seconds (default: at Ctrl-C)")
    parser.add_argument("--wall-clock", action="store_true",
                        help="stamp messages with wall time instead of /clock")
    return parser


def cli_topics(argv: Sequence[str] | argparse.Namespace | None = None) -> int:
    """``quad-ros topics [--wait S] [--settle S]``: print ``name [type]`` for every topic.

    The list is taken once discovery has settled (see :func:`list_topics`):
    after ``--settle`` seconds without a change, at most ``--wait`` seconds.

    Parameters
    ----------
    argv : list of str or argparse.Namespace, optional
        The command's arguments (``sys.argv[1:]`` style), or a namespace
        already parsed with :func:`add_topics_arguments`.

    Returns
    -------
    int
        Exit code.
    """
    args = _namespace(argv, add_topics_arguments(argparse.ArgumentParser(
        prog="quad-ros topics", description="List topics and types, like ros2 topic list -t.")))
    with _RosContext(None) as ros:
        node = _tool_node("topics", ros.context)
        try:
            for name, types in list_topics(node, args.wait, args.settle):
                print(f"{name} [{', '.join(types)}]")
        except KeyboardInterrupt:
            return 130
        finally:
            node.destroy_node()
    return 0


def cli_echo(argv: Sequence[str] | argparse.Namespace | None = None) -> int:
    """``quad-ros echo TOPIC [--once] [--timeout S]``: print a topic's messages.

    Parameters
    ----------
    argv : list of str or argparse.Namespace, optional
        The command's arguments, or a namespace parsed with
        :func:`add_echo_arguments`.

    Returns
    -------
    int
        0, or 1 with a one-line error when nothing publishes the topic in time
        or its type cannot be imported.
    """
    args = _namespace(argv, add_echo_arguments(argparse.ArgumentParser(
        prog="quad-ros echo", description="Print a topic's messages, like ros2 topic echo.")))
    try:
        printed = echo(args.topic, once=args.once, timeout_s=args.timeout)
    except (TimeoutError, ImportError) as error:
        print(f"quad-ros echo: error: {error}", file=sys.stderr)
        return 1
    return 0 if printed or not args.once else 1


def cli_record(argv: Sequence[str] | argparse.Namespace | None = None) -> int:
    """``quad-ros record [TOPIC ...] [-o DIR] [--duration S]``: record a bag.

    Parameters
    ----------
    argv : list of str or argparse.Namespace, optional
        The command's arguments, or a namespace parsed with
        :func:`add_record_arguments`.

    Returns
    -------
    int
        0, or 1 with a one-line error if the bag folder exists already.
    """
    args = _namespace(argv, add_record_arguments(argparse.ArgumentParser(
        prog="quad-ros record", description="Record topics to a bag, like ros2 bag record.")))
    output = Path(args.output or time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S"))
    if output.exists():
        print(f"quad-ros record: error: {output} exists already", file=sys.stderr)
        return 1
    counts = record(output, args.topics, args.duration, use_sim_time=not args.wall_clock)
    print(f"wrote {output}: {sum(counts.values())} messages on {len(counts)} topics")
    return 0
