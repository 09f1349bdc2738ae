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
"""Whose message a subscription got: one of the graph's own publishers', or an outsider's.

Why. In lockstep a node acts on the message of the tick it waits for, and the
first one of a stamp is the one kept: a message from outside the graph
stamped like the graph's own would be acted on in its place (a command for
the tick the estimator predicts with, a setpoint for the controller), and one
for another tick moves a node off the graph's ticks. The tick window of
:mod:`quad_ros.nodes.lockstep` bounds the second; this module is for the
first: a node takes its inputs from the graph's own publishers only, and the
recorder writes only theirs into the run's bag.

The middleware does not say who sent a message. The message info a callback
gets in Jazzy holds the source and reception timestamps and the writer's
publication sequence number (1, 2, 3, ... per writer: two writers on one
topic each count from 1), no publisher GID; the graph query
``get_publishers_info_by_topic`` names every publisher of a topic (node,
namespace, GID), but does not say which one sent a given message. So the
graph's own messages are told by the way they come, and by the sequence they
continue.

* One process, a local bus (:mod:`quad_ros.ros.bus`, the default bringup):
  the messages of the graph's publishers in this process come through the
  bus. A message the middleware brings that is not an echo of one sent from
  here (:meth:`~quad_ros.ros.bus.LocalBus.is_echo`) came from another process,
  so it is foreign, on every topic a node of this process publishes. A topic
  that no node here publishes (its role left out, ``--without``, and a user's
  node publishing it) comes through the middleware: the rule below.
* Through the middleware (one process per node, ``--processes``; nodes started
  with ``ros2 run``; the user's node in place of a built-in one): each topic of
  the graph has one publishing node (docs/interface.md), the node of its role
  or the user's in its place, which lockstep waits for. While the topic has
  that one publisher (:data:`OWN_WRITERS`), everything on it is the graph's.
  Once it has more (the subscription's matched count, looked at with each
  message and announced by the matched event), the topic is contested, and
  only a message whose sequence number continues the last one taken, at most
  :data:`SEQUENCE_WINDOW` ahead (room for messages lost on the way), is
  taken: a writer that joined later counts from 1, far behind the graph's,
  which has published at every tick since the start.

A foreign writer's sequence is followed too, once seen, with the stamp of its
last message: a message that may continue either sequence goes to the one whose
last stamp is nearest to its own (a writer's stamps move on tick by tick), so
a flood counting up from 1 passes the graph's number without being taken for
it, and the graph's count never runs into a foreign one.

Limits. On a contested topic, a foreign writer whose sequence number falls
just after the graph writer's before its own sequence is seen is taken, and so
is one where the two counts meet whose stamp is as near the graph's last as its
own writer's (stamped later than the tick due and come before the graph's input
of that tick, it makes the node go on without that input,
:mod:`quad_ros.nodes.lockstep`); so is a writer
that joined, published and left between two turns of the executor, before
its matched event was served. A publisher already there before the graph's
first message (a second writer from the start) makes the topic contested from
its first message on, and that first message sets the sequence followed. A
node's own writer that restarts (sequence from 1) while an outsider publishes
on its topic is refused until the outsider leaves. Messages are checked by
who sent them, not by what they hold: that is the nodes' input checks.
"""

from __future__ import annotations

import inspect
from typing import Any, Callable

from quad_ros.ros.codecs import header_stamp_ns

#: Publishers each topic of the graph has: the node of its role, or the user's in its place.
OWN_WRITERS = 1
#: How far ahead of the last sequence number taken the next one of the graph's
#: writer may be on a contested topic: messages lost on the way leave gaps
#: (a reader's history overflowing while an outsider floods the topic).
SEQUENCE_WINDOW = 16
#: Foreign writers whose sequences a contested topic follows, to tell them apart
#: from the graph's as they count past it.
MAX_FOREIGN_WRITERS = 8
#: Messages on a topic after which a foreign writer that sent none of them is
#: forgotten.
FOREIGN_MEMORY = 2 * SEQUENCE_WINDOW


class WriterCheck:
    """The graph's writer of one topic as one subscription follows it (see the
    module docstring): whether the topic is contested, and where the graph's
    sequence and each foreign one seen lately have come to."""

    __slots__ = ("contested", "graph", "foreign", "seen")

    def __init__(self) -> None:
        self.contested = False
        #: The graph writer's last message taken: its sequence number and stamp.
        self.graph: tuple[int, int | None] | None = None
        #: Each foreign writer seen lately on the contested topic: its last sequence
        #: number, its stamp and the count of messages (:attr:`seen`) when it came.
        self.foreign: list[tuple[int, int | None, int]] = []
        self.seen = 0

    def matched(self, publishers: int) -> None:
        """The subscription's matched event: ``publishers`` is its count now. More
        than the graph's marks the topic contested until the next message looks."""
        if publishers > OWN_WRITERS:
            self.contested = True

    def own(self, sequence: int, publishers: int, stamp_ns: int | None = None) -> bool:
        """Whether the message numbered ``sequence`` (stamped ``stamp_ns``, if it has a
        stamp) is the graph's writer's, with ``publishers`` matched to the
        subscription as it is taken."""
        contested = self.contested or publishers > OWN_WRITERS
        self.contested = publishers > OWN_WRITERS
        self.seen += 1
        if not contested or self.graph is None:
            self.graph = (sequence, stamp_ns)
            self.foreign.clear()
            return True
        # Of the sequences it may continue (at most SEQUENCE_WINDOW on), the one whose
        # last stamp is nearest to its own, then whose number is: a writer's stamps
        # move on tick by tick. So a flood counting up from 1 passes the graph's
        # number without taking it over. A foreign writer quiet for a while is
        # forgotten. Ties go to the graph.
        self.foreign = [head for head in self.foreign if self.seen - head[2] <= FOREIGN_MEMORY]
        best, best_key = None, None
        for index, (head, head_stamp) in enumerate(
                [self.graph[:2]] + [head[:2] for head in self.foreign]):
            if head < sequence <= head + SEQUENCE_WINDOW:
                key = (_distance(stamp_ns, head_stamp), sequence - head)
                if best_key is None or key < best_key:
                    best, best_key = index, key
        if best == 0:
            self.graph = (sequence, stamp_ns)
            return True
        if best is not None:
            self.foreign[best - 1] = (sequence, stamp_ns, self.seen)
        else:
            self.foreign.append((sequence, stamp_ns, self.seen))
            del self.foreign[:-MAX_FOREIGN_WRITERS]
        return False


def _distance(stamp_ns: int | None, last_ns: int | None) -> int:
    """How far a stamp is from a sequence's last one, ns (0 when either is unknown)."""
    return 0 if stamp_ns is None or last_ns is None else abs(stamp_ns - last_ns)


class TopicOrigin:
    """Tells the graph's messages on one topic from foreign ones, for one subscription
    of a node (or of the recorder) in a process with ``bus`` (or none)."""

    __slots__ = ("topic", "bus", "writers", "subscription")

    def __init__(self, topic: str, bus: Any = None) -> None:
        self.topic = topic
        self.bus = bus
        self.writers = WriterCheck()
        #: The middleware subscription the messages come from (set once it is made).
        self.subscription: Any = None

    def on_matched(self, info: Any) -> None:
        """The subscription's matched event callback."""
        self.writers.matched(info.current_count)

    def own(self, info: dict[str, Any], data: bytes = b"") -> bool:
        """Whether a message the middleware brought (not an echo), with its message
        ``info`` and its bytes ``data``, came from one of the graph's own publishers."""
        bus = self.bus
        if bus is not None and bus.local_publishers.get(self.topic):
            return False  # the graph's publisher is in this process: its messages come by the bus
        writers = self.writers
        publishers = self.subscription.get_publisher_count()
        stamp_ns = header_stamp_ns(data) if writers.contested or publishers > OWN_WRITERS \
            else None
        return writers.own(info["publication_sequence_number"], publishers, stamp_ns)


#: The signature rclpy reads to hand a subscription callback the message info too.
_WITH_INFO = inspect.Signature([
    inspect.Parameter("message", inspect.Parameter.POSITIONAL_ONLY),
    inspect.Parameter("info", inspect.Parameter.POSITIONAL_ONLY)])


def with_message_info(callback: Callable[[Any, dict[str, Any]], None]) -> Callable[..., None]:
    """``callback(message, info)`` as a subscription callback that gets the message
    info under every executor: rclpy's events executor (Jazzy) hands a callback
    that takes the info one ``(message, info)`` tuple, the other executors two
    arguments. rclpy tells the two kinds of callback apart by their signature."""
    def on_message(*args: Any) -> None:
        message, info = args if len(args) == 2 else args[0]
        callback(message, info)

    on_message.__signature__ = _WITH_INFO  # type: ignore[attr-defined]
    return on_message


def foreign_publishers(node: Any, topic: str, bus: Any = None) -> str:
    """The publishers of ``topic`` that are not the graph's, as ``ros2 node list``
    names them, for a log line: with a local bus, those of no node of this
    process; without one, every one beyond the first (the middleware does not
    say which is the graph's)."""
    names = [f"{info.node_namespace.rstrip('/')}/{info.node_name}"
             for info in node.get_publishers_info_by_topic(topic)]
    if bus is not None:
        outside = [name for name in names if name not in bus.node_names]
        if outside:
            return ", ".join(sorted(set(outside)))
    elif len(names) > OWN_WRITERS:
        return "one of " + ", ".join(sorted(set(names)))
    return "a publisher gone since"
