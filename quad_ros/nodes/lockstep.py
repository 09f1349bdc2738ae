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

A node acts on the tick now due only: the one after the tick it answered last
(tick 0 before it has answered any), on the grid of its control period. Ticks
come in order, so nothing of the graph's is ever for a later tick than that;
inputs for the next :data:`WINDOW_TICKS` ticks are still held (a node off the
lockstep's critical path, behind the plant, may get one input of a tick before
another), anything further ahead or off the grid is dropped and counted. So a
message stamped far ahead neither makes a node jump there nor pushes out the
input of the tick it waits for, and memory stays bounded whatever arrives.

A node acts on each stamp at most once. When a tick is offered again (the
plant does so when its command does not come in time, docs/interface.md), the
inputs of a tick already answered arrive a second time: the node then sends
the answer it gave again, unchanged, so a message lost on the way is replaced
and nothing is computed twice (no second random draw, no second filter
update). Inputs of older ticks are dropped. Who sent an input is
:mod:`quad_ros.ros.provenance`'s question, asked before it gets here.
"""

from __future__ import annotations

from typing import Any, Iterable

from quad_ros.core.timing import tick_stamp_ns

#: Ticks after the one now due whose inputs are held; later ones are dropped.
WINDOW_TICKS = 4

#: What :meth:`TickInbox.put` says of an input: for the tick now due, held for a
#: later tick of the window, the tick answered last (offered again), older, or
#: beyond the window (or between two ticks).
DUE, HELD, REPEAT, STALE, OFF_TICK = "due", "held", "repeat", "stale", "off_tick"


class TickGrid:
    """The stamps of the lockstep ticks: ``steps_per_tick`` physics steps of
    ``physics_dt_s`` apart, in whole nanoseconds as the plant stamps them."""

    def __init__(self, steps_per_tick: int, physics_dt_s: float) -> None:
        self.steps_per_tick, self.physics_dt_s = steps_per_tick, physics_dt_s
        self.period_ns = steps_per_tick * physics_dt_s * 1e9

    def stamp_ns(self, tick: int) -> int:
        """The stamp of tick ``tick``."""
        return tick_stamp_ns(tick, self.steps_per_tick, self.physics_dt_s)

    def tick_of(self, stamp_ns: int) -> int | None:
        """The tick stamped ``stamp_ns``, or ``None`` when no tick is."""
        if stamp_ns < 0:
            return None
        tick = round(stamp_ns / self.period_ns)
        return tick if self.stamp_ns(tick) == stamp_ns else None


class TickInbox:
    """Inputs keyed by stamp per channel; the last stamp acted on and its answer.

    ``grid`` may be given later (:attr:`grid`), before the first :meth:`put`."""

    def __init__(self, channels: Iterable[str], grid: TickGrid | None = None) -> None:
        self.inbox: dict[str, dict[int, Any]] = {name: {} for name in channels}
        self.grid = grid
        self.done_ns = -1
        self.done_tick = -1
        self.answer: Any = None
        self._due_ns: int | None = None  # kept from one finish to the next: every input asks

    @property
    def due_ns(self) -> int:
        """The stamp of the tick now due: the one after the tick answered last."""
        if self._due_ns is None:
            self._due_ns = self.grid.stamp_ns(self.done_tick + 1)
        return self._due_ns

    def put(self, channel: str, stamp_ns: int, message: Any) -> str:
        """File an input: :data:`DUE` for the tick now due, :data:`HELD` for a later
        tick of the window (both kept, the first message of a channel and stamp),
        :data:`REPEAT` for the tick acted on last, :data:`STALE` for older ones,
        :data:`OFF_TICK` beyond the window or between ticks (both dropped)."""
        if stamp_ns <= self.done_ns:
            return REPEAT if stamp_ns == self.done_ns else STALE
        due_ns = self.due_ns
        if stamp_ns != due_ns:
            tick = self.grid.tick_of(stamp_ns)
            if tick is None or tick > self.done_tick + 1 + WINDOW_TICKS:
                return OFF_TICK
        box = self.inbox[channel]
        if stamp_ns not in box:
            box[stamp_ns] = message
        return DUE if stamp_ns == due_ns else HELD

    def has(self, channel: str, stamp_ns: int) -> bool:
        """Whether the input of ``channel`` for this tick has arrived."""
        return stamp_ns in self.inbox[channel]

    def complete(self, channels: Iterable[str]) -> bool:
        """Whether every one of ``channels`` has its input for the tick now due."""
        due_ns = self.due_ns
        inbox = self.inbox
        for name in channels:
            if due_ns not in inbox[name]:
                return False
        return True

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
        if stamp_ns == self._due_ns or self.grid is None:
            self.done_tick += 1
        else:
            tick = self.grid.tick_of(stamp_ns)
            self.done_tick = tick if tick is not None else self.done_tick + 1
        self._due_ns = None
        self.answer = answer
        for box in self.inbox.values():
            for old in [s for s in box if s <= stamp_ns]:
                del box[old]
