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

"""What a node's builder checks of each parameter, learnt by running it.

A builder (a node's pure ``build(values)``) run under
:func:`~quad_ros.core.params.getters.collect_constraints` records every getter
call; :func:`explore_builder` runs it again on the other value of each choice
or boolean it read, so that the keys of the branches it did not take get their
checks too. The nodes declare these checks to ROS as ranges
(``quad_ros.nodes.parameters``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Callable, Mapping

from quad_ros.core.params.getters import Constraint, collect_constraints


def _constraints_of_one_run(build: Callable[[dict[str, Any]], Any],
                            values: Mapping[str, Any]) -> dict[str, Constraint]:
    with collect_constraints() as found:
        build(dict(values))
    return found


def _alternatives(constraint: Constraint, current: Any) -> list[Any]:
    """The other values of a parameter that selects a branch of the builder."""
    if constraint.kind == "str" and constraint.choices:
        return [c for c in constraint.choices if c != current]
    if constraint.kind == "bool" and isinstance(current, bool):
        return [not current]
    return []


@dataclass(frozen=True)
class BuilderRuns:
    """What a builder checked in one exploration (see :func:`explore_builder`).

    Attributes
    ----------
    first : what the run on the values themselves checked, ``{key: Constraint}``.
    branches : ``{(switch key, other value): {key: Constraint}}``, what each run
        with one choice or boolean changed checked; a branch that did not build,
        or was not explored, is left out.
    switches : the choice and boolean keys the first run read, explored or not.
    """

    first: Mapping[str, Constraint]
    branches: Mapping[tuple[str, Any], Mapping[str, Constraint]]
    switches: tuple[str, ...] = ()

    def constraints(self) -> dict[str, Constraint]:
        """Every key any run checked, with the checks of all runs merged."""
        found = dict(self.first)
        for checked in self.branches.values():
            for key, constraint in checked.items():
                found[key] = found[key].merged(constraint) if key in found else constraint
        return found

    def keys_read(self, switchable: Callable[[str], bool] = lambda key: True) -> set[str]:
        """The keys read with the values, and in the branches of the switch keys for
        which ``switchable(key)`` holds (those that may change while running)."""
        read = set(self.first)
        for (switch, _), checked in self.branches.items():
            if switchable(switch):
                read |= set(checked)
        return read


def explore_builder(build: Callable[[dict[str, Any]], Any], values: Mapping[str, Any],
                    switches: Callable[[str], bool] = lambda key: True) -> BuilderRuns:
    """Run ``build`` on ``values``, then once per other choice of every choice or
    boolean parameter it read for which ``switches(key)`` holds, one at a time
    (``trajectory: circle`` reads ``circle.*``, ``method: place`` reads
    ``poles``), collecting what each run checks.

    Raises
    ------
    ParameterError
        From the first run: ``values`` themselves do not build.
    """
    first = _constraints_of_one_run(build, values)
    branches: dict[tuple[str, Any], dict[str, Constraint]] = {}
    found = tuple(key for key, c in first.items() if _alternatives(c, values.get(key)))
    for key in found:
        if not switches(key):
            continue
        for alternative in _alternatives(first[key], values.get(key)):
            try:
                branches[(key, alternative)] = _constraints_of_one_run(
                    build, {**values, key: alternative})
            except Exception:  # noqa: BLE001 (a branch that does not build tells nothing)
                continue
    return BuilderRuns(first=first, branches=branches, switches=found)


def parameter_constraints(build: Callable[[dict[str, Any]], Any], values: Mapping[str, Any],
                          *, explore: bool = True) -> dict[str, Constraint]:
    """What ``build`` checks of each parameter, learnt by running it on ``values``.

    ``build(values)`` is a node's pure builder (it calls the getters and raises
    :class:`ParameterError`). With ``explore`` (the default) the branches it did
    not take are run too (:func:`explore_builder`), so that their keys get
    their checks; with ``explore=False`` the keys of the result are exactly
    those ``build`` reads with ``values``.

    Raises
    ------
    ParameterError
        From the first run: ``values`` themselves do not build.
    """
    if not explore:
        return _constraints_of_one_run(build, values)
    return explore_builder(build, values).constraints()


def static_bounds(constraints: Mapping[str, Constraint], key: str
                  ) -> tuple[float | None, float | None]:
    """Inclusive bounds of ``key`` that hold whatever the other parameters are.

    A bound given by another parameter is replaced by that parameter's own
    fixed bound (``gradient_t2_s`` >= ``gradient_t1_s`` >= ``gradient_t0_s`` >= 0
    gives ``gradient_t2_s`` >= 0). An exclusive bound becomes the inclusive one
    at the same number: ROS ranges are inclusive, and the builder still refuses
    the boundary with its reason.
    """
    def follow(name: str, side: str, seen: frozenset[str]) -> float | None:
        constraint = constraints.get(name)
        if constraint is None or name in seen:
            return None
        fixed = getattr(constraint, side)
        other = getattr(constraint, f"{side}_key")
        through = follow(other, side, seen | {name}) if other else None
        candidates = [b for b in (fixed, through) if b is not None]
        if not candidates:
            return None
        return max(candidates) if side == "minimum" else min(candidates)

    return follow(key, "minimum", frozenset()), follow(key, "maximum", frozenset())


def constraint_text(constraint: Constraint) -> str:
    """What a ROS range cannot say of a constraint, in words (``additional_constraints``):
    exclusive bounds, bounds given by other parameters, choices, vector lengths
    and element bounds. Empty when the range says it all."""
    c = constraint
    parts: list[str] = []
    if c.choices:
        parts.append("one of: " + ", ".join(c.choices))
    if c.kind == "vector":
        size = f"{c.length} numbers" if c.length is not None else "a list of numbers"
        bounds = []
        if c.minimum is not None:
            bounds.append(f"{'>' if c.exclusive_minimum else '>='} {c.minimum:g}")
        if c.maximum is not None:
            bounds.append(f"<= {c.maximum:g}")
        parts.append(size + (", each " + " and ".join(bounds) if bounds else ""))
    elif c.exclusive_minimum and c.minimum is not None:
        parts.append(f"> {c.minimum:g}")
    if c.minimum_key:
        parts.append(f"{'>' if c.minimum_key_exclusive else '>='} {c.minimum_key}")
    if c.maximum_key:
        parts.append(f"<= {c.maximum_key}")
    return "; ".join(parts)
