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

"""Waiting for the inputs of a tick, once per tick: the bookkeeping behind lockstep.

In lockstep the plant publishes the ground truth and ``/clock`` of tick ``t_k``,
then waits for the ``rotor_cmd`` stamped ``t_k``. Every node between them waits
until all the inputs it needs for ``t_k`` (matched by their header stamps) have
arrived, whatever order the middleware delivers them in, and only then
computes and publishes its output stamped ``t_k``. So the messages depend only
on the data, never on timing: the same seed gives the same bytes, in one
process or many.

A node acts on each stamp at most once. When a tick is offered again (the
plant does so when its command does not come in time, docs/interface.md), the inputs of
a tick already answered arrive a second time: the node then sends the answer
it gave again, unchanged, so a message lost on the way is replaced and nothing
is computed twice (no second random draw, no second filter update). Inputs of
older ticks are dropped, and at most :data:`MAX_PENDING` future stamps are
held per input, so memory stays bounded whatever arrives.
"""

from __future__ import annotations

from typing import Any, Iterable

#: Future stamps held per input channel; the oldest go first beyond this.
MAX_PENDING = 256

#: What :meth:`TickInbox.put` says of an input.
NEW, REPEAT, STALE = "new", "repeat", "stale"


class TickInbox:
    """Inputs keyed by stamp per channel; the last stamp acted on and its answer."""

    def __init__(self, channels: Iterable[str]) -> None:
        self.inbox: dict[str, dict[int, Any]] = {name: {} for name in channels}
        self.done_ns = -1
        self.answer: Any = None

    def put(self, channel: str, stamp_ns: int, message: Any) -> str:
        """File an input: :data:`NEW` for a tick not acted on yet (the first message
        of a channel and stamp is kept), :data:`REPEAT` for the tick acted on last,
        :data:`STALE` for older ones (dropped)."""
        if stamp_ns > self.done_ns:
            box = self.inbox[channel]
            if stamp_ns not in box:
                box[stamp_ns] = message
                if len(box) > MAX_PENDING:
                    del box[min(box)]
            return NEW
        return REPEAT if stamp_ns == self.done_ns else STALE

    def has(self, channel: str, stamp_ns: int) -> bool:
        """Whether the input of ``channel`` for this tick has arrived."""
        return stamp_ns in self.inbox[channel]

    def take(self, channel: str, stamp_ns: int) -> Any:
        """Remove and return the input of ``channel`` for this tick (``None`` if absent)."""
        return self.inbox[channel].pop(stamp_ns, None)

    def oldest(self, channel: str) -> int | None:
        """The oldest stamp waiting on ``channel``, or ``None``."""
        box = self.inbox[channel]
        return min(box) if box else None

    def finish(self, stamp_ns: int, answer: Any = None) -> None:
        """Tick ``stamp_ns`` is answered with ``answer``; inputs up to it are dropped."""
        self.done_ns = stamp_ns
        self.answer = answer
        for box in self.inbox.values():
            for old in [s for s in box if s <= stamp_ns]:
                del box[old]
