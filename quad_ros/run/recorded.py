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

"""Figures of a graph run, measured from the messages it recorded, in one pass.

The bag is read back (deserialised by rosbags, independently of rclpy) in
log-time order and matched into the ticks of the core closed loop, so one
set of metric and plot functions serves both. Ticks are matched by header
stamp, the command's too (``rotor_cmd`` is stamped with the tick it
answers). The figures take the messages the graph acted on, whatever else
the bag holds (:mod:`quad_ros.run.recorded_checks`): of each topic and
stamp the first message that decodes, is finite and is stamped with a tick
of the run; the others are left out and counted. A tick counts once it has
its reference, its command and (with an estimator) its estimate.

Nothing here grows with the run: :class:`TickAligner` holds the ticks whose
messages are still coming (the lockstep graph records every topic at every
tick, the messages of one stamp close together), and the figures are
accumulated as the ticks go by (:mod:`quad_ros.core.metrics.streaming`).
:func:`read_run` also keeps an evenly thinned copy of the time series for the
plots; :func:`result_from_bag` keeps every tick, for analyses of short runs.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from quad_ros.bag.format import typestore
from quad_ros.bag.reader import bag_messages, open_bag
from quad_ros.core.closed_loop import SimulationResult
from quad_ros.core.metrics.streaming import FlightMetrics
from quad_ros.core.vehicle.frames import quaternion_to_euler, rotation_matrix
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.ros.codecs import header_stamp_ns
from quad_ros.run.recorded_checks import (REPEATED_STAMP, MessageJudge, SkippedMessages,
                                          TickGrid, Verdict)

#: The per-vehicle topics a tick is made of, under the vehicle's namespace.
TRUTH, REFERENCE, COMMAND, WIND, ESTIMATE = (
    "ground_truth/odom", "reference", "rotor_cmd", "wind", "estimate/odom")
_PARTS = (TRUTH, REFERENCE, COMMAND, WIND, ESTIMATE)

#: The plant's contacts with the ground: not one per tick, each stamped with its
#: own instant; a tick takes the first one since the tick before it.
TOUCHDOWN = "ground_truth/touchdown"

#: The contact of a tick that had none.
NO_CONTACT = np.full(4, np.nan)
NO_CONTACT.flags.writeable = False

#: Ticks of ground truth a tick waits for its other messages (10 s at 100 Hz):
#: in lockstep they come before the next tick's; a tick still lacking one
#: then is given up, as one whose command never came.
ALIGN_WINDOW_TICKS = 1000

#: Ticks the figures are accumulated in at a time.
_CHUNK_TICKS = 1024

#: Most ticks :func:`read_run` keeps for the plots (they draw at most 4000 points).
PLOT_TICKS = 4000


def _stamp_ns(msg: Any) -> int:
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def state_of(msg: Any) -> np.ndarray:
    """12-state vector of an Odometry message (world velocity, ZYX Euler)."""
    pose, twist = msg.pose.pose, msg.twist.twist
    o = pose.orientation
    roll, pitch, yaw = quaternion_to_euler(o.x, o.y, o.z, o.w)
    R = np.array(rotation_matrix(roll, pitch, yaw))
    v = R @ [twist.linear.x, twist.linear.y, twist.linear.z]
    return np.array([pose.position.x, pose.position.y, pose.position.z, *v, roll, pitch, yaw,
                     twist.angular.x, twist.angular.y, twist.angular.z])


def covariance_of(msg: Any, state: np.ndarray) -> np.ndarray:
    """12×12 covariance from an Odometry's pose and twist blocks (cross blocks lost: zero)."""
    P = np.zeros((12, 12))
    pose = np.asarray(msg.pose.covariance, dtype=float).reshape(6, 6)
    index = [0, 1, 2, 6, 7, 8]
    P[np.ix_(index, index)] = pose
    twist = np.asarray(msg.twist.covariance, dtype=float).reshape(6, 6)
    R = np.array(rotation_matrix(*state[6:9]))
    P[3:6, 3:6] = R @ twist[0:3, 0:3] @ R.T
    P[3:6, 9:12] = R @ twist[0:3, 3:6]
    P[9:12, 3:6] = P[3:6, 9:12].T
    P[9:12, 9:12] = twist[3:6, 3:6]
    return P


def _reference_of(msg: Any) -> np.ndarray | None:
    """The setpoint's position and velocity (NaN beyond), or None for a point-less message."""
    if not len(msg.points) or not len(msg.points[0].transforms) \
            or not len(msg.points[0].velocities):
        return None
    point = msg.points[0]
    t, v = point.transforms[0].translation, point.velocities[0].linear
    reference = np.full(12, np.nan)
    reference[0:6] = [t.x, t.y, t.z, v.x, v.y, v.z]
    return reference


def _gamma_of(msg: Any) -> np.ndarray | None:
    """γ = ω² of a four-rotor command, or None for another length."""
    if len(msg.velocity) != 4:
        return None
    return np.asarray(msg.velocity, dtype=float) ** 2


class Tick:
    """One tick's messages as recorded (CDR bytes, the first of each topic), decoded on demand.

    ``contact``: the plant's first contact with the ground since the tick before,
    (time s, world velocity m/s), :data:`NO_CONTACT` without one, ``None`` when
    the bag does not record the plant's contacts.
    """

    __slots__ = ("stamp_ns", "raw", "contact", "_store", "_decoded")

    def __init__(self, stamp_ns: int, store: Any) -> None:
        self.stamp_ns = stamp_ns
        self.raw: dict[str, tuple[str, bytes]] = {}
        self.contact: np.ndarray | None = None
        self._store = store
        self._decoded: dict[str, Any] = {}

    def _message(self, part: str) -> Any:
        msgtype, data = self.raw[part]
        return self._store.deserialize_cdr(data, msgtype)

    @property
    def time_s(self) -> float:
        return float(self.stamp_ns) * 1e-9

    @property
    def state(self) -> np.ndarray:
        if TRUTH not in self._decoded:
            self._decoded[TRUTH] = state_of(self._message(TRUTH))
        return self._decoded[TRUTH]

    @property
    def reference(self) -> np.ndarray | None:
        """(12,) with NaN beyond the position and velocity; None if missing or unusable."""
        if REFERENCE not in self._decoded:
            self._decoded[REFERENCE] = (_reference_of(self._message(REFERENCE))
                                        if REFERENCE in self.raw else None)
        return self._decoded[REFERENCE]

    @property
    def gamma(self) -> np.ndarray | None:
        if COMMAND not in self._decoded:
            self._decoded[COMMAND] = (_gamma_of(self._message(COMMAND))
                                      if COMMAND in self.raw else None)
        return self._decoded[COMMAND]

    @property
    def wind_mps(self) -> np.ndarray:
        """The true wind, zero where none was recorded."""
        if WIND not in self._decoded:
            vector = self._message(WIND).vector if WIND in self.raw else None
            self._decoded[WIND] = (np.zeros(3) if vector is None
                                   else np.array([vector.x, vector.y, vector.z]))
        return self._decoded[WIND]

    @property
    def estimate(self) -> tuple[np.ndarray, np.ndarray] | None:
        """(state, covariance) of the estimate, or None if missing."""
        if ESTIMATE not in self._decoded:
            estimate = None
            if ESTIMATE in self.raw:
                msg = self._message(ESTIMATE)
                x = state_of(msg)
                estimate = (x, covariance_of(msg, x))
            self._decoded[ESTIMATE] = estimate
        return self._decoded[ESTIMATE]


class TickAligner:
    """Groups a bag's messages, in log-time order, into ticks by header stamp, in bounded memory.

    A tick is opened by its ground truth and goes out, in the order of the
    stamps, once every expected topic has given it a message, or once
    ``window`` newer ticks are waiting behind it. Messages that come before
    their tick's ground truth wait as orphans (at most ``window`` stamps).
    The first message of each topic and stamp counts; a message for a stamp
    at or before the last tick out is a repeat and is dropped.

    Parameters
    ----------
    expected : set of str
        The parts (``TRUTH``, ``REFERENCE``, ...) the bag has messages of.
    store : rosbags Typestore
        Deserialises the CDR bytes.
    window : int
        Ticks a tick waits for its messages, ≥ 1.
    judge : callable, optional
        ``judge(part, msgtype, data)`` → (stamp, value, reason):
        :meth:`~quad_ros.run.recorded_checks.MessageJudge.tick_message`. A message
        with a reason is left out; the value of one taken is the tick's, decoded.
        Without, every message is taken and decoded when a tick reads it.
    on_skip : callable, optional
        ``on_skip(part, reason)`` for each message left out, repeats included.
    """

    def __init__(self, expected: set[str], store: Any, window: int = ALIGN_WINDOW_TICKS,
                 judge: Callable[[str, str, bytes], Verdict] | None = None,
                 on_skip: Callable[[str, str], None] | None = None) -> None:
        if window < 1:
            raise ValueError(f"window must be >= 1, got {window}")
        self.expected = frozenset(expected)
        self.window = int(window)
        self._store = store
        self._judge = judge
        self._on_skip = on_skip
        self._pending: dict[int, Tick] = {}   # ticks with ground truth, by increasing stamp
        self._orphans: dict[int, Tick] = {}   # stamps whose ground truth has not come yet
        self._last_out: int | None = None

    @property
    def retained(self) -> int:
        """Ticks held now: at most ``2 × window``."""
        return len(self._pending) + len(self._orphans)

    def _skip(self, part: str, reason: str) -> None:
        if self._on_skip is not None:
            self._on_skip(part, reason)

    def add(self, part: str, msgtype: str, data: bytes) -> Iterator[Tick]:
        """Take one message of a part; yields the ticks that are now complete or given up."""
        if self._judge is None:
            stamp, value, reason = _header_stamp(self._store, msgtype, data), None, None
        else:
            stamp, value, reason = self._judge(part, msgtype, data)
        if reason is not None:
            self._skip(part, reason)
            return
        if self._last_out is not None and stamp <= self._last_out:
            self._skip(part, REPEATED_STAMP)
            return
        if part == TRUTH:
            if stamp in self._pending:
                self._skip(part, REPEATED_STAMP)
                return
            tick = self._orphans.pop(stamp, None) or Tick(stamp, self._store)
            self._open(stamp, tick)
        else:
            tick = self._pending.get(stamp) or self._orphans.get(stamp)
            if tick is None:
                tick = self._orphans[stamp] = Tick(stamp, self._store)
                if len(self._orphans) > self.window:
                    del self._orphans[next(iter(self._orphans))]
        if part in tick.raw:
            self._skip(part, REPEATED_STAMP)
            return
        tick.raw[part] = (msgtype, bytes(data))
        if value is not None:
            tick._decoded[part] = value
        yield from self._ready()

    def _open(self, stamp: int, tick: Tick) -> None:
        """Add a tick to the pending ones, kept in stamp order: the plant's ground truth
        comes in order, a stamp out of order (an outside publisher's) is sorted in."""
        out_of_order = bool(self._pending) and stamp < next(reversed(self._pending))
        self._pending[stamp] = tick
        if out_of_order:
            self._pending = dict(sorted(self._pending.items()))

    def _ready(self) -> Iterator[Tick]:
        while self._pending:
            stamp, tick = next(iter(self._pending.items()))
            if not (tick.raw.keys() >= self.expected or len(self._pending) > self.window):
                return
            yield self._out(stamp)

    def _out(self, stamp: int) -> Tick:
        tick = self._pending.pop(stamp)
        self._last_out = stamp
        for old in [s for s in self._orphans if s <= stamp]:
            del self._orphans[old]
        return tick

    def finish(self) -> Iterator[Tick]:
        """Every tick still waiting, in order (the end of the bag)."""
        while self._pending:
            yield self._out(next(iter(self._pending)))
        self._orphans.clear()


def _header_stamp(store: Any, msgtype: str, data: bytes) -> int:
    """The header stamp of a message's CDR bytes, ns (little-endian read, else deserialised)."""
    stamp = header_stamp_ns(data)
    return _stamp_ns(store.deserialize_cdr(data, msgtype)) if stamp is None else stamp


def _vector_of(msg: Any) -> np.ndarray:
    vector = msg.vector
    return np.array([vector.x, vector.y, vector.z], dtype=float)


def _estimate_of(msg: Any) -> tuple[np.ndarray, np.ndarray]:
    x = state_of(msg)
    return x, covariance_of(msg, x)


#: Each part's value for the figures from its decoded message (see :class:`Tick`).
_VALUES = {TRUTH: state_of, REFERENCE: _reference_of, COMMAND: _gamma_of, WIND: _vector_of,
           ESTIMATE: _estimate_of, TOUCHDOWN: _vector_of}
#: The entries that must be finite, where not all are (the reference's NaN beyond).
_CHECKED = {REFERENCE: lambda reference: reference[0:6]}


def message_judge(grid: TickGrid | None) -> MessageJudge:
    """The judge of the figures' messages of a run on ``grid`` (see :mod:`.recorded_checks`)."""
    return MessageJudge(typestore(), _VALUES, grid, _CHECKED)


def read_ticks(bag_path: str | Path, namespace: str = "/quad",
               counts: dict[str, int] | None = None,
               window: int = ALIGN_WINDOW_TICKS, *, grid: TickGrid | None = None,
               skipped: SkippedMessages | None = None) -> Iterator[Tick]:
    """The complete ticks of one vehicle in a bag, in order, in one pass.

    A tick is complete with its ground truth, a reference with a point, a
    four-rotor command and, if the bag has estimates, its estimate. When the bag
    records the plant's contacts with the ground (:data:`TOUCHDOWN`), each tick
    carries the first one stamped after the tick before it and by its own stamp
    (:attr:`Tick.contact`; one that came late goes with the next tick out).
    Of each topic and stamp the first message that decodes and is finite is
    taken, and only at the ticks of ``grid``; the others are counted in
    ``skipped``.

    Parameters
    ----------
    bag_path : str or Path
    namespace : str
        The vehicle's namespace.
    counts : dict, optional
        Filled with the number of messages of every topic in the bag (repeats included).
    window : int
        See :class:`TickAligner`.
    grid : TickGrid, optional
        The run's ticks; without, stamps are not checked against them.
    skipped : SkippedMessages, optional
        Filled with the messages left out, by topic and reason.

    Raises
    ------
    BagUnreadable
        If the bag cannot be read (missing, empty, cut short, damaged): a ValueError.
    ValueError
        If the bag has no ground truth for the namespace.
    """
    topics = {part: f"{namespace}/{part}" for part in (*_PARTS, TOUCHDOWN)}
    parts = {topic: part for part, topic in topics.items() if part != TOUCHDOWN}
    touchdown = topics[TOUCHDOWN]
    counts = {} if counts is None else counts
    skipped = SkippedMessages() if skipped is None else skipped
    judge = message_judge(grid)

    def skip(part: str, reason: str) -> None:
        skipped.add(topics[part], reason)

    with open_bag(bag_path) as reader:
        expected = {parts[c.topic] for c in reader.connections
                    if c.topic in parts and c.msgcount > 0}
        if TRUTH not in expected:
            raise ValueError(f"{bag_path}: no ground truth recorded for {namespace}")
        contacts = _Contacts(judge, skip) if any(
            c.topic == touchdown for c in reader.connections) else None
        aligner = TickAligner(expected, judge.store, window, judge.tick_message, skip)
        with_estimate = ESTIMATE in expected
        for connection in reader.connections:  # a topic recorded empty counts 0, as in bag info
            counts.setdefault(connection.topic, 0)
        for connection, _, data in bag_messages(reader):
            topic = connection.topic
            counts[topic] = counts.get(topic, 0) + 1
            if topic == touchdown and contacts is not None:
                contacts.add(connection.msgtype, data)
                continue
            part = parts.get(topic)
            if part is not None:
                for tick in aligner.add(part, connection.msgtype, data):
                    if _complete(tick, with_estimate):
                        yield _with_contact(tick, contacts)
        for tick in aligner.finish():
            if _complete(tick, with_estimate):
                yield _with_contact(tick, contacts)


class _Contacts:
    """The plant's contacts read so far and not yet given to a tick (a few at most:
    each comes just before the tick that follows it), the first of each stamp."""

    def __init__(self, judge: MessageJudge, skip: Callable[[str, str], None]) -> None:
        self._judge = judge
        self._skip = skip
        self._pending: list[tuple[int, np.ndarray]] = []
        self._last_ns = -1

    def add(self, msgtype: str, data: bytes) -> None:
        stamp, velocity, reason = self._judge.instant_message(TOUCHDOWN, msgtype, data)
        if reason is None and stamp <= self._last_ns:
            reason = REPEATED_STAMP  # offered again with its tick, or out of order
        if reason is not None:
            self._skip(TOUCHDOWN, reason)
            return
        self._last_ns = stamp
        self._pending.append((stamp, np.array([stamp * 1e-9, *velocity])))

    def take(self, stamp_ns: int) -> np.ndarray:
        """The first contact stamped at or before ``stamp_ns``; those are then done."""
        due = [contact for stamp, contact in self._pending if stamp <= stamp_ns]
        if not due:
            return NO_CONTACT
        self._pending = [(stamp, c) for stamp, c in self._pending if stamp > stamp_ns]
        return due[0]


def _with_contact(tick: Tick, contacts: _Contacts | None) -> Tick:
    if contacts is not None:
        tick.contact = contacts.take(tick.stamp_ns)
    return tick


def _complete(tick: Tick, with_estimate: bool) -> bool:
    return (TRUTH in tick.raw and tick.reference is not None and tick.gamma is not None
            and (not with_estimate or ESTIMATE in tick.raw))


@dataclass
class RecordedRun(SimulationResult):
    """A run read back from its bag by :func:`read_run`.

    :meth:`metrics` gives the figures over every tick. The time series (the
    attributes of :class:`~quad_ros.core.closed_loop.SimulationResult` the
    plots read) are an evenly thinned copy: every ``stride``-th tick and the
    last, at most :data:`PLOT_TICKS`; figures computed from them would not be
    the run's.
    """

    figures: dict[str, Any] = field(default_factory=dict)
    ticks: int = 0
    stride: int = 1
    #: Every tick inside the spans asked for (``keep_s`` of :func:`read_run`), not
    #: thinned: ``time_s``, ``state``, ``estimate`` and ``covariance`` columns.
    kept: dict[str, Any] | None = None

    def flight_figures(self) -> dict[str, Any]:
        """The figures accumulated over every tick while the bag was read."""
        return dict(self.figures)


class _Thinned:
    """Every ``stride``-th tick and the latest; the stride doubles whenever ``capacity``
    ticks are held, so they stay evenly spread over the run."""

    def __init__(self, capacity: int) -> None:
        self.capacity = max(2, int(capacity))
        self.stride = 1
        self.rows: list[tuple[int, tuple]] = []  # (tick index, row)
        self._latest: tuple[int, Tick] | None = None
        self._count = 0

    def add(self, tick: Tick, with_estimate: bool) -> None:
        index = self._count
        self._count += 1
        self._latest = (index, tick)  # decoded only if it stays the last
        if index % self.stride == 0:
            self.rows.append((index, _row(tick, with_estimate)))
            if len(self.rows) >= self.capacity:
                self.rows = self.rows[::2]  # the multiples of twice the stride
                self.stride *= 2

    def series(self, with_estimate: bool) -> list[tuple]:
        rows = [row for _, row in self.rows]
        if self._latest is not None and (not self.rows or self.rows[-1][0] != self._latest[0]):
            rows.append(_row(self._latest[1], with_estimate))
        return rows


def _row(tick: Tick, with_estimate: bool, with_wind: bool = True) -> tuple:
    estimate = tick.estimate if with_estimate else None
    return (tick.time_s, tick.state, tick.reference, tick.gamma,
            tick.wind_mps if with_wind else None,
            None if estimate is None else estimate[0], None if estimate is None else estimate[1],
            tick.contact)


def read_run(bag_path: str | Path, *, scenario: str, seed: int, vehicle: VehicleParams,
             namespace: str = "/quad", wall_time_s: float = 0.0,
             plot_ticks: int = PLOT_TICKS, window: int = ALIGN_WINDOW_TICKS,
             keep_s: Sequence[tuple[float, float]] = (),
             grid: TickGrid | None = None) -> RecordedRun:
    """A run's figures over every tick, and a thinned copy of its series, in one pass of its bag.

    Memory stays bounded whatever the run's length: the aligner's window, the
    accumulators, one chunk of ticks and at most ``plot_ticks`` + 1 thinned ticks
    (``plot_ticks`` ≥ 2: the first and the last at least), plus every tick in the
    sim-time spans ``keep_s`` (``[start, end)`` pairs, s: a fault's window and the
    seconds after it, bounded by the spans, not by the run) in ``kept``.

    The figures take the messages the graph acted on (:func:`read_ticks`) at the
    ticks of ``grid``, by default those of the run's ``params.yaml`` beside the
    bag folder (:meth:`TickGrid.of_run`; stamps unchecked without one), and count
    the others (``undecodable_messages``, ``skipped_messages``).

    Raises
    ------
    BagUnreadable
        If the bag cannot be read (missing, empty, cut short, damaged): a ValueError.
    ValueError
        If the bag has no ground truth for the namespace, or no complete tick.
    """
    grid = TickGrid.of_run(bag_path) if grid is None else grid
    skipped = SkippedMessages()
    counts: dict[str, int] = {}
    accumulator: FlightMetrics | None = None
    thinned = _Thinned(plot_ticks)
    chunk: list[tuple] = []
    kept: list[tuple] = []
    spans_ns = [(round(a * 1e9), round(b * 1e9)) for a, b in keep_s]
    last_reference = None
    ticks = 0
    try:
        for tick in read_ticks(bag_path, namespace, counts, window, grid=grid,
                               skipped=skipped):
            if accumulator is None:
                with_estimate = ESTIMATE in tick.raw
                accumulator = FlightMetrics(vehicle.gamma_min, vehicle.gamma_max,
                                            estimator=with_estimate,
                                            contacts=tick.contact is not None)
            chunk.append(_row(tick, with_estimate, with_wind=False))
            if spans_ns:
                stamp_ns = round(tick.time_s * 1e9)
                if any(a <= stamp_ns < b for a, b in spans_ns):
                    kept.append(chunk[-1])
            thinned.add(tick, with_estimate)
            last_reference = tick.reference
            ticks += 1
            if len(chunk) == _CHUNK_TICKS:
                _accumulate(accumulator, chunk, with_estimate)
                chunk = []
        if accumulator is None:
            raise ValueError(f"{bag_path}: no complete tick recorded for {namespace}")
        _accumulate(accumulator, chunk, with_estimate)
        landing = last_reference[0:3].copy()
        figures = {"sim_time_s": accumulator.sim_time_s, **accumulator.figures(landing),
                   **skipped.figures()}
    finally:
        if accumulator is not None:
            accumulator.close()
    series = _columns(thinned.series(with_estimate), with_estimate)
    del series["contacts"]  # in the figures already; the plots do not draw them
    return RecordedRun(
        scenario=scenario, seed=seed, **series, vehicle=vehicle, landing_target_m=landing,
        figures=figures, ticks=ticks, stride=thinned.stride, wall_time_s=wall_time_s,
        extra={"message_counts": counts},
        kept=_columns(kept, with_estimate) if spans_ns else None)


def _accumulate(accumulator: FlightMetrics, rows: list[tuple], with_estimate: bool) -> None:
    if rows:
        columns = _columns(rows, with_estimate)
        accumulator.add(columns["time_s"], columns["state"], columns["reference"],
                        columns["gamma"], columns["estimate"], columns["covariance"],
                        columns["contacts"])


def _columns(rows: list[tuple], with_estimate: bool) -> dict[str, Any]:
    """Rows of :func:`_row` as the arrays of a ``SimulationResult``."""
    n = len(rows)
    return {
        "time_s": np.array([r[0] for r in rows], dtype=float),
        "state": np.array([r[1] for r in rows], dtype=float).reshape(n, 12),
        "reference": np.array([r[2] for r in rows], dtype=float).reshape(n, 12),
        "gamma": np.array([r[3] for r in rows], dtype=float).reshape(n, 4),
        "wind_mps": (np.array([r[4] for r in rows], dtype=float).reshape(n, 3)
                     if n == 0 or rows[0][4] is not None else np.zeros((n, 3))),
        "estimate": (np.array([r[5] for r in rows], dtype=float).reshape(n, 12)
                     if with_estimate else None),
        "covariance": (np.array([r[6] for r in rows], dtype=float).reshape(n, 12, 12)
                       if with_estimate else None),
        "contacts": (np.array([r[7] for r in rows], dtype=float).reshape(n, 4)
                     if n and rows[0][7] is not None else None),
    }


def result_from_bag(bag_path: str | Path, *, scenario: str, seed: int, vehicle: VehicleParams,
                    namespace: str = "/quad", wall_time_s: float = 0.0,
                    grid: TickGrid | None = None) -> SimulationResult:
    """Every complete tick of a run as the time series of the core loop (memory grows
    with the run: for analyses of short runs; :func:`read_run` for the figures). The
    ticks are taken as :func:`read_run` takes them, on ``grid`` as there.

    Raises
    ------
    ValueError
        If the bag cannot be read, has no ground truth for the namespace, or no
        complete tick.
    """
    counts: dict[str, int] = {}
    rows = []
    with_estimate = False
    grid = TickGrid.of_run(bag_path) if grid is None else grid
    for tick in read_ticks(bag_path, namespace, counts, grid=grid):
        with_estimate = ESTIMATE in tick.raw
        rows.append(_row(tick, with_estimate))
    if not rows:
        raise ValueError(f"{bag_path}: no complete tick recorded for {namespace}")
    series = _columns(rows, with_estimate)
    return SimulationResult(
        scenario=scenario, seed=seed, **series, vehicle=vehicle,
        landing_target_m=series["reference"][-1, 0:3].copy(), wall_time_s=wall_time_s,
        extra={"message_counts": counts})
