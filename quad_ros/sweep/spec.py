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
import math
import re
from dataclasses import dataclass, field
from typing import Any, Mapping

from quad_ros.core.closed_loop import simulate
from quad_ros.core.params.files import config_path, load_parameter_file, parse_parameter_yaml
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


#: Most seeds, and most runs (seeds x combinations), of one sweep: its rows,
#: summary and sweep.json are held and written whole.
MAX_RUNS = 100_000
#: Largest seed: the run seed is a ROS integer parameter, 64-bit.
MAX_SEED = 2**63 - 1


def _spaced(number: int) -> str:
    """``100000`` as ``100 000``."""
    return f"{number:,}".replace(",", " ")


def seed_ranges(text: str) -> list[range]:
    """``0-99``, ``3``, ``0,5,7`` or ``0-9,20-29`` as sorted, disjoint ranges, refused
    when they hold more than :data:`MAX_RUNS` seeds: counted from the ranges, so
    ``0-99999999999`` is one line, not a list of 10^11 seeds."""
    spans = []
    for part in text.split(","):
        match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not match:
            raise ParameterError(f"--seeds {text}: expected seeds such as 0-99 or 0,5,7")
        # 19 digits hold any 64-bit seed: a longer number is not even converted.
        if any(len(g) > len(str(MAX_SEED)) or int(g) > MAX_SEED for g in match.groups() if g):
            raise ParameterError(f"--seeds {text}: a seed is at most {MAX_SEED} "
                                 "(a 64-bit ROS integer)")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) is not None else first
        if last < first:
            raise ParameterError(f"--seeds {text}: {part.strip()} runs backwards")
        spans.append((first, last + 1))
    merged: list[list[int]] = []
    for start, stop in sorted(spans):
        if merged and start <= merged[-1][1]:
            merged[-1][1] = max(merged[-1][1], stop)
        else:
            merged.append([start, stop])
    count = sum(stop - start for start, stop in merged)
    if count > MAX_RUNS:
        raise ParameterError(f"--seeds {text}: {count} seeds, at most {_spaced(MAX_RUNS)} "
                             "in one sweep (split it into several)")
    return [range(start, stop) for start, stop in merged]


def parse_seeds(text: str) -> list[int]:
    """``0-99``, ``3``, ``0,5,7`` or ``0-9,20-29`` as a sorted list of distinct seeds,
    at most :data:`MAX_RUNS` (see :func:`seed_ranges`)."""
    return [seed for span in seed_ranges(text) for seed in span]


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
            value = parse_parameter_yaml(raw, f"the value {raw[:40]!r}")
        except ParameterError as error:
            raise ParameterError(f"--set {key}: {error}") from None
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


def check_run_count(seed_count: int, settings: list[Setting]) -> None:
    """Refuse a sweep of more than :data:`MAX_RUNS` runs (seeds x combinations),
    counted before any combination is made."""
    runs = seed_count * math.prod(len(s.values) for s in settings)
    if runs > MAX_RUNS:
        raise ParameterError(
            f"--seeds and --set: {seed_count} seeds x "
            f"{' x '.join(str(len(s.values)) for s in settings)} values = {runs} runs, "
            f"at most {_spaced(MAX_RUNS)} in one sweep (split it into several)")


def combinations(settings: list[Setting]) -> list[Combination]:
    """Every combination of the settings' values, the first setting varying slowest."""
    check_run_count(1, settings)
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
