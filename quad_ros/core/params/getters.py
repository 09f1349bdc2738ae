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

"""Validated getters of flat parameter values, and what they check.

Each getter reads one dotted key (``vehicle.mass_kg``) of a node's flat
parameters, checks its type and range and raises :class:`ParameterError` with
one line naming the key. Run under :func:`collect_constraints`, the getters
also record what they check (:class:`Constraint`): the ranges a node declares
to ROS are the ones its builder already checks, so the validation code stays
the one place a range is written.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from typing import Any, Iterator, Mapping, Sequence


#: Longest list a parameter may hold: the longest of config/default.yaml hold 12
#: numbers (a state, a diagonal); a parameter file or value longer than this is
#: refused before it is read further.
MAX_ARRAY_ELEMENTS = 10_000


class ParameterError(ValueError):
    """A parameter is missing, of the wrong type, non-finite or out of range.

    The message is one line and names the key.
    """


@dataclass(frozen=True)
class Constraint:
    """What the getters check of one parameter, as recorded by :func:`collect_constraints`.

    Attributes
    ----------
    key : the dotted parameter name.
    kind : ``float``, ``int``, ``bool``, ``str`` or ``vector`` (a list of numbers).
    minimum, maximum : fixed bounds (of each element, for a vector), or ``None``.
    exclusive_minimum : whether ``minimum`` itself is refused.
    choices : the accepted strings, or ``None``.
    length : the number of elements of a vector, or ``None`` (any).
    minimum_key, maximum_key : a bound given by another parameter's value
        (``vehicle.gamma_max`` > ``vehicle.gamma_min``), or ``None``.
    minimum_key_exclusive : whether the value of ``minimum_key`` itself is refused.
    """

    key: str
    kind: str
    minimum: float | None = None
    maximum: float | None = None
    exclusive_minimum: bool = False
    choices: tuple[str, ...] | None = None
    length: int | None = None
    minimum_key: str | None = None
    minimum_key_exclusive: bool = False
    maximum_key: str | None = None

    def merged(self, other: "Constraint") -> "Constraint":
        """Both checks at once (a key read twice, or by two builders): the tighter bounds."""
        minimum, exclusive = self.minimum, self.exclusive_minimum
        if other.minimum is not None:
            if minimum is None or other.minimum > minimum:
                minimum, exclusive = other.minimum, other.exclusive_minimum
            elif other.minimum == minimum:
                exclusive = exclusive or other.exclusive_minimum
        maxima = [m for m in (self.maximum, other.maximum) if m is not None]
        choices = self.choices if other.choices is None else (
            other.choices if self.choices is None
            else tuple(c for c in self.choices if c in other.choices))
        return Constraint(
            key=self.key, kind=self.kind, minimum=minimum, maximum=min(maxima) if maxima else None,
            exclusive_minimum=exclusive, choices=choices,
            length=self.length if self.length is not None else other.length,
            minimum_key=self.minimum_key or other.minimum_key,
            minimum_key_exclusive=self.minimum_key_exclusive or other.minimum_key_exclusive,
            maximum_key=self.maximum_key or other.maximum_key)


_COLLECTING: ContextVar[dict[str, Constraint] | None] = ContextVar("quad_ros_constraints",
                                                                  default=None)


class _TracedFloat(float):
    """A value a getter returned while constraints are collected. It remembers its
    key, so that a bound given as another parameter's value (``minimum=gamma_min``)
    is recorded as that parameter, not as the number it happened to hold."""

    key = ""


class _TracedInt(int):
    """See :class:`_TracedFloat`."""

    key = ""


def _traced(value: Any, key: str) -> Any:
    if _COLLECTING.get() is None:
        return value
    traced = (_TracedInt if isinstance(value, int) else _TracedFloat)(value)
    traced.key = key
    return traced


def _bound(bound: Any) -> tuple[Any, str | None]:
    """(fixed bound, None) or (None, the key whose value the bound is)."""
    if isinstance(bound, (_TracedFloat, _TracedInt)):
        return None, bound.key
    return bound, None


def _record(key: str, kind: str, *, minimum: Any = None, maximum: Any = None,
            exclusive_minimum: bool = False, choices: Sequence[str] | None = None,
            length: int | None = None) -> None:
    found = _COLLECTING.get()
    if found is None:
        return
    low, low_key = _bound(minimum)
    high, high_key = _bound(maximum)
    constraint = Constraint(
        key=key, kind=kind, minimum=low, maximum=high,
        exclusive_minimum=exclusive_minimum and low is not None,
        choices=tuple(choices) if choices is not None else None, length=length,
        minimum_key=low_key, minimum_key_exclusive=exclusive_minimum and low_key is not None,
        maximum_key=high_key)
    found[key] = found[key].merged(constraint) if key in found else constraint


@contextmanager
def collect_constraints() -> Iterator[dict[str, Constraint]]:
    """Record what every getter call checks until the block ends.

    Yields the ``{key: Constraint}`` mapping, filled as the getters run. Inside
    the block the getters validate as always; the numbers they return carry
    their key (a ``float``/``int`` subclass), so pass a parameter's value itself
    as another's bound for the dependency to be seen (``minimum=t0``; a bound
    computed from it, ``t0 + 1``, is recorded as a fixed number).
    """
    found: dict[str, Constraint] = {}
    token = _COLLECTING.set(found)
    try:
        yield found
    finally:
        _COLLECTING.reset(token)


def _lookup(values: Mapping[str, Any], key: str) -> Any:
    if key not in values:
        raise ParameterError(f"parameter '{key}' is missing")
    return values[key]


def _check_range(key: str, number: float, minimum: float | None, maximum: float | None,
                 exclusive_minimum: bool) -> None:
    if minimum is not None:
        if exclusive_minimum and not number > minimum:
            raise ParameterError(f"parameter '{key}' = {number} must be > {minimum}")
        if not exclusive_minimum and not number >= minimum:
            raise ParameterError(f"parameter '{key}' = {number} must be >= {minimum}")
    if maximum is not None and not number <= maximum:
        raise ParameterError(f"parameter '{key}' = {number} must be <= {maximum}")


def get_float(values: Mapping[str, Any], key: str, *, minimum: float | None = None,
              maximum: float | None = None, exclusive_minimum: bool = False) -> float:
    """A finite real number, optionally bounded."""
    _record(key, "float", minimum=minimum, maximum=maximum, exclusive_minimum=exclusive_minimum)
    raw = _lookup(values, key)
    if isinstance(raw, bool) or not isinstance(raw, (int, float)):
        raise ParameterError(f"parameter '{key}' must be a number, got {raw!r}")
    number = float(raw)
    if not math.isfinite(number):
        raise ParameterError(f"parameter '{key}' must be finite, got {raw!r}")
    _check_range(key, number, minimum, maximum, exclusive_minimum)
    return _traced(number, key)


def get_positive(values: Mapping[str, Any], key: str, *, maximum: float | None = None) -> float:
    """A finite number strictly greater than zero."""
    return get_float(values, key, minimum=0.0, maximum=maximum, exclusive_minimum=True)


def get_int(values: Mapping[str, Any], key: str, *, minimum: int | None = None,
            maximum: int | None = None) -> int:
    """An integer, optionally bounded."""
    _record(key, "int", minimum=minimum, maximum=maximum)
    raw = _lookup(values, key)
    if isinstance(raw, bool) or not isinstance(raw, int):
        raise ParameterError(f"parameter '{key}' must be an integer, got {raw!r}")
    _check_range(key, raw, minimum, maximum, False)
    return _traced(int(raw), key)


def get_bool(values: Mapping[str, Any], key: str) -> bool:
    """A boolean (YAML ``true``/``false``)."""
    _record(key, "bool")
    raw = _lookup(values, key)
    if not isinstance(raw, bool):
        raise ParameterError(f"parameter '{key}' must be true or false, got {raw!r}")
    return raw


def get_str(values: Mapping[str, Any], key: str, *, choices: Sequence[str] | None = None) -> str:
    """A string, optionally one of ``choices``."""
    _record(key, "str", choices=choices)
    raw = _lookup(values, key)
    if not isinstance(raw, str):
        raise ParameterError(f"parameter '{key}' must be a string, got {raw!r}")
    if choices is not None and raw not in choices:
        raise ParameterError(f"parameter '{key}' = '{raw}' must be one of {', '.join(choices)}")
    return raw


def get_vector(values: Mapping[str, Any], key: str, length: int | None = None, *,
               minimum: float | None = None, maximum: float | None = None,
               exclusive_minimum: bool = False) -> tuple[float, ...]:
    """A list of finite numbers of the given length (any length if ``None``)."""
    _record(key, "vector", minimum=minimum, maximum=maximum, exclusive_minimum=exclusive_minimum,
            length=length)
    raw = _lookup(values, key)
    if isinstance(raw, (str, bytes)) or not isinstance(raw, Sequence):
        raise ParameterError(f"parameter '{key}' must be a list of numbers, got {raw!r}")
    if length is not None and len(raw) != length:
        raise ParameterError(f"parameter '{key}' must have {length} elements, got {len(raw)}")
    if len(raw) > MAX_ARRAY_ELEMENTS:  # set at run time: refused before it is walked
        raise ParameterError(f"parameter '{key}' has {len(raw)} elements, at most "
                             f"{MAX_ARRAY_ELEMENTS}")
    numbers = []
    for index, item in enumerate(raw):
        if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
            raise ParameterError(
                f"parameter '{key}[{index}]' must be a finite number, got {item!r}")
        _check_range(f"{key}[{index}]", float(item), minimum, maximum, exclusive_minimum)
        numbers.append(float(item))
    return tuple(numbers)
