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

"""Reading the ROS parameter YAML of ``config/``: profiles, scenarios and overlays.

The YAML files are ordinary ROS 2 parameter files (``--ros-args --params-file``):
values shared by every node sit under ``/**``, values of one node under
``/**/<node>``. The core reads the same files, so each value has one source of
truth. Nested keys are flattened with dots, as rclpy does (``vehicle.mass_kg``).
"""

from __future__ import annotations

import re
import sys
from pathlib import Path
from typing import Any, Mapping

import yaml

from quad_ros.core.params.getters import MAX_ARRAY_ELEMENTS, ParameterError


#: Folder holding the parameter files shipped with the package.
CONFIG_DIR = Path(__file__).resolve().parents[3] / "config"


def config_path(name: str) -> Path:
    """Path of a shipped configuration file (``default`` or ``seed`` profile, or a file
    name: a parameter file, or the middleware profile ``fastdds_discovery.xml``).

    Looks beside the source tree first, then in the share folder of the prefix
    the package is installed in, then in the interpreter's.
    """
    file_name = name if Path(name).suffix in (".yaml", ".xml") else f"{name}.yaml"
    candidates = [CONFIG_DIR / file_name]
    # Installed: <prefix>/lib/pythonX.Y/site-packages/quad_ros/core/params/files.py next to
    # <prefix>/share/quad_ros/config/ (a colcon install prefix or a venv).
    here = Path(__file__).resolve()
    if len(here.parents) > 6:
        candidates.append(here.parents[6] / "share" / "quad_ros" / "config" / file_name)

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

#: The event pass needs no values: libyaml's parser where PyYAML has it (fast).
_EventLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)

#: Largest parameter file read, bytes: default.yaml, the largest shipped, is
#: some 26 KB, and a run's params.yaml with 32 vehicles under 100 KB.
MAX_FILE_BYTES = 1024 * 1024
#: Most values (scalars) in one parameter file: default.yaml holds some 500; the
#: bound keeps the pure-Python build of the document to a second or so.
MAX_FILE_VALUES = 20_000
#: Deepest nesting of a parameter file's mappings: ROS names nest a few levels.
MAX_DEPTH = 32
#: The one explicit tag rcl reads (a string, as ``"5"``).
_ACCEPTED_TAGS = ("tag:yaml.org,2002:str",)


def read_parameter_text(path: Path) -> str:
    """The text of a parameter file: at most :data:`MAX_FILE_BYTES`, UTF-8 (as rcl reads it).

    The size is checked before the file is read (and the read stops past it), so
    a huge file costs nothing; a byte that is not UTF-8 is one line with its offset.
    """
    try:
        with open(path, "rb") as file:
            data = file.read(MAX_FILE_BYTES + 1)
    except OSError as error:
        raise ParameterError(f"cannot read parameter file {path}: {error.strerror}") from None
    if len(data) > MAX_FILE_BYTES:
        raise ParameterError(f"parameter file {path} is larger than {MAX_FILE_BYTES // 1024} KiB: "
                             f"a parameter file holds at most that")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as error:
        raise ParameterError(f"parameter file {path} is not UTF-8 text (byte {error.start}: "
                             f"0x{data[error.start]:02x})") from None


def _refuse(where: str, event: yaml.Event, why: str) -> None:
    mark = event.start_mark
    at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
    raise ParameterError(f"{where}{at}: {why}")


def check_yaml_events(text: str, where: str) -> None:
    """Refuse what the YAML of a ROS parameter file has no place for, from the event
    stream, before any document is built: anchors and aliases (rcl refuses them;
    PyYAML would expand them, a few lines to gigabytes), explicit tags (but
    ``!!str``, which rcl reads too), nesting deeper than :data:`MAX_DEPTH`,
    arrays longer than :data:`MAX_ARRAY_ELEMENTS` and more than
    :data:`MAX_FILE_VALUES` values (each refused at the event past the bound, so
    a long array costs no more than that).

    Raises
    ------
    ParameterError
        One line: ``where``, the line and column, what is refused.
    yaml.YAMLError
        For text that is not YAML.
    """
    items: list[int] = []  # per open collection: elements so far (-1 for a mapping)
    values = 0
    for event in yaml.parse(text, Loader=_EventLoader):
        if isinstance(event, yaml.AliasEvent):
            _refuse(where, event, f"an alias (*{event.anchor}): ROS parameter files have none")
        if not isinstance(event, yaml.NodeEvent):
            if isinstance(event, yaml.CollectionEndEvent):
                items.pop()
            continue
        if event.anchor is not None:
            _refuse(where, event, f"an anchor (&{event.anchor}): ROS parameter files have none")
        if event.tag is not None and event.tag not in _ACCEPTED_TAGS and not (
                isinstance(event, yaml.CollectionStartEvent) and event.implicit):
            _refuse(where, event, f"a tag ({event.tag}): ROS parameter files have none "
                                  "but !!str")
        if items and items[-1] >= 0:
            items[-1] += 1
            if items[-1] > MAX_ARRAY_ELEMENTS:
                _refuse(where, event, f"an array of more than {MAX_ARRAY_ELEMENTS} elements "
                                      "(the longest a parameter may have)")
        if isinstance(event, yaml.ScalarEvent):
            values += 1
            if values > MAX_FILE_VALUES:
                _refuse(where, event, f"more than {MAX_FILE_VALUES} values (a parameter file "
                                      "holds at most that)")
        elif isinstance(event, yaml.CollectionStartEvent):
            if len(items) >= MAX_DEPTH:
                _refuse(where, event, f"nested deeper than {MAX_DEPTH} levels")
            items.append(0 if isinstance(event, yaml.SequenceStartEvent) else -1)


def parse_parameter_yaml(text: str, where: str) -> Any:
    """YAML text read as ROS reads a parameter (file or value): checked first
    (:func:`check_yaml_events`), then built with :class:`ParameterLoader`."""
    try:
        check_yaml_events(text, where)
        return yaml.load(text, Loader=ParameterLoader)  # noqa: S506 (a safe loader)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        at = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        problem = getattr(error, "problem", None) or "syntax error"
        raise ParameterError(f"{where} is not valid YAML{at}: {problem}") from None


def _check_value(path: Path, pattern: str, key: str, value: Any) -> None:
    """A value of the ROS form: a scalar, or a flat, non-empty list of one type (rcl
    refuses a list of lists or mappings and one of mixed types, and cannot type
    an empty one)."""
    if not isinstance(value, list):
        return
    where = f"parameter file {path}: '{key}' in {pattern}"
    kinds = {type(item) for item in value}
    if not value:
        raise ParameterError(f"{where} is an empty list: ROS cannot tell its type")
    if not kinds <= {bool, int, float, str}:
        raise ParameterError(f"{where} holds a list or mapping: a ROS parameter is a value "
                             "or a flat list of values")
    if len(kinds) > 1:
        names = ", ".join(sorted(k.__name__ for k in kinds))
        raise ParameterError(f"{where} mixes {names}: a ROS list is of one type "
                             "(write 1.0 for a float)")


def load_parameter_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Read a ROS parameter YAML into ``{node pattern: {dotted key: value}}``.

    Numbers are read as ROS reads them (see :class:`ParameterLoader`). The file is
    bounded before it is parsed (:func:`read_parameter_text`,
    :func:`check_yaml_events`), so any file, however large or odd, is read in
    bounded time and memory or refused in one line.

    Raises
    ------
    ParameterError
        If the file is missing, too large, not UTF-8, not YAML, uses anchors,
        aliases or tags, or is not of the ROS form: a mapping of node patterns,
        each with a ``ros__parameters`` mapping of values and flat lists.
    """
    path = Path(path)
    document = parse_parameter_yaml(read_parameter_text(path), f"parameter file {path}")
    if not isinstance(document, Mapping):
        raise ParameterError(f"parameter file {path} holds no node sections")
    sections: dict[str, dict[str, Any]] = {}
    for pattern, body in document.items():
        if not isinstance(body, Mapping) or not isinstance(body.get("ros__parameters"), Mapping):
            raise ParameterError(
                f"parameter file {path}: section '{pattern}' has no ros__parameters")
        sections[str(pattern)] = flatten(body["ros__parameters"])
        for key, value in sections[str(pattern)].items():
            _check_value(path, str(pattern), key, value)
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
