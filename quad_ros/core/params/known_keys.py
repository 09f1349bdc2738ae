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

"""Refusing the keys of a parameter file that the default profile does not have."""

from __future__ import annotations

import difflib
from pathlib import Path
from typing import Any, Mapping

from quad_ros.core.params.files import config_path, load_parameter_file
from quad_ros.core.params.getters import ParameterError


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
