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

"""Upper bounds of the rates and counts, which the builders leave open."""

from __future__ import annotations

from typing import Any, Callable, Mapping

from quad_ros.core import sensors
from quad_ros.core.params.getters import ParameterError, get_float


#: Fastest physics step rate the plant runs, Hz: one RK4 step of the 12-state
#: model takes some microseconds in Python, so 10 kHz still runs near real time.
MAX_PHYSICS_RATE_HZ = 10_000.0
#: Most laps a path may fly: the reference publishes the whole planned path at
#: start (one pose every PATH_STEP_S), which stays a small message up to here.
MAX_LAPS = 100.0
#: Most vehicles on one clock: each adds a plant, sensors, an estimator, a
#: controller and a reference that the lockstep clock waits for every tick.
MAX_VEHICLES = 32

#: Count parameters and what bounds them (checked when present in ``values``).
_LAP_KEYS = ("mission.circle_laps", "circle.laps")


def _bounded(reason: str, getter: Callable[..., Any], values: Mapping[str, Any], key: str,
             **bounds: Any) -> Any:
    try:
        return getter(values, key, **bounds)
    except ParameterError as error:
        if "must be <=" in str(error):
            raise ParameterError(f"{error}: {reason}") from None
        raise


def check_limits(values: Mapping[str, Any]) -> None:
    """Upper bounds of the rates and counts, which the builders leave open.

    Of the keys present in ``values`` (every node has the shared rates):
    ``physics_rate_hz`` <= :data:`MAX_PHYSICS_RATE_HZ`; ``control_rate_hz`` <=
    ``physics_rate_hz``; every sensor's ``<sensor>_rate_hz`` <= ``control_rate_hz``;
    ``mission.circle_laps``, ``circle.laps`` <= :data:`MAX_LAPS`; at most
    :data:`MAX_VEHICLES` entries in ``vehicles``.
    Each bound is read through a getter, so :func:`parameter_constraints` of a
    builder that calls this (see ``quad_ros.nodes.parameters``) declares it.

    Raises
    ------
    ParameterError
        One line naming the key, the bound and why there is one.
    """
    positive = {"minimum": 0.0, "exclusive_minimum": True}
    physics = control = None
    if "physics_rate_hz" in values:
        physics = _bounded(
            f"the plant integrates at most {MAX_PHYSICS_RATE_HZ:g} steps per second",
            get_float, values, "physics_rate_hz", maximum=MAX_PHYSICS_RATE_HZ, **positive)
    if "control_rate_hz" in values:
        control = _bounded(
            "a control tick is a whole number of physics steps (physics_rate_hz)",
            get_float, values, "control_rate_hz", maximum=physics, **positive)
    for sensor in sensors.NAMES:
        if f"{sensor}_rate_hz" in values:
            _bounded(f"the {sensor} samples the state the plant publishes once a control tick "
                     "(control_rate_hz)",
                     get_float, values, f"{sensor}_rate_hz", maximum=control, **positive)
    for key in _LAP_KEYS:
        if key in values:
            _bounded("the reference publishes the whole planned path at start", get_float,
                     values, key, maximum=MAX_LAPS, **positive)
    vehicles = values.get("vehicles")
    if isinstance(vehicles, (list, tuple)) and len(vehicles) > MAX_VEHICLES:
        raise ParameterError(
            f"parameter 'vehicles' names {len(vehicles)} vehicles, at most {MAX_VEHICLES}: "
            "the lockstep clock waits for every one of them each tick")
