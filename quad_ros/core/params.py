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

"""Parameters: reading the ROS parameter YAML in ``config/`` and validating values.

The YAML files are ordinary ROS 2 parameter files (``--ros-args --params-file``):
values shared by every node sit under ``/**``, values of one node under
``/**/<node>``. The core reads the same files, so each value has one source of
truth. Nested keys are flattened with dots, as rclpy does (``vehicle.mass_kg``).

What a node declares to ROS comes from here too, each fact from where it
already lives: a parameter's description is its comment in the YAML
(:func:`parameter_comments`), its range is what the getters check when the
node's builder runs (:func:`parameter_constraints`, plus :func:`check_limits`
for the upper bounds of rates and counts), and whether it is read-only while
running is one table (:data:`READ_ONLY_KEYS`). :func:`check_known_keys` refuses
a file's keys that the default profile does not have.
"""

from __future__ import annotations

import difflib
import math
import re
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from fnmatch import fnmatchcase
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterator, Mapping, Sequence

import yaml

#: Folder holding the parameter files shipped with the package.
CONFIG_DIR = Path(__file__).resolve().parent.parent.parent / "config"


class ParameterError(ValueError):
    """A parameter is missing, of the wrong type, non-finite or out of range.

    The message is one line and names the key.
    """


def config_path(name: str) -> Path:
    """Path of a shipped configuration file (``default`` or ``seed`` profile, or a file
    name: a parameter file, or the middleware profile ``fastdds_discovery.xml``).

    Looks beside the source tree first, then in the share folder of the prefix
    the package is installed in, then in the interpreter's.
    """
    file_name = name if Path(name).suffix in (".yaml", ".xml") else f"{name}.yaml"
    candidates = [CONFIG_DIR / file_name]
    # Installed: <prefix>/lib/pythonX.Y/site-packages/quad_ros/core/params.py next to
    # <prefix>/share/quad_ros/config/ (a colcon install prefix or a venv).
    here = Path(__file__).resolve()
    if len(here.parents) > 5:
        candidates.append(here.parents[5] / "share" / "quad_ros" / "config" / file_name)
    import sys  # noqa: PLC0415

    candidates.append(Path(sys.prefix) / "share" / "quad_ros" / "config" / file_name)
    for path in candidates:
        if path.is_file():
            return path
    raise ParameterError(f"parameter file '{file_name}' not found in {CONFIG_DIR}")


def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Flatten nested mappings into dotted keys, as rclpy names nested parameters."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, name + "."))
        else:
            flat[name] = value
    return flat


_FLOAT_TAG = "tag:yaml.org,2002:float"
_TIMESTAMP_TAG = "tag:yaml.org,2002:timestamp"

#: A plain scalar that ROS's parameter parser (rcl_yaml_param_parser, strtod)
#: reads as a double: digits with a dot, an exponent, or both (``1.0``, ``.5``,
#: ``1e12``, ``5e-1``, ``-2E+3``, ``1.0e12``), and ``.inf`` / ``.nan``.
_ROS_FLOAT = re.compile(r"""^(?:[-+]?(?:[0-9]+\.[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)?
                            |[-+]?[0-9]+[eE][-+]?[0-9]+
                            |[-+]?\.(?:inf|Inf|INF)
                            |\.(?:nan|NaN|NAN))$""", re.X)


class ParameterLoader(yaml.SafeLoader):
    """PyYAML's safe loader, reading numbers as ROS reads a parameter file.

    PyYAML follows YAML 1.1, where a float needs a dot and a signed exponent:
    ``1e12``, ``5e-1`` and ``1.0e12`` would come back as strings, while ROS
    declares them as doubles, so a file would mean one thing to the core and
    another to the nodes. Here the float resolver takes every form strtod
    reads (see ``_ROS_FLOAT``); integers stay integers and booleans booleans.
    Dates are not resolved either: ROS reads ``2026-01-01`` as a string.
    """


ParameterLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag not in (_FLOAT_TAG, _TIMESTAMP_TAG)]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()}
ParameterLoader.add_implicit_resolver(_FLOAT_TAG, _ROS_FLOAT, list("-+0123456789."))


def load_parameter_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a ROS parameter YAML into ``{node pattern: {dotted key: value}}``.

    Numbers are read as ROS reads them (see :class:`ParameterLoader`).

    Raises
    ------
    ParameterError
        If the file is missing, is not YAML, or lacks ``ros__parameters``.
    """
    path = Path(path)
    try:
        document = yaml.load(path.read_text(), Loader=ParameterLoader)  # noqa: S506 (safe)
    except OSError as error:
        raise ParameterError(f"cannot read parameter file {path}: {error.strerror}") from None
    except yaml.YAMLError as error:
        where = getattr(error, "problem_mark", None)
        at = f" (line {where.line + 1}, column {where.column + 1})" if where else ""
        problem = getattr(error, "problem", None) or "syntax error"
        raise ParameterError(f"parameter file {path} is not valid YAML{at}: {problem}") from None
    if not isinstance(document, Mapping):
        raise ParameterError(f"parameter file {path} holds no node sections")
    sections: dict[str, dict[str, Any]] = {}
    for pattern, body in document.items():
        if not isinstance(body, Mapping) or not isinstance(body.get("ros__parameters"), Mapping):
            raise ParameterError(f"parameter file {path}: section '{pattern}' has no ros__parameters")
        sections[str(pattern)] = flatten(body["ros__parameters"])
    return sections


def merge_sections(*sections: Mapping[str, dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Overlay parameter files section by section, later keys winning."""
    merged: dict[str, dict[str, Any]] = {}
    for document in sections:
        for pattern, values in document.items():
            merged.setdefault(pattern, {}).update(values)
    return merged


def node_parameters(sections: Mapping[str, Mapping[str, Any]], node: str) -> dict[str, Any]:
    """The flat parameters a node named ``node`` would receive: ``/**`` then ``/**/node``."""
    values: dict[str, Any] = {}
    for pattern in ("/**", f"/**/{node}", f"/{node}", node):
        values.update(sections.get(pattern, {}))
    return values


def scenario_names() -> list[str]:
    """Names of the shipped scenarios (the files in ``config/scenarios/``)."""
    folder = config_path("default").parent / "scenarios"
    return sorted(path.stem for path in folder.glob("*.yaml"))


def run_parameter_files(scenario: str, profile: str = "default") -> list[Path]:
    """The parameter files of a run, in order: the default profile, the profile
    overlay (``seed``), then the scenario overlay. Later files win, as with
    several ``--params-file`` arguments.

    Raises
    ------
    ParameterError
        For an unknown scenario or profile.
    """
    known = scenario_names()
    if scenario not in known:
        raise ParameterError(f"unknown scenario '{scenario}' (known: {', '.join(known)})")
    files = [config_path("default")]
    if profile != "default":
        files.append(config_path(profile))
    files.append(config_path("default").parent / "scenarios" / f"{scenario}.yaml")
    return files


def load_run_parameters(scenario: str, profile: str = "default") -> dict[str, dict[str, Any]]:
    """Merged parameter sections of a run (see :func:`run_parameter_files`)."""
    return merge_sections(*(load_parameter_file(f) for f in run_parameter_files(scenario, profile)))


def load_profile(name: str = "default", node: str | None = None) -> dict[str, Any]:
    """Shortcut: flat parameters of ``node`` (or only the shared ones) from a shipped profile."""
    sections = load_parameter_file(config_path(name))
    return node_parameters(sections, node) if node else dict(sections.get("/**", {}))


# --- what the getters check, collected --------------------------------------------
#
# The ranges a node declares to ROS are the ones its builder already checks: a
# builder run under collect_constraints() records every getter call, so the
# validation code stays the one place a range is written.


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


# --- validated getters --------------------------------------------------------------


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
    numbers = []
    for index, item in enumerate(raw):
        if isinstance(item, bool) or not isinstance(item, (int, float)) or not math.isfinite(item):
            raise ParameterError(f"parameter '{key}[{index}]' must be a finite number, got {item!r}")
        _check_range(f"{key}[{index}]", float(item), minimum, maximum, exclusive_minimum)
        numbers.append(float(item))
    return tuple(numbers)


# --- the vehicle --------------------------------------------------------------------


@dataclass(frozen=True)
class VehicleParams:
    """Physical constants of the quadcopter (SPEC §2), SI units.

    Attributes
    ----------
    gravity_mps2 : g, m/s².
    mass_kg : m, kg.
    arm_length_m : L, rotor arm, m.
    thrust_coefficient : k, thrust in N per unit of γ (γ = ω², a squared rotor speed).
    linear_drag_nspm : k_d, linear translational drag, N·s/m.
    inertia_kgm2 : diagonal of I, (Ixx, Iyy, Izz), kg·m².
    yaw_torque_coefficient : b, reaction torque in N·m per unit of γ.
    gamma_min, gamma_max : limits of each γ_i.
    air_density_kgpm3 : ρ, kg/m³ (the seed writes kg m², SPEC §2 item 3).
    frontal_area_m2 : A, windward area, m².
    drag_coefficient : C_D of the wind force, dimensionless.
    """

    gravity_mps2: float = 9.8
    mass_kg: float = 0.3
    arm_length_m: float = 0.25
    thrust_coefficient: float = 1.0
    linear_drag_nspm: float = 0.2
    inertia_kgm2: tuple[float, float, float] = (1.0, 1.0, 0.4)
    yaw_torque_coefficient: float = 0.2
    gamma_min: float = 0.0
    gamma_max: float = 1.5
    air_density_kgpm3: float = 1.225
    frontal_area_m2: float = 0.1
    drag_coefficient: float = 0.08

    @property
    def hover_gamma(self) -> float:
        """γ_i that holds hover: mg/(4k) (0.735 with the defaults; SPEC §2 item 1)."""
        return self.mass_kg * self.gravity_mps2 / (4.0 * self.thrust_coefficient)

    @property
    def wind_drag_factor(self) -> float:
        """½·ρ·C_D·A in kg/m, so that F_wind = factor·|v_rel|·v_rel."""
        return 0.5 * self.air_density_kgpm3 * self.drag_coefficient * self.frontal_area_m2

    @classmethod
    def from_params(cls, values: Mapping[str, Any], prefix: str = "vehicle.") -> "VehicleParams":
        """Build from flat parameters (``vehicle.mass_kg`` …); raise :class:`ParameterError`."""
        p = prefix
        gamma_min = get_float(values, p + "gamma_min", minimum=0.0)
        params = cls(
            gravity_mps2=get_positive(values, p + "gravity_mps2"),
            mass_kg=get_positive(values, p + "mass_kg"),
            arm_length_m=get_positive(values, p + "arm_length_m"),
            thrust_coefficient=get_positive(values, p + "thrust_coefficient"),
            linear_drag_nspm=get_float(values, p + "linear_drag_nspm", minimum=0.0),
            inertia_kgm2=get_vector(values, p + "inertia_kgm2", 3, minimum=0.0,
                                    exclusive_minimum=True),  # type: ignore[arg-type]
            yaw_torque_coefficient=get_positive(values, p + "yaw_torque_coefficient"),
            gamma_min=gamma_min,
            gamma_max=get_float(values, p + "gamma_max", minimum=gamma_min, exclusive_minimum=True),
            air_density_kgpm3=get_float(values, p + "air_density_kgpm3", minimum=0.0),
            frontal_area_m2=get_float(values, p + "frontal_area_m2", minimum=0.0),
            drag_coefficient=get_float(values, p + "drag_coefficient", minimum=0.0),
        )
        if params.hover_gamma > params.gamma_max:
            raise ParameterError(
                f"parameter '{p}gamma_max' = {params.gamma_max} is below the hover input "
                f"{params.hover_gamma:.4g}: the vehicle cannot hover")
        return params


# --- upper bounds of the rates and counts --------------------------------------------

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
    ``physics_rate_hz``; ``gps_rate_hz``, ``imu_rate_hz``, ``gyro_rate_hz`` <=
    ``control_rate_hz``; ``mission.circle_laps``, ``circle.laps`` <=
    :data:`MAX_LAPS`; at most :data:`MAX_VEHICLES` entries in ``vehicles``.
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
    for sensor in ("gps", "imu", "gyro"):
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


# --- descriptions: the comments of config/default.yaml -------------------------------

#: Unit of a parameter from its name's suffix, as the files write units.
UNIT_SUFFIXES: tuple[tuple[str, str], ...] = (
    ("_hz", "Hz"), ("_mps2", "m/s^2"), ("_mps", "m/s"), ("_radps2", "rad/s^2"),
    ("_radps", "rad/s"), ("_rad", "rad"), ("_deg", "deg"), ("_kgm2", "kg m^2"),
    ("_kgpm3", "kg/m^3"), ("_nspm", "N s/m"), ("_m2", "m^2"), ("_kg", "kg"), ("_m", "m"),
    ("_s", "s"))

_KEY_LINE = re.compile(r"^(?P<indent> *)(?P<key>'[^']*'|\"[^\"]*\"|[^\s#'\"][^:#]*?)"
                       r"\s*:(?:\s+(?P<rest>.*))?$")


def unit_of(key: str) -> str | None:
    """The unit a parameter's name gives (``…_hz``: Hz, ``…_mps2``: m/s^2), or ``None``."""
    leaf = key.rsplit(".", 1)[-1]
    matches = [(suffix, unit) for suffix, unit in UNIT_SUFFIXES if leaf.endswith(suffix)]
    return max(matches, key=lambda match: len(match[0]))[1] if matches else None


def mentions_unit(text: str, unit: str) -> bool:
    """Whether ``text`` names ``unit`` as a unit (``m`` in "…, m." or "m/s", not in "mass")."""
    return re.search(rf"(?<![\w^/]){re.escape(unit)}(?![\w^])", text) is not None


def _split_comment(rest: str) -> tuple[str, str]:
    """``value  # comment`` → (value, comment); a ``#`` inside quotes is no comment."""
    quote = ""
    for index, char in enumerate(rest):
        if quote:
            quote = "" if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char == "#" and (index == 0 or rest[index - 1].isspace()):
            return rest[:index].strip(), rest[index + 1:].strip()
    return rest.strip(), ""


def parameter_comments(path: str | Path) -> dict[str, dict[str, str]]:
    """The comment of every parameter of a ROS parameter file: ``{section: {dotted key: text}}``.

    A parameter's comment is the one on its line followed by the comment lines
    just above it (same indentation, no blank line between), joined into one
    line; ``""`` if it has none. Comments above a mapping key (``vehicle:``) or
    followed by a blank line are not any parameter's. Reads the block style the
    files in ``config/`` use: one key per line, values on the key's line.
    """
    comments: dict[str, dict[str, str]] = {}
    open_keys: list[tuple[int, str]] = []  # (indentation, key) of the enclosing mappings
    above: list[str] = []
    above_indent = -1
    for line in Path(path).read_text().splitlines():
        stripped = line.strip()
        indent = len(line) - len(line.lstrip(" "))
        if not stripped:
            above = []
            continue
        if stripped.startswith("#"):
            if indent != above_indent:
                above = []
            above_indent = indent
            above.append(stripped.lstrip("#").strip())
            continue
        match = _KEY_LINE.match(line)
        lines_above = above if above_indent == indent else []
        above = []
        if match is None:
            continue
        key = match["key"].strip("'\"")
        value, inline = _split_comment(match["rest"] or "")
        while open_keys and open_keys[-1][0] >= indent:
            open_keys.pop()
        if not value:
            open_keys.append((indent, key))
            continue
        names = [name for _, name in open_keys]
        if len(names) < 2 or names[1] != "ros__parameters":
            continue
        text = " ".join(part for part in (inline, *lines_above) if part)
        comments.setdefault(names[0], {})[".".join(names[2:] + [key])] = text
    return comments


def parameter_description(key: str, comment: str) -> str:
    """A parameter's description from its comment: one sentence-cased line, ending
    with its unit (from the name's suffix) when the comment does not name it."""
    text = " ".join(comment.split())
    first = text.split(" ", 1)[0]
    if text and not (first.endswith(":") and len(first) <= 4):  # keep symbols: "k:", "k_d:"
        text = text[0].upper() + text[1:]
    if text:
        text += "" if text.endswith((".", "?", "!")) else "."
    unit = unit_of(key)
    if unit and not mentions_unit(text, unit):
        text = f"{text} Unit: {unit}.".strip()
    return text


@lru_cache(maxsize=8)
def _default_comments(path: Path) -> dict[str, dict[str, str]]:
    return parameter_comments(path)


def describe_parameter(role: str, key: str, path: str | Path | None = None) -> str:
    """Description of parameter ``key`` of node ``role``, from the comments of the
    default profile (or of ``path``): the node's section first, then ``/**``."""
    comments = _default_comments(Path(path) if path else config_path("default"))
    for section in (f"/**/{role}", "/**"):
        if key in comments.get(section, {}):
            return parameter_description(key, comments[section][key])
    return parameter_description(key, "")


# --- read-only while running ---------------------------------------------------------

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
    ("feedback", "it decides at start which nodes run (the estimator's or not) and what "
                 "the lockstep waits for"),
    ("lockstep", "the plant's pacing and what it waits for are set up at start"),
    ("clock", "who publishes /clock is settled when the graph starts"),
    ("trajectory", "the path kind is fixed for the run: its duration and landing point "
                   "follow from it"),
    ("use_specific_force", "it fixes the estimator's measurement model for the run"),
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


def read_only_reason(key: str) -> str | None:
    """Why ``key`` is read-only while running (see :data:`READ_ONLY_KEYS`), or ``None``."""
    return next((reason for pattern, reason in READ_ONLY_KEYS if fnmatchcase(key, pattern)), None)


# --- unknown keys ----------------------------------------------------------------------


def section_for(pattern: str, known_sections: Mapping[str, Any]) -> str | None:
    """The section of the default profile a node pattern of a file stands for.

    ``/**``, ``/quad2/**`` and ``/quad/*`` stand for the shared ``/**``;
    ``/**/plant``, ``/quad/plant`` and ``plant`` for ``/**/plant``. ``None`` for a
    node the default profile has no section for.
    """
    name = pattern.strip().rstrip("/").rsplit("/", 1)[-1]
    if name in ("", "*", "**"):
        return "/**"
    section = f"/**/{name}"
    return section if section in known_sections else None


def check_known_keys(sections: Mapping[str, Mapping[str, Any]],
                     known_sections: Mapping[str, Mapping[str, Any]] | None = None, *,
                     source: str | Path | None = None) -> None:
    """Refuse any key the default profile does not have, naming the closest known one.

    ``sections`` is a file as :func:`load_parameter_file` reads it;
    ``known_sections`` the default profile's (read from ``config/`` if ``None``).
    Each pattern maps onto a section of the default (see :func:`section_for`); a
    node section may hold its own keys and the shared ones, ``/**`` the shared
    ones only (a node's key there reaches every node).

    Raises
    ------
    ParameterError
        One line naming the key, the section (and ``source``, the file) and the
        closest known name, e.g. ``unknown parameter 'vehicle.mass_kgg' in /**:
        did you mean 'vehicle.mass_kg'?``.
    """
    known = known_sections if known_sections is not None else load_parameter_file(
        config_path("default"))
    shared = set(known.get("/**", {}))
    of_file = f" of {source}" if source else ""
    for pattern, values in sections.items():
        section = section_for(pattern, known)
        if section is None:
            nodes = sorted(s.rsplit("/", 1)[-1] for s in known if s != "/**")
            name = pattern.rstrip("/").rsplit("/", 1)[-1]
            close = difflib.get_close_matches(name, nodes, n=1)
            hint = f"did you mean '/**/{close[0]}'?" if close else f"nodes: {', '.join(nodes)}"
            raise ParameterError(f"unknown node section '{pattern}'{of_file}: {hint}")
        allowed = shared | (set(known[section]) if section != "/**" else set())
        for key in values:
            if key in allowed:
                continue
            owners = sorted(s for s in known if s != section and key in known[s])
            if owners:
                raise ParameterError(
                    f"parameter '{key}' in {pattern}{of_file} belongs to {owners[0]}: "
                    f"set it under {owners[0]}")
            close = difflib.get_close_matches(key, sorted(allowed), n=1)
            if close:
                hint = f"did you mean '{close[0]}'?"
            else:
                everywhere = {k: s for s in known for k in known[s]}
                close = difflib.get_close_matches(key, sorted(everywhere), n=1)
                hint = (f"did you mean '{close[0]}' (in {everywhere[close[0]]})?" if close
                        else "no known parameter is close")
            raise ParameterError(f"unknown parameter '{key}' in {pattern}{of_file}: {hint}")
