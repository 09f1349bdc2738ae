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

"""Direct delivery between the nodes of one process, as rclcpp's intra-process comms.

rclpy has no intra-process path: a message between two nodes of one process
goes through serialisation, the middleware and the executor, about 70 µs a
hop, and a lockstep tick of this graph has some thirty of them. When the
bringup puts every node in one process it gives them a :class:`LocalBus`:
publishing then hands the message record to the local subscribers' callbacks
(in a FIFO queue, so delivery order is fixed and recursion cannot build up).

Every node still has its real publishers and subscriptions in the ROS graph,
so ``ros2 node info`` shows the wiring and an outside publisher reaches the
node. The middleware carries a message only when a subscriber outside the
process listens (a ``ros2 topic echo``, RViz): the publisher's matched count
then exceeds the subscriptions this process made on the topic. Such a message
also reaches this process's own subscriptions, which got it from the bus
already; they drop it by its bytes (:meth:`LocalBus.is_echo`). Anything else
the middleware brings on a topic that a node of this process publishes came
from outside the graph (:mod:`quad_ros.ros.provenance`): the bus keeps which
topics those are (:attr:`LocalBus.local_publishers`) and the names of its
nodes, for the line that names an outsider. Nodes without a bus, as in one
process per node or ``ros2 run``, use plain rclpy publishers and subscriptions.
"""

from __future__ import annotations

import time
from collections import defaultdict, deque
from typing import Any, Callable

#: How many messages per topic a local subscription may still receive back from
#: the middleware after the bus delivered them: more than any subscription's depth.
ECHO_WINDOW = 256


class LocalBus:
    """Topic name -> local callbacks, the queue of pending deliveries, and what
    went out through the middleware."""

    def __init__(self, timed: bool = False) -> None:
        self.callbacks: dict[str, list[Callable[[Any], None]]] = defaultdict(list)
        self.queue: deque[tuple[Callable[[Any], None], Any]] = deque()
        self.delivered = 0
        #: Messages the middleware handed to this process's subscriptions (echoes
        #: included): the bringup serves the executor while they keep coming.
        self.from_middleware = 0
        #: Middleware subscriptions made in this process, by topic.
        self.local_subscriptions: dict[str, int] = defaultdict(int)
        #: Publishers of this process's nodes, by topic: what they publish comes by the bus.
        self.local_publishers: dict[str, int] = defaultdict(int)
        #: Fully qualified names of the nodes on this bus.
        self.node_names: set[str] = set()
        self._sent: dict[str, dict[bytes, None]] = defaultdict(dict)
        #: With ``timed``: wall seconds spent in each callback (by its name and the
        #: record type it got), what ``quad-ros bench --profile`` reports.
        self.callback_time_s: dict[str, float] | None = {} if timed else None

    def subscribe(self, topic: str, callback: Callable[[Any], None]) -> None:
        """Deliver every message published on ``topic`` (absolute name) to ``callback``."""
        self.callbacks[topic].append(callback)

    def publish(self, topic: str, message: Any) -> None:
        """Queue ``message`` for every local subscriber of ``topic``."""
        for callback in self.callbacks.get(topic, ()):
            self.queue.append((callback, message))

    def sent_outside(self, topic: str, data: bytes) -> None:
        """``data`` went out through the middleware too: this process will hear it back."""
        sent = self._sent[topic]
        sent[data] = None
        if len(sent) > ECHO_WINDOW:
            del sent[next(iter(sent))]

    def is_echo(self, topic: str, data: bytes) -> bool:
        """Whether ``data``, received from the middleware, was published in this process
        (and counts the delivery)."""
        self.from_middleware += 1
        return data in self._sent.get(topic, ())

    def drain(self, limit: int | None = None) -> int:
        """Run queued deliveries (and those they queue in turn), at most ``limit``
        of them; return how many ran."""
        count = 0
        queue = self.queue
        timings = self.callback_time_s
        while queue and (limit is None or count < limit):
            callback, message = queue.popleft()
            if timings is None:
                callback(message)
            else:
                self._timed(timings, callback, message)
            count += 1
        self.delivered += count
        return count

    @staticmethod
    def _timed(timings: dict[str, float], callback: Callable[[Any], None], message: Any) -> None:
        started = time.perf_counter()
        callback(message)
        key = f"{getattr(callback, '__qualname__', callback)} <{type(message).__name__}>"
        timings[key] = timings.get(key, 0.0) + time.perf_counter() - started


class BusPublisher:
    """A publisher of records (:mod:`quad_ros.ros.codecs`): it hands them to the local
    subscribers through the bus and, when someone outside listens (or when there
    is no bus), sends their CDR bytes through the middleware."""

    def __init__(self, publisher: Any, codec: Any, bus: LocalBus | None) -> None:
        self.publisher = publisher
        self.codec = codec
        self.bus = bus
        self.topic_name = publisher.topic_name
        if bus is not None:
            bus.local_publishers[self.topic_name] += 1
        # Kept up to date by on_matched (the publisher's matched event), so a
        # publish does not ask the middleware each time.
        self._matched = publisher.get_subscription_count()

    def on_matched(self, info: Any) -> None:
        """Publisher matched-event callback: a subscription came or went."""
        self._matched = info.current_count

    def refresh(self) -> None:
        """Ask the middleware for the matched count (a matched event that came
        before the node joined its executor is not delivered)."""
        self._matched = self.publisher.get_subscription_count()

    def publish(self, record: Any) -> None:
        """Publish ``record`` (see class docstring)."""
        bus = self.bus
        if bus is None:
            self.publisher.publish(self.codec.encode(record))
            return
        topic = self.topic_name
        bus.publish(topic, record)
        if self._matched > bus.local_subscriptions.get(topic, 0):
            data = self.codec.encode(record)
            bus.sent_outside(topic, data)
            self.publisher.publish(data)

    def get_subscription_count(self) -> int:
        """Matched middleware subscriptions, this process's own included."""
        return self.publisher.get_subscription_count()
