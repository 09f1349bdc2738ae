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

"""The tick window of :mod:`quad_ros.nodes.lockstep` and the writer rules of
:mod:`quad_ros.ros.provenance`, without a graph."""

from __future__ import annotations

from types import SimpleNamespace

import pytest

from quad_ros.nodes.lockstep import (AHEAD, DUE, HELD, OFF_TICK, REPEAT, STALE, WINDOW_TICKS,
                                     TickGrid, TickInbox)
from quad_ros.ros.bus import LocalBus
from quad_ros.ros.provenance import (OWN_WRITERS, SEQUENCE_WINDOW, TopicOrigin, WriterCheck,
                                     with_message_info)

GRID = TickGrid(10, 1e-3)  # 100 Hz ticks of 10 physics steps at 1 kHz
TICK_NS = 10_000_000


def test_the_grid_gives_the_plants_stamps_and_nothing_between():
    assert [GRID.stamp_ns(k) for k in range(4)] == [0, TICK_NS, 2 * TICK_NS, 3 * TICK_NS]
    assert GRID.tick_of(7 * TICK_NS) == 7
    assert GRID.tick_of(7 * TICK_NS + 1) is None and GRID.tick_of(-TICK_NS) is None
    assert GRID.tick_of(2 ** 62 + 1) is None


def test_only_the_tick_due_is_acted_on_and_a_few_after_it_are_held():
    inbox = TickInbox(("a", "b"), GRID)
    assert inbox.due_ns == 0
    assert inbox.put("a", TICK_NS, "a1") == HELD
    assert inbox.put("a", 0, "a0") == DUE
    assert not inbox.complete(("a", "b")) and inbox.ready(("a", "b")) is None
    assert inbox.put("b", 0, "b0") == DUE and inbox.complete(("a", "b"))
    assert inbox.ready(("a", "b")) == 0
    inbox.finish(0, "answer 0")
    assert inbox.due_ns == TICK_NS and inbox.has("a", TICK_NS)  # held, now due
    assert inbox.put("a", 0, "again") == REPEAT and inbox.answer == "answer 0"
    last_held = (1 + WINDOW_TICKS) * TICK_NS
    assert inbox.put("b", last_held, "far") == HELD
    assert inbox.put("b", last_held + TICK_NS, "beyond") == AHEAD
    assert inbox.put("b", TICK_NS + 1, "between ticks") == OFF_TICK
    assert inbox.dropped_ns == TICK_NS + 1
    assert inbox.put("b", 2 ** 62, "huge") == OFF_TICK  # on no tick
    # b holds later ticks and none of tick 1: in order, its input of tick 1 is lost.
    assert inbox.ready(("a", "b")) == TICK_NS
    inbox.finish(TICK_NS)
    assert inbox.put("a", 0, "old") == STALE
    assert inbox.skipped_ticks == 0


def test_three_hundred_far_future_inputs_leave_the_tick_due_alone():
    inbox = TickInbox(("reference", "feedback"), GRID)
    inbox.finish(0)
    assert inbox.put("reference", TICK_NS, "real") == DUE
    filed = [inbox.put("reference", (1000 + k) * TICK_NS, "flood") for k in range(300)]
    # The newest few are held apart; each one more pushes out the oldest of them.
    assert filed[:WINDOW_TICKS] == [AHEAD] * WINDOW_TICKS
    assert filed[WINDOW_TICKS:] == [OFF_TICK] * (300 - WINDOW_TICKS)
    assert inbox.put("feedback", TICK_NS, "real") == DUE
    assert inbox.ready(("reference", "feedback")) == TICK_NS
    assert inbox.take("reference", TICK_NS) == "real"
    assert sum(len(box) for box in inbox.inbox.values()) <= 2 * WINDOW_TICKS
    assert sum(len(box) for box in inbox.ahead.values()) == WINDOW_TICKS


def test_a_node_behind_a_plant_that_does_not_wait_acts_on_each_tick_it_can():
    """Real time: the plant's burst reaches one input before the other, far past the
    window. The node never stalls: a tick one input of which was lost (that input
    holds a later tick) is acted on without it, one all of whose inputs were lost
    is passed over, counted."""
    inbox = TickInbox(("odom", "accel"), GRID)
    channels = ("odom", "accel")
    acted = []
    for k in range(12):
        inbox.put("odom", k * TICK_NS, k)
    for k in range(12):
        inbox.put("accel", k * TICK_NS, k)
        while (stamp := inbox.ready(channels)) is not None:
            acted.append((stamp // TICK_NS, inbox.take("odom", stamp), inbox.take("accel", stamp)))
            inbox.finish(stamp)
    # Ticks 0-4 in the window with both; the odometry of 5-7 was pushed out by the
    # newest four held apart: those ticks go on the acceleration alone.
    assert acted == [(k, k, k) for k in range(5)] + [(k, None, k) for k in (5, 6, 7)] \
        + [(k, k, k) for k in range(8, 12)]
    assert inbox.skipped_ticks == 0
    assert not any(inbox.ahead.values()) and not any(inbox.inbox.values())
    assert inbox.put("odom", 12 * TICK_NS, 12) == DUE  # the window followed


def test_a_tick_all_of_whose_inputs_were_lost_is_passed_over():
    inbox = TickInbox(("clock",), GRID)
    inbox.finish(0)
    assert inbox.put("clock", 40 * TICK_NS, "c40") == AHEAD
    assert inbox.ready(("clock",)) == 40 * TICK_NS  # in order: ticks 1-39 will not come
    assert inbox.skipped_ticks == 39 and inbox.take("clock", 40 * TICK_NS) == "c40"
    inbox.finish(40 * TICK_NS, "answer 40")
    assert inbox.put("clock", 20 * TICK_NS, "late") == STALE


def test_in_lockstep_an_input_still_to_come_is_waited_for():
    inbox = TickInbox(("gps", "imu"), GRID)
    needs = lambda tick: ("gps", "imu") if tick % 10 == 0 else ("imu",)  # noqa: E731
    assert inbox.put("imu", 0, "i0") == DUE and inbox.ready(needs) is None  # the fix is due
    assert inbox.put("imu", TICK_NS, "i1") == HELD and inbox.ready(needs) is None
    assert inbox.put("gps", 0, "g0") == DUE and inbox.ready(needs) == 0
    inbox.finish(0)
    assert inbox.ready(needs) == TICK_NS  # tick 1 wants no fix


def test_an_inbox_made_without_a_grid_takes_one_before_its_first_input():
    inbox = TickInbox(("reference",))
    inbox.grid = GRID
    assert inbox.put("reference", 0, "r0") == DUE


# --- who sent it ------------------------------------------------------------------------------


def test_one_writer_is_followed_whatever_its_sequence_numbers():
    check = WriterCheck()
    # A late joiner's first message is numbered as far as its writer has come.
    assert all(check.own(n, OWN_WRITERS) for n in (41, 42, 44, 45))


def test_on_a_contested_topic_only_the_graphs_sequence_is_taken():
    check = WriterCheck()
    assert check.own(500, OWN_WRITERS)
    two = OWN_WRITERS + 1
    assert not check.own(1, two)  # a writer that joined later counts from 1
    assert check.own(501, two)
    assert check.own(501 + SEQUENCE_WINDOW, two)  # messages lost on the way
    assert not check.own(502 + 2 * SEQUENCE_WINDOW, two)
    assert not check.own(3, two)


def test_a_flood_counting_past_the_graphs_sequence_is_not_taken_for_it():
    """An outsider's 300 setpoints for ticks far ahead, numbered 1-300, while the
    graph's writer goes on from 100: the stamps tell the two sequences apart where
    their numbers cross."""
    check = WriterCheck()
    assert check.own(100, OWN_WRITERS, 100 * TICK_NS)
    two = OWN_WRITERS + 1
    graph = iter(range(101, 200))
    taken_foreign = lost_own = 0
    for n in range(1, 301):
        taken_foreign += check.own(n, two, (1000 + n) * TICK_NS)
        if n % 10 == 0:  # the graph's writer publishes a tenth as fast
            tick = next(graph)
            lost_own += not check.own(tick, two, tick * TICK_NS)
    assert (taken_foreign, lost_own) == (0, 0)
    assert all(check.own(tick, two, tick * TICK_NS) for tick in graph)


def test_outside_messages_numbered_past_a_young_graph_writer_take_nothing_over():
    """Seven messages stamped at the final tick, numbered 1-7, as the graph's writer
    has sent its first three: its count then runs through theirs."""
    check = WriterCheck()
    assert check.own(3, OWN_WRITERS, 3 * TICK_NS)
    two = OWN_WRITERS + 1
    assert not any(check.own(n, two, 800 * TICK_NS) for n in range(1, 8))
    assert all(check.own(tick, two, tick * TICK_NS) for tick in range(4, 200))


def test_a_foreign_writer_gone_quiet_never_catches_the_graphs_count():
    check = WriterCheck()
    assert check.own(110, OWN_WRITERS, 110 * TICK_NS)
    two = OWN_WRITERS + 1
    # A burst stamped far ahead, then silence.
    assert not any(check.own(n, two, (5000 + n) * TICK_NS) for n in range(1, 301))
    # The graph's writer counts on past 300, the burst's last number.
    assert all(check.own(tick, two, tick * TICK_NS) for tick in range(111, 700))


def test_the_matched_event_contests_a_topic_before_the_count_shows_it():
    check = WriterCheck()
    assert check.own(80, OWN_WRITERS)
    check.matched(OWN_WRITERS + 1)
    assert not check.own(1, OWN_WRITERS)  # a writer gone before its message was taken
    assert check.own(81, OWN_WRITERS)
    assert check.own(1, OWN_WRITERS)  # nobody else there: the graph's writer restarted


def test_with_a_bus_the_middleware_brings_only_outsiders_on_a_topic_published_here():
    bus = LocalBus()
    origin = TopicOrigin("/quad/reference", bus)
    origin.subscription = SimpleNamespace(get_publisher_count=lambda: OWN_WRITERS)
    info = {"publication_sequence_number": 1}
    assert origin.own(info)  # no node here publishes it: a user's node does
    bus.local_publishers["/quad/reference"] += 1
    assert not origin.own(info)


@pytest.mark.parametrize("as_tuple", [False, True])
def test_the_message_info_reaches_the_callback_under_either_executors_call(as_tuple):
    got = []
    callback = with_message_info(lambda message, info: got.append((message, info)))
    if as_tuple:
        callback((b"data", {"publication_sequence_number": 3}))
    else:
        callback(b"data", {"publication_sequence_number": 3})
    assert got == [(b"data", {"publication_sequence_number": 3})]
