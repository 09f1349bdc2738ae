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

"""Sim time in whole nanoseconds: the ticks of the lockstep and the contacts between them.

The plant stamps its ticks and contacts with these, and every node that
expects a tick computes its stamp with them, so the integers agree exactly.
"""

from __future__ import annotations

from typing import Any, Mapping

from quad_ros.core.params.getters import ParameterError, get_positive


def control_ratio(physics_rate_hz: float, control_rate_hz: float) -> int:
    """Physics steps per control period; the rates must divide exactly."""
    ratio = physics_rate_hz / control_rate_hz
    if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
        raise ParameterError(
            f"parameter 'physics_rate_hz' = {physics_rate_hz} must be a whole multiple of "
            f"'control_rate_hz' = {control_rate_hz}")
    return int(round(ratio))


def tick_stamp_ns(tick: int, steps_per_tick: int, physics_dt_s: float) -> int:
    """Sim time of lockstep tick ``tick`` in whole nanoseconds: ``tick`` control
    periods of ``steps_per_tick`` physics steps of ``physics_dt_s``. The plant
    stamps its ticks with it and the nodes that expect ticks compute them with it,
    so the integers agree exactly."""
    return int(round(tick * steps_per_tick * physics_dt_s * 1e9))


def contact_stamp_ns(time_s: float, tick_ns: int) -> int:
    """The stamp of a contact with the ground at ``time_s`` (s), reported with the
    tick stamped ``tick_ns`` that follows it: whole nanoseconds, never after that tick.
    The plant stamps its touchdowns with it, the no-ROS loop its contacts."""
    return min(int(round(time_s * 1e9)), tick_ns)


def tick_timing(values: Mapping[str, Any]) -> tuple[int, float]:
    """(physics steps per control tick, physics step in s)."""
    physics_rate = get_positive(values, "physics_rate_hz")
    return (control_ratio(physics_rate, get_positive(values, "control_rate_hz")),
            1.0 / physics_rate)
