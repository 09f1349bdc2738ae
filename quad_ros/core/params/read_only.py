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

"""The parameters a node refuses to change while it runs, and why."""

from __future__ import annotations

from fnmatch import fnmatchcase
from functools import cache

from quad_ros.core import sensors



#: The parameters a node refuses to change while it runs, with the reason, as
#: case-sensitive ``fnmatch`` patterns on the dotted name. The rule lives here,
#: once, rather than as a marker in the YAML comments: it must hold whatever
#: file a node is started with (overlays, a user's ``--params-file``), a pattern
#: covers keys a profile adds later (any ``*_rate_hz``), and a test reads it; a
#: marker in a comment would be lost by an edit without anything noticing.
#: Every other parameter is writable, and a change takes effect (a node also
#: refuses changes to the keys its builder does not read: see
#: ``quad_ros.nodes.parameters``).
READ_ONLY_KEYS: tuple[tuple[str, str], ...] = (
    # The graph's structure: which nodes run, what they exchange, and when.
    ("*_rate_hz", "a rate fixes the tick and the sample schedules set up at start"),
    ("model", "the plant's dynamics are chosen once, at start"),
    ("filter", "the estimator's filter is chosen once, at start"),
    ("law", "the controller's law is chosen once, at start"),
    ("feedback", "it decides at start which nodes run (the estimator's or not) and what "
                 "the lockstep waits for"),
    ("lockstep", "the plant's pacing and what it waits for are set up at start"),
    ("clock", "who publishes /clock is settled when the graph starts"),
    ("trajectory", "the path kind is fixed for the run: its duration and landing point "
                   "follow from it"),
    ("run_seed", "every random stream is seeded once, at start, so that a run repeats"),
    ("initial_state", "the start state is used once, when the run starts"),
    ("scenario.*", "the scenario (its name, length and nodes) is fixed for the run"),
    ("vehicles", "the vehicles on the shared clock are fixed when the graph starts"),
    ("use_sim_time", "every node follows /clock for the whole run"),
    # Used once, at start: a later change could not take effect.
    ("seed", "the sensor's random stream is seeded once, at start, and carries on"),
    ("initial_sigma.*", "the prior is used once, when the filter starts"),
    ("map_datum.*", "the map frame's origin: the GPS and the estimator must agree on it "
                    "for the whole run"),
    ("autostart", "the run starts once"),
    ("vehicle_spacing_m", "the bringup places the vehicles once, at start"),
)


@cache
def fusion_switches() -> dict[str, str]:
    """The estimator's booleans that switch a sensor's fusion channel on
    (``use_specific_force`` …), from the sensors' specifications, with the reason each
    is read-only: the estimator's subscriptions and schedule follow from them."""
    return {channel.enabled_by: f"it decides at start whether the estimator fuses the "
                                f"{channel.label}, so what it subscribes to and waits for"
            for spec in sensors.specs() for channel in spec.channels if channel.enabled_by}


def read_only_reason(key: str) -> str | None:
    """Why ``key`` is read-only while running (:data:`READ_ONLY_KEYS`, or a fusion
    switch of :func:`fusion_switches`), or ``None``."""
    reason = next((reason for pattern, reason in READ_ONLY_KEYS if fnmatchcase(key, pattern)),
                  None)
    return reason if reason is not None else fusion_switches().get(key)
