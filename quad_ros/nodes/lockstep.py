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

A node acts on the ticks in order, each once every input it needs for it is
in: the tick now due is the one after the tick it answered last, on the grid of
its control period. In lockstep nothing of the graph's is ever for a later tick
than that, give or take the next few for a node off the round's critical path:
inputs for the next :data:`WINDOW_TICKS` ticks are held, and as many again
beyond them, the newest, are held apart per input; anything older than those is
dropped and counted. So a flood stamped far ahead neither makes a node jump nor
pushes out the input of the tick due, and memory stays bounded whatever arrives.

Each input comes in order (one publisher per topic, :mod:`quad_ros.ros.provenance`,
reliable and in order): an input that holds a message for a later tick but
none for the tick due has lost that one, and will not bring it. A plant that
does not wait (real time) can leave a node on a busy machine that far behind:
the tick is then acted on without the lost input (each node says what stands
in for it: the last valid value, or no sample), and a tick every input of which
is lost is passed over, to the oldest tick held (counted, ``ticks_skipped``).
In lockstep nothing is lost, so this never happens and the messages stay the
same. Who sent an input is :mod:`quad_ros.ros.provenance`'s question, asked
before it gets here: a message from outside the graph never reaches an inbox.

A node acts on each stamp at most once. When a tick is offered again (the
plant does so when its command does not come in time, docs/interface.md), the
inputs of a tick already answered arrive a second time: the node then sends
the answer it gave again, unchanged, so a message lost on the way is replaced
and nothing is computed twice (no second random draw, no second filter
update). Inputs of older ticks are dropped.
"""

from __future__ import annotations

from typing import Any, Callable, Iterable

from quad_ros.core.timing import tick_stamp_ns

#: Ticks after the one now due whose inputs are held; as many again, the newest
#: beyond them, are held apart per input (see the module docstring).
WINDOW_TICKS = 4

#: What :meth:`TickInbox.put` says of an input: for the tick now due, held for a
#: later tick of the window, held apart beyond it, the tick answered last (offered
#: again), older, or dropped as off the tick (between two ticks, or the oldest of
#: those held apart made room for it).
DUE, HELD, AHEAD, REPEAT, STALE, OFF_TICK = "due", "held", "ahead", "repeat", "stale", "off_tick"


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
        #: Inputs stamped beyond the window, the newest :data:`WINDOW_TICKS` per channel.
        self.ahead: dict[str, dict[int, Any]] = {name: {} for name in self.inbox}
        self.grid = grid
        self.done_ns = -1
        self.done_tick = -1
        self.answer: Any = None
        #: Ticks passed over, every input of them lost (a plant that does not wait).
        self.skipped_ticks = 0
        self._due_ns: int | None = None  # kept from one finish to the next: every input asks
        self._any_ahead = False
        #: The stamp of the input :meth:`put` dropped last as off the tick.
        self.dropped_ns = -1

    @property
    def due_ns(self) -> int:
        """The stamp of the tick now due: the one after the tick answered last."""
        if self._due_ns is None:
            self._due_ns = self.grid.stamp_ns(self.done_tick + 1)
        return self._due_ns

    def put(self, channel: str, stamp_ns: int, message: Any) -> str:
        """File an input (the first message of a channel and stamp is kept):
        :data:`DUE` for the tick now due, :data:`HELD` for a later tick of the
        window, :data:`AHEAD` beyond it; :data:`REPEAT` for the tick acted on last,
        :data:`STALE` for older ones (dropped); :data:`OFF_TICK` when an input was
        dropped as off the tick: this one, stamped between two ticks, or the oldest
        held apart on its channel, to make room for it."""
        if stamp_ns <= self.done_ns:
            return REPEAT if stamp_ns == self.done_ns else STALE
        if stamp_ns == self.due_ns:
            self.inbox[channel].setdefault(stamp_ns, message)
            return DUE
        tick = self.grid.tick_of(stamp_ns)
        if tick is None:
            self.dropped_ns = stamp_ns
            return OFF_TICK
        if tick <= self.done_tick + 1 + WINDOW_TICKS:
            self.inbox[channel].setdefault(stamp_ns, message)
            return HELD
        ahead = self.ahead[channel]
        if stamp_ns in ahead:
            return AHEAD
        ahead[stamp_ns] = message
        self._any_ahead = True
        if len(ahead) > WINDOW_TICKS:
            self.dropped_ns = min(ahead)
            del ahead[self.dropped_ns]
            return OFF_TICK
        return AHEAD

    def has(self, channel: str, stamp_ns: int) -> bool:
        """Whether the input of ``channel`` for this tick has arrived."""
        return stamp_ns in self.inbox[channel] or stamp_ns in self.ahead[channel]

    def complete(self, channels: Iterable[str]) -> bool:
        """Whether every one of ``channels`` has its input for the tick now due."""
        due_ns = self.due_ns
        inbox = self.inbox
        for name in channels:
            if due_ns not in inbox[name]:
                return False
        return True

    def ready(self, channels: Iterable[str] | Callable[[int], Iterable[str]]) -> int | None:
        """The stamp of the tick now due once each of ``channels`` (or of
        ``channels(tick)``, when a tick's inputs depend on the tick) has its input
        for it or has lost it (:meth:`lost`); ``None`` while one is still to come.
        A tick all of whose inputs are lost is passed over first."""
        while True:
            due_ns = self.due_ns
            needed = channels(self.done_tick + 1) if callable(channels) else channels
            missing = 0
            for name in needed:
                if due_ns in self.inbox[name]:
                    continue
                if not self.lost(name):
                    return None  # still to come
                missing += 1
            if not missing or missing < len(needed):
                return due_ns
            self._pass_over()

    def lost(self, channel: str) -> bool:
        """Whether ``channel``'s input for the tick due will not come: it holds one for
        a later tick (its inputs come in order) and none for the tick due."""
        return bool(self.inbox[channel] or self.ahead[channel])

    def _pass_over(self) -> None:
        """Every input of the tick due is lost: the oldest tick held becomes due."""
        oldest_ns = min(s for boxes in (self.inbox, self.ahead) for box in boxes.values()
                        for s in box)
        tick = self.grid.tick_of(oldest_ns)
        self.skipped_ticks += tick - self.done_tick - 1
        self.done_tick = tick - 1
        self.done_ns = self.grid.stamp_ns(self.done_tick)
        self._due_ns = None
        self.answer = None  # nothing was answered for the ticks passed over
        self._follow(self.done_ns)

    def take(self, channel: str, stamp_ns: int) -> Any:
        """Remove and return the input of ``channel`` for this tick (``None`` if absent)."""
        found = self.inbox[channel].pop(stamp_ns, None)
        if found is None and self._any_ahead:
            found = self.ahead[channel].pop(stamp_ns, None)
        return found

    def finish(self, stamp_ns: int, answer: Any = None) -> None:
        """Tick ``stamp_ns`` is answered with ``answer``; inputs up to it are dropped,
        and those held apart that the window now reaches join it."""
        if stamp_ns == self._due_ns or self.grid is None:
            tick = self.done_tick + 1
        else:
            tick = self.grid.tick_of(stamp_ns)
            tick = tick if tick is not None else self.done_tick + 1
        self.done_ns, self.done_tick = stamp_ns, tick
        self._due_ns = None
        self.answer = answer
        for box in self.inbox.values():
            if box:
                for old in [s for s in box if s <= stamp_ns]:
                    del box[old]
        if self._any_ahead:
            self._follow(stamp_ns)

    def _follow(self, stamp_ns: int) -> None:
        last_ns = self.grid.stamp_ns(self.done_tick + 1 + WINDOW_TICKS)
        any_left = False
        for name, ahead in self.ahead.items():
            box = self.inbox[name]
            for held_ns in sorted(ahead):
                if held_ns <= last_ns:
                    message = ahead.pop(held_ns)
                    if held_ns > stamp_ns:
                        box.setdefault(held_ns, message)
            any_left = any_left or bool(ahead)
        self._any_ahead = any_left
