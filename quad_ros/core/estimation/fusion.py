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

"""The measurements of one tick fused into the filter: in one order, checked, gated, counted.

:class:`TickFusion` is what the estimator fuses, read once from its
parameters: every sensor of the catalog (:data:`quad_ros.core.sensors.NAMES`,
in that order) with the channels its parameters switch on (``use_*``), each
with its gate (``innovation_gate.*`` at the channel's degrees of freedom).
:meth:`TickFusion.fuse` takes the samples of one tick and runs each channel's
``fuse`` (its checks, then the filter's update) in that order; the estimator
node calls it on the samples of each tick's messages, the no-ROS loop on the
sensors' samples, so both fuse and reject exactly the same measurements.
What it returns says, per update, what happened and its NIS; a channel that
raises (a bug, or a hostile value nothing foresaw) is :data:`ERROR` and the
tick goes on without it. The one thing it remembers from tick to tick is how
long each channel has gone without a measurement fused: a filter that has
refused one for ``reset_timeout_s`` forgets the states it reads when it refuses
the next, and fuses it again (:mod:`quad_ros.core.estimation.lockout`); that
update says so (``reset``).

Counts (:func:`tally`): ``<channel>_accepted``, ``<channel>_rejected`` and
``<channel>_rejected_<reason>``, the reasons those of
:mod:`quad_ros.core.sensors.checks`; ``<channel>_resets``, from the first reset on.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping, MutableMapping, Sequence

from quad_ros.core import sensors
from quad_ros.core.estimation.gates import ACCEPTED, INNOVATION, gate_from_params
from quad_ros.core.estimation.lockout import FORGETS, Lockout, resets_key
from quad_ros.core.geodesy import GeodeticDatum
from quad_ros.core.params.getters import get_bool
from quad_ros.core.sensors.checks import ERROR
from quad_ros.core.sensors.spec import Channel, Fusion, SensorSpec

#: Outcomes after which the filter's ``last_nis`` is that update's: it computed the
#: innovation (and fused it, or refused it at the gate).
WITH_NIS = (ACCEPTED, INNOVATION)


@dataclass(frozen=True)
class FusedChannel:
    """A channel the estimator fuses, and the largest NIS its gate passes."""

    channel: Channel
    gate: float


@dataclass(frozen=True)
class Update:
    """What one channel's update of a tick did.

    Attributes
    ----------
    sensor : the sensor's name.
    channel : its :class:`~quad_ros.core.sensors.spec.Channel`.
    outcome : ``accepted``, or the reason it was not fused.
    nis : the update's normalised innovation squared, when the filter computed it.
    gate : the largest NIS the gate passes.
    error : the exception a channel raised (outcome :data:`ERROR`), else ``None``.
    reset : the measurement was refused after the channel's reset timeout, the
        filter forgot the states it reads and fused it again (outcome and NIS are
        that second try's; :mod:`quad_ros.core.estimation.lockout`).
    """

    sensor: str
    channel: Channel
    outcome: str
    nis: float | None
    gate: float
    error: Exception | None = None
    reset: bool = False


class TickFusion:
    """What the estimator fuses and in which order, from its parameters.

    Parameters
    ----------
    values : mapping
        The estimator's flat parameters: ``innovation_gate.*`` (every channel's,
        in standard deviations), the booleans that switch channels on and what
        the resets need (:class:`~quad_ros.core.estimation.lockout.Lockout`).

    Raises
    ------
    ParameterError
        Naming the key that is missing or out of range.
    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        plan = []
        for spec in sensors.specs():
            fused = []
            for channel in spec.channels:
                # Every channel's gate is checked, fused or not: it may be switched on.
                gate = gate_from_params(values, channel.gate_key, channel.dof)
                if channel.enabled_by is None or get_bool(values, channel.enabled_by):
                    fused.append(FusedChannel(channel, gate))
            if fused:
                plan.append((spec, tuple(fused)))
        self.plan: tuple[tuple[SensorSpec, tuple[FusedChannel, ...]], ...] = tuple(plan)
        #: How long each channel with a reset has gone unfused (the one thing the
        #: fusion remembers from tick to tick).
        self.lockouts = {item.channel.name: Lockout(values, spec.name, item.channel.name)
                         for spec, fused in plan for item in fused
                         if item.channel.name in FORGETS}

    @property
    def sensors(self) -> tuple[SensorSpec, ...]:
        """The sensors fused, in the order they are fused."""
        return tuple(spec for spec, _ in self.plan)

    def channels_of(self, sensor: str) -> tuple[FusedChannel, ...]:
        """The channels fused from the samples of ``sensor`` (none if it is not fused)."""
        return next((fused for spec, fused in self.plan if spec.name == sensor), ())

    def new_counts(self) -> dict[str, int]:
        """Zero ``<channel>_accepted`` and ``<channel>_rejected`` for every channel fused."""
        return {f"{item.channel.name}_{what}": 0 for _, fused in self.plan for item in fused
                for what in ("accepted", "rejected")}

    def fuse(self, kalman: Any, samples: Mapping[str, Any], gamma: Sequence[float] | None,
             datum: GeodeticDatum) -> list[Update]:
        """Fuse the samples of one tick (``{sensor: sample}``, the sensors that sampled)
        in order; ``gamma`` is the command applied since the last tick (``None``
        before the first). Returns what each update did."""
        updates = []
        for spec, fused in self.plan:
            sample = samples.get(spec.name)
            if sample is None:
                continue
            for item in fused:
                channel = item.channel
                if channel.needs_command and gamma is None:
                    continue
                error, reset = None, False
                try:
                    fusion = Fusion(item.gate, gamma, datum)
                    outcome = channel.fuse(kalman, sample, fusion)
                    lockout = self.lockouts.get(channel.name)
                    if lockout is not None and lockout.due(outcome):
                        # Refused for too long: the filter is more likely wrong than
                        # the sensor. It forgets what it thought and tries again.
                        lockout.reset(kalman)
                        outcome = channel.fuse(kalman, sample, fusion)
                        reset = True
                except Exception as caught:  # noqa: BLE001 - no input may stall the graph
                    outcome, error = ERROR, caught
                nis = kalman.last_nis if outcome in WITH_NIS else None
                updates.append(Update(spec.name, channel, outcome, nis, item.gate, error, reset))
        return updates


def tally(counts: MutableMapping[str, int], channel: str, outcome: str) -> None:
    """Count one update of ``channel``: accepted, or rejected and why."""
    if outcome == ACCEPTED:
        key = f"{channel}_accepted"
        counts[key] = counts.get(key, 0) + 1
        return
    for key in (f"{channel}_rejected", f"{channel}_rejected_{outcome}"):
        counts[key] = counts.get(key, 0) + 1


def tally_reset(counts: MutableMapping[str, int], channel: str) -> int:
    """Count one reset of ``channel`` (:mod:`quad_ros.core.estimation.lockout`); how many so far."""
    key = resets_key(channel)
    counts[key] = counts.get(key, 0) + 1
    return counts[key]
