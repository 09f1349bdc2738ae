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

"""How far a run has come, as the bringup sees it: the ticks of the graph's own plant.

Anyone on the domain may publish on the graph's topics, with any stamp: seven
messages stamped at the final tick must not end a run that is at t = 5 s. So
the bringup follows the plant's ticks one by one (:class:`TickWatch`): the
first vehicle's ground truth moves the run on only by one control period at
a time, from tick 0, and a stamp on any topic counts only when it is that of
the tick reached or of the one after it. What remains is a message stamped
exactly at the tick that is due, which is what the graph's own nodes send.

The watch also keeps when each output of the tick reached came last, and when
the plant offered that tick (again): a node that still runs answers each offer
(docs/interface.md, "Time and lockstep"), so the node that did not answer is
the first, in the round's order, whose output is missing or went quiet while
the plant kept offering the tick (:meth:`TickWatch.answered`).
"""

from __future__ import annotations

import time

#: Offers of the tick reached that are kept (one every ``tick_timeout_s``).
KEPT_OFFERS = 8
#: Offers that may pass before an output still not sent again counts as missing:
#: an answer may be on its way, or come before the offer that caused it is read.
ANSWER_OFFERS = 2


class TickWatch:
    """The tick the run has reached, from the stamps the bringup receives.

    ``lead`` is the plant's per-tick topic that moves the run on (the first
    vehicle's ground truth); ``period_ns`` the control period.
    """

    def __init__(self, lead: str, period_ns: int) -> None:
        self.lead, self.period_ns = lead, period_ns
        #: The stamp of the latest tick the plant has reached, ns (−1 before tick 0).
        self.reached_ns = -1
        self._offers: list[float] = []  # when the tick reached was offered, wall s
        self._last: dict[str, dict[int, float]] = {}  # topic -> stamp -> last arrival, wall s

    def on_stamp(self, topic: str, stamp_ns: int | None, wall_s: float | None = None) -> None:
        """A message stamped ``stamp_ns`` came on ``topic``."""
        if stamp_ns is None:
            return
        wall = time.perf_counter() if wall_s is None else wall_s
        reached, period = self.reached_ns, self.period_ns
        if topic == self.lead:
            if stamp_ns == reached:
                self._offers = [*self._offers[-KEPT_OFFERS + 1:], wall]
            elif reached < stamp_ns <= reached + period + period // 2:
                self.reached_ns = reached = stamp_ns
                self._offers = [wall]
                self._forget_before(reached - 2 * period)
        # The outputs of a tick may be read before the plant's, or just after the next.
        if reached - 2 * period <= stamp_ns <= reached + period + period // 2:
            self._last.setdefault(topic, {})[stamp_ns] = wall

    def _forget_before(self, stamp_ns: int) -> None:
        for stamps in self._last.values():
            for old in [s for s in stamps if s < stamp_ns]:
                del stamps[old]

    def has(self, topic: str, stamp_ns: int) -> bool:
        """Whether a message stamped ``stamp_ns`` came on ``topic`` (near the tick reached)."""
        return stamp_ns in self._last.get(topic, {})

    def complete(self, topics: list[str], final_ns: int) -> bool:
        """The plant has reached the final tick and each of ``topics`` has carried it."""
        reached = self.reached_ns
        return reached >= final_ns - self.period_ns // 2 and all(
            self.has(topic, reached) for topic in topics)

    def answered(self, topic: str, stamp_ns: int, since_offers: bool = True) -> bool:
        """Whether ``topic`` has carried the tick ``stamp_ns`` (the tick reached): with
        ``since_offers``, and the plant offered it again more than
        :data:`ANSWER_OFFERS` times, once more since the offers before the last few."""
        last = self._last.get(topic, {}).get(stamp_ns)
        if last is None:
            return False
        offers = self._offers if stamp_ns == self.reached_ns else []
        if not since_offers or len(offers) <= ANSWER_OFFERS:
            return True
        return last >= offers[-ANSWER_OFFERS - 1]
