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

"""Waiting for the inputs of a tick: the bookkeeping behind deterministic lockstep.

In lockstep the plant publishes ``/clock`` and the ground truth of tick ``t_k``,
then waits for one ``rotor_cmd``. Every node between them waits until all the
inputs it needs for ``t_k`` (matched by their header stamps) have arrived,
whatever order the middleware delivers them in, and only then computes and
publishes its output stamped ``t_k``. So the messages depend only on the data,
never on timing: the same seed gives the same bytes, in one process or many.
"""

from __future__ import annotations

from collections import deque
from typing import Any, Iterable


class TickInbox:
    """Messages keyed by stamp per input channel, and the ticks waiting for them."""

    def __init__(self, channels: Iterable[str]) -> None:
        self.ticks: deque[int] = deque()
        self.inbox: dict[str, dict[int, Any]] = {name: {} for name in channels}
        self.last_tick_ns = -1

    def add_tick(self, stamp_ns: int) -> None:
        """A new tick, from ``/clock`` or an input's stamp (repeated or older stamps
        are ignored)."""
        if stamp_ns > self.last_tick_ns:
            self.last_tick_ns = stamp_ns
            self.ticks.append(stamp_ns)

    def put(self, channel: str, stamp_ns: int, message: Any) -> None:
        """An input for the tick at ``stamp_ns``."""
        self.inbox[channel][stamp_ns] = message

    def head(self) -> int | None:
        """The oldest tick still waiting, or ``None``."""
        return self.ticks[0] if self.ticks else None

    def has(self, channel: str, stamp_ns: int) -> bool:
        """Whether the input of ``channel`` for this tick has arrived."""
        return stamp_ns in self.inbox[channel]

    def take(self, channel: str, stamp_ns: int) -> Any:
        """Remove and return the input of ``channel`` for this tick (``None`` if absent)."""
        return self.inbox[channel].pop(stamp_ns, None)

    def finish_head(self) -> int:
        """Drop the oldest tick, and inputs older than it that nobody used."""
        stamp_ns = self.ticks.popleft()
        for box in self.inbox.values():
            for old in [s for s in box if s < stamp_ns]:
                del box[old]
        return stamp_ns
