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

"""What a sweep runs: its seeds, the ``--set`` values and their combinations, one job per run."""

from __future__ import annotations

import hashlib
import itertools
import json
import re
from dataclasses import dataclass, field
from typing import Any, Mapping

import yaml

from quad_ros.core.closed_loop import simulate
from quad_ros.core.params.files import ParameterLoader, config_path, load_parameter_file
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.params.known_keys import check_known_keys
from quad_ros.run.plan import plan_run


#: What a sweep folder is tied to: a rerun must agree on each.
IDENTITY = ("scenario", "profile", "mode", "duration_s")

#: Parameters a sweep sets itself.
RESERVED = {"run_seed": "the seeds come from --seeds",
            "scenario.duration_s": "the duration comes from --duration",
            "scenario.name": "the scenario is the command's argument"}

#: Longest readable folder name for a combination of values.
MAX_SLUG = 96


def parse_seeds(text: str) -> list[int]:
    """``0-99``, ``3``, ``0,5,7`` or ``0-9,20-29`` as a sorted list of distinct seeds."""
    seeds: set[int] = set()
    for part in text.split(","):
        match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not match:
            raise ParameterError(f"--seeds {text}: expected seeds such as 0-99 or 0,5,7")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) is not None else first
        if last < first:
            raise ParameterError(f"--seeds {text}: {part.strip()} runs backwards")
        seeds.update(range(first, last + 1))
    return sorted(seeds)


def split_values(text: str) -> list[str]:
    """Split ``V1,V2,…`` at the commas outside brackets and quotes, so a list
    value stays whole: ``[1, 2],[3, 4]`` is two values."""
    values, depth, quote, start = [], 0, "", 0
    for i, char in enumerate(text):
        if quote:
            quote = "" if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char in "[{":
            depth += 1
        elif char in "]}":
            depth -= 1
        elif char == "," and depth == 0:
            values.append(text[start:i])
            start = i + 1
    values.append(text[start:])
    return [value.strip() for value in values]


@dataclass
class Setting:
    """One ``--set KEY=V1,V2``: the parameter ``name`` of ``section`` and its values."""

    key: str
    section: str
    name: str
    values: list[Any]

    def label(self, value: Any) -> str:
        """A value as it is written in ``runs.csv``, ``summary.json`` and folder names."""
        return json.dumps(value, separators=(",", ":"))


def known_sections() -> dict[str, dict[str, Any]]:
    return load_parameter_file(config_path("default"))


def _as_declared(value: Any, default: Any) -> Any:
    """An integer given for a floating-point parameter as a float, as the parameter
    is declared (ROS would refuse ``5`` for a double)."""
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, list) and isinstance(value, list) and any(
            isinstance(d, float) for d in default):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    return value


def parse_setting(text: str, known: Mapping[str, Mapping[str, Any]] | None = None) -> Setting:
    """``KEY=V1,V2,…`` as a :class:`Setting`.

    ``KEY`` is ``node.param`` for a node's parameter (``estimator.use_specific_force``,
    ``plant.wind.enabled``) or a parameter of the shared ``/**`` section
    (``vehicle.mass_kg``, ``gps_rate_hz``). Values are read as a ROS parameter
    file reads them (``true``, ``0.5``, ``[1.0, 2.0]``). An unknown key is one
    line naming the closest known one.
    """
    known = known if known is not None else known_sections()
    key, sep, rest = text.partition("=")
    key = key.strip()
    if not sep or not key or not rest.strip():
        raise ParameterError(f"--set {text}: expected KEY=V1,V2,... (e.g. "
                             f"estimator.use_specific_force=true,false)")
    nodes = {section.rsplit("/", 1)[-1] for section in known if section != "/**"}
    head, _, tail = key.partition(".")
    section, name = (f"/**/{head}", tail) if head in nodes and tail else ("/**", key)
    if name in RESERVED:
        raise ParameterError(f"--set {key}: {RESERVED[name]}")
    values = []
    for raw in split_values(rest):
        try:
            value = yaml.load(raw, Loader=ParameterLoader)  # noqa: S506 (a safe loader)
        except yaml.YAMLError:
            raise ParameterError(f"--set {key}: cannot read the value {raw!r}") from None
        if value is None:
            raise ParameterError(f"--set {key}: an empty value in {rest!r}")
        values.append(value)
    try:
        check_known_keys({section: {name: values[0]}}, known, source="--set")
    except ParameterError as error:
        raise ParameterError(f"--set {key}: {error}") from None
    default = known.get(section, {}).get(name, known.get("/**", {}).get(name))
    values = [_as_declared(value, default) for value in values]
    labels = [json.dumps(value, sort_keys=True) for value in values]
    if len(set(labels)) != len(labels):
        raise ParameterError(f"--set {key}: a value is given twice in {rest!r}")
    return Setting(key, section, name, values)


def combination_slug(values: Mapping[str, str]) -> str:
    """The folder name of a combination of ``--set`` values (labels by key): readable,
    with a hash of the exact text where characters were dropped or it was too long."""
    if not values:
        return "base"
    text = "_".join(f"{key}={label}" for key, label in values.items())
    slug = re.sub(r"[^A-Za-z0-9._=,+-]", "", text)
    if slug != text or len(slug) > MAX_SLUG:
        digest = hashlib.sha1(text.encode()).hexdigest()[:10]
        slug = f"{slug[:MAX_SLUG - 11]}-{digest}"
    return slug


@dataclass
class Combination:
    """One combination of the ``--set`` values: the run's parameter overrides."""

    labels: dict[str, str]
    overrides: dict[str, dict[str, Any]]
    slug: str
    #: The control period of the runs (the time step of the ANEES), s.
    period_s: float = 0.0


def combinations(settings: list[Setting]) -> list[Combination]:
    """Every combination of the settings' values, the first setting varying slowest."""
    result = []
    for chosen in itertools.product(*(s.values for s in settings)):
        labels, overrides = {}, {}
        for setting, value in zip(settings, chosen):
            labels[setting.key] = setting.label(value)
            overrides.setdefault(setting.section, {})[setting.name] = value
        result.append(Combination(labels, overrides, combination_slug(labels)))
    return result


@dataclass
class Job:
    """One run of the sweep."""

    seed: int
    combination: Combination

    @property
    def key(self) -> str:
        """The run's folder, relative to ``DIR/runs``."""
        return f"{self.combination.slug}/seed-{self.seed}"


@dataclass
class SweepSpec:
    """What ``quad-ros sweep`` runs."""

    scenario: str
    seeds: list[int]
    settings: list[Setting] = field(default_factory=list)
    profile: str = "default"
    core: bool = False
    duration_s: float | None = None

    @property
    def mode(self) -> str:
        return "core" if self.core else "graph"

    def identity(self) -> dict[str, Any]:
        """What a sweep folder is tied to (see :data:`IDENTITY`)."""
        return {"scenario": self.scenario, "profile": self.profile, "mode": self.mode,
                "duration_s": self.duration_s}

    def jobs(self, combos: list[Combination]) -> list[Job]:
        """Seed by seed, every combination: a sweep stopped early covers them all alike."""
        return [Job(seed, combo) for seed in self.seeds for combo in combos]


def check_combinations(spec: SweepSpec, combos: list[Combination]) -> None:
    """Build every combination's run as the core loop starts it (one tick), so a bad
    value is refused in one line before anything runs; sets each control period."""
    for combo in combos:
        try:
            plan = plan_run(spec.scenario, seed=spec.seeds[0], profile=spec.profile,
                            duration_s=spec.duration_s, overrides=combo.overrides)
            simulate(plan.sections, seed=plan.seed, duration_s=0.0)
        except (ParameterError, ValueError) as error:
            where = ", ".join(f"{k}={v}" for k, v in combo.labels.items())
            raise ParameterError(f"--set {where}: {error}" if where else str(error)) from None
        combo.period_s = plan.control_period_s
