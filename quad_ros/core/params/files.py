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

from quad_ros.core.params.getters import ParameterError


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
            raise ParameterError(
                f"parameter file {path}: section '{pattern}' has no ros__parameters")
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
