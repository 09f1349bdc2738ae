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

"""A parameter's description: its comment in ``config/default.yaml``, with its unit."""

from __future__ import annotations

import re
from functools import lru_cache
from pathlib import Path

from quad_ros.core.params.files import config_path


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
