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


"""Which recorded messages a run's figures take: the ones its graph acted on.

A bag may hold more than the graph's own messages: bytes that do not decode
(a truncated message, a sequence length of 2³² − 1), a second message for a
stamp from an outside publisher, stamps that are no tick of the run, NaNs.
Every node of the graph drops those, or acts on the first message of each
stamp only (:mod:`quad_ros.nodes.lockstep`); the figures do the same, and
count what they leave out, by topic, in ``metrics.json``:

- ``undecodable_messages`` ``{topic: n}``: bytes that are no message of the
  topic's type;
- ``skipped_messages`` ``{topic: {reason: n}}``, the reasons being
  :data:`REPEATED_STAMP` (a stamp its topic gave already: a tick offered again,
  or a second publisher), :data:`OFF_TICK_GRID`, :data:`OUTSIDE_RUN`,
  :data:`NON_FINITE` and :data:`MALFORMED` (decodes, but is no message the
  graph sends: a reference without a point, a command not of four rotors).

Only the topics the figures read are checked (ground truth, reference,
command, wind, estimate, touchdown): the sensors' messages go into no figure.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from quad_ros.core.params.files import load_parameter_file, node_parameters
from quad_ros.core.timing import tick_stamp_ns, tick_timing

#: Why a message was left out of the figures (the keys of ``skipped_messages``).
UNDECODABLE = "undecodable"
REPEATED_STAMP = "repeated_stamp"
OFF_TICK_GRID = "off_tick_grid"
OUTSIDE_RUN = "outside_run"
NON_FINITE = "non_finite"
MALFORMED = "malformed"

#: What converting a decoded message to the figures' values may raise for a message
#: that is no graph's (a field of another type, a zero-length quaternion).
_CONVERSION_ERRORS = (ValueError, ArithmeticError, AttributeError, IndexError, TypeError)


@dataclass(frozen=True)
class TickGrid:
    """The stamps of a run's ticks: ``tick_stamp_ns(k, steps_per_tick, physics_dt_s)``
    for k = 0 up to the final tick (stamped ``final_ns``; ``None`` when unknown)."""

    steps_per_tick: int
    physics_dt_s: float
    final_ns: int | None = None

    @classmethod
    def from_sections(cls, sections: Mapping[str, Mapping[str, Any]]) -> TickGrid:
        """The grid of a run's parameters (its ``params.yaml``), as the plant stamps it.

        Raises
        ------
        ParameterError
            If the rates are missing or do not divide.
        """
        plant = node_parameters(sections, "plant")
        steps, dt = tick_timing(plant)
        duration_s = float(plant.get("scenario.duration_s") or 0.0)
        final_ns = None
        if duration_s > 0.0:  # as RunPlan.ticks counts them
            final_ns = tick_stamp_ns(int(round(duration_s / (steps * dt))), steps, dt)
        return cls(steps, dt, final_ns)

    @classmethod
    def of_run(cls, bag_path: str | Path) -> TickGrid | None:
        """The grid of the run whose folder holds the bag (its ``params.yaml`` beside
        ``bag/``), or ``None`` without a readable one."""
        params = Path(bag_path).parent / "params.yaml"
        if not params.is_file():
            return None
        try:
            return cls.from_sections(load_parameter_file(params))
        except (ValueError, OSError):  # ParameterError is a ValueError
            return None

    @property
    def period_ns(self) -> float:
        return self.steps_per_tick * self.physics_dt_s * 1e9

    def within(self, stamp_ns: int) -> bool:
        """Whether ``stamp_ns`` lies between the first tick and the final one."""
        return stamp_ns >= 0 and (self.final_ns is None or stamp_ns <= self.final_ns)

    def reason(self, stamp_ns: int) -> str | None:
        """Why a per-tick message stamped ``stamp_ns`` is no tick's, or ``None``."""
        if not self.within(stamp_ns):
            return OUTSIDE_RUN
        tick = round(stamp_ns / (self.steps_per_tick * self.physics_dt_s * 1e9))
        if tick_stamp_ns(tick, self.steps_per_tick, self.physics_dt_s) != stamp_ns:
            return OFF_TICK_GRID
        return None


class SkippedMessages:
    """The messages left out of the figures, by topic and reason."""

    def __init__(self) -> None:
        self.undecodable: dict[str, int] = {}
        self.skipped: dict[str, dict[str, int]] = {}

    def add(self, topic: str, reason: str) -> None:
        if reason == UNDECODABLE:
            self.undecodable[topic] = self.undecodable.get(topic, 0) + 1
        else:
            reasons = self.skipped.setdefault(topic, {})
            reasons[reason] = reasons.get(reason, 0) + 1

    def figures(self) -> dict[str, Any]:
        """``undecodable_messages`` and ``skipped_messages`` of ``metrics.json``."""
        return {"undecodable_messages": dict(sorted(self.undecodable.items())),
                "skipped_messages": {topic: dict(sorted(reasons.items()))
                                     for topic, reasons in sorted(self.skipped.items())}}


#: A verdict on one message: (its header stamp, ns; its value for the figures;
#: why it is left out, or None). Stamp and value are None when it is left out.
Verdict = tuple[int | None, Any, str | None]


def _stamp_ns(msg: Any) -> int:
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def _all_finite(value: Any) -> bool:
    if isinstance(value, tuple):
        return all(map(_all_finite, value))
    return bool(np.isfinite(value).all())


class MessageJudge:
    """Decodes each message of the figures' topics and says whether the graph could
    have sent it, and acted on it.

    Parameters
    ----------
    store : rosbags Typestore
    values : {part: callable}
        Each part's value for the figures from its decoded message (``None`` for a
        malformed one); the finite entries of it are checked, see ``checked``.
    grid : TickGrid, optional
        The run's ticks; without, stamps are not checked.
    checked : {part: callable}, optional
        The entries of a part's value that must be finite (all by default).
    """

    def __init__(self, store: Any, values: Mapping[str, Callable[[Any], Any]],
                 grid: TickGrid | None = None,
                 checked: Mapping[str, Callable[[Any], Any]] | None = None) -> None:
        self.store = store
        self._values = dict(values)
        self._checked = dict(checked or {})
        self.grid = grid

    def _decoded(self, part: str, msgtype: str, data: bytes) -> Verdict:
        try:
            msg = self.store.deserialize_cdr(data, msgtype)
        except Exception:  # noqa: BLE001  (arbitrary bytes fail the decoder in ways that
            # are no closed list: SerdeError mostly, struct's and numpy's errors too)
            return None, None, UNDECODABLE
        try:
            value = self._values[part](msg)
            stamp = _stamp_ns(msg)
        except _CONVERSION_ERRORS:
            return None, None, MALFORMED
        if value is None:
            return None, None, MALFORMED
        check = self._checked.get(part)
        if not _all_finite(value if check is None else check(value)):
            return None, None, NON_FINITE
        return stamp, value, None

    def tick_message(self, part: str, msgtype: str, data: bytes) -> Verdict:
        """The verdict on a message of a per-tick topic (stamped with its tick)."""
        stamp, value, reason = self._decoded(part, msgtype, data)
        if reason is None and self.grid is not None:
            reason = self.grid.reason(stamp)
        return (None, None, reason) if reason else (stamp, value, None)

    def instant_message(self, part: str, msgtype: str, data: bytes) -> Verdict:
        """The verdict on a message stamped with an instant of its own (a contact
        with the ground): within the run, on no grid."""
        stamp, value, reason = self._decoded(part, msgtype, data)
        if reason is None and self.grid is not None and not self.grid.within(stamp):
            reason = OUTSIDE_RUN
        return (None, None, reason) if reason else (stamp, value, None)
