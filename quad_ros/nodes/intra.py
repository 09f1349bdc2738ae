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
(in a FIFO queue, so delivery order is fixed and recursion cannot build up),
and the middleware carries it only to subscribers outside the process (a
``ros2 topic echo``, RViz), when there are any. Nodes without a bus, as in one
process per node or ``ros2 run``, use plain rclpy publishers and subscriptions.
"""

from __future__ import annotations

import time
from collections import defaultdict, deque
from typing import Any, Callable


class LocalBus:
    """Topic name -> local callbacks, and the queue of pending deliveries."""

    def __init__(self, timed: bool = False) -> None:
        self.callbacks: dict[str, list[Callable[[Any], None]]] = defaultdict(list)
        self.queue: deque[tuple[Callable[[Any], None], Any]] = deque()
        self.delivered = 0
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
    """A publisher of records (:mod:`quad_ros.wire`): it hands them to the local
    subscribers through the bus and, when someone outside listens (or when there
    is no bus), sends their CDR bytes through the middleware."""

    def __init__(self, publisher: Any, codec: Any, bus: LocalBus | None) -> None:
        self.publisher = publisher
        self.codec = codec
        self.bus = bus
        self.topic_name = publisher.topic_name
        # Kept up to date by on_matched (the publisher's matched event), so a
        # publish does not ask the middleware each time.
        self._outside = publisher.get_subscription_count() > 0

    def on_matched(self, info: Any) -> None:
        """Publisher matched-event callback: a subscriber outside came or went."""
        self._outside = info.current_count > 0

    def publish(self, record: Any) -> None:
        """Publish ``record`` (see class docstring)."""
        if self.bus is None:
            self.publisher.publish(self.codec.encode(record))
            return
        self.bus.publish(self.topic_name, record)
        if self._outside:
            self.publisher.publish(self.codec.encode(record))

    def get_subscription_count(self) -> int:
        """Matched middleware subscriptions (local ones are not counted)."""
        return self.publisher.get_subscription_count()
