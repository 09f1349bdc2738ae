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

"""Parameter files that are not UTF-8 YAML of the ROS form, or too large, refused in one line.

Each file below is refused by :func:`load_parameter_file` with one line naming
the file and what is wrong, before the document is built: a long array by the
event past the bound, a large file by its size (so a 2 000 000-element array
costs neither minutes nor gigabytes: the refusal says which bound stopped it).
The commands that take these files (``quad-ros run --profile``, a node's
``--params-file``) are checked in test/tools/test_argument_bounds.py.
"""

from __future__ import annotations

from pathlib import Path

import pytest

from quad_ros.core.params.files import (MAX_DEPTH, MAX_FILE_BYTES, MAX_FILE_VALUES, config_path,
                                        load_parameter_file, scenario_names)
from quad_ros.core.params.getters import MAX_ARRAY_ELEMENTS, ParameterError, get_vector

HEAD = "/**:\n  ros__parameters:\n"


def _numbers(count: int) -> str:
    return "[" + ", ".join(["0.0"] * count) + "]"


#: name: (the file's bytes, what the one line says).
REFUSED = {
    "latin-1 bytes": ((HEAD + '    scenario.name: "caf\xe9"\n').encode("latin-1"),
                      f"is not UTF-8 text (byte {len(HEAD) + 23}: 0xe9)"),
    "an anchor and its alias": (HEAD + "    a: &mass 0.3\n    b: *mass\n",
                                "an anchor (&mass)"),
    "an alias alone": (HEAD + "    b: *mass\n", "an alias (*mass)"),
    "a binary tag": (HEAD + "    a: !!binary aGVsbG8=\n", "a tag (tag:yaml.org,2002:binary)"),
    "a local tag": (HEAD + "    a: !metres 5.0\n", "a tag (!metres)"),
    "a tagged section": ("/**: !!map\n  ros__parameters: {a: 1}\n", "a tag"),
    "a list, not a mapping": ("- 1\n- 2\n", "holds no node sections"),
    "a plain scalar": ("hello\n", "holds no node sections"),
    "an empty file": ("", "holds no node sections"),
    "no ros__parameters": ("/**:\n  parameters: {a: 1}\n", "has no ros__parameters"),
    "two documents": (HEAD + "    a: 1\n---\n" + HEAD + "    a: 2\n", "not valid YAML"),
    "a mixed list": (HEAD + "    a: [1, 2.5]\n", "mixes float, int"),
    "a list of lists": (HEAD + "    a: [[1.0], [2.0]]\n", "holds a list or mapping"),
    "a list of mappings": (HEAD + "    a:\n      - b: 1\n", "holds a list or mapping"),
    "an empty list": (HEAD + "    a: []\n", "is an empty list"),
    "an array past the bound": (HEAD + f"    initial_state: {_numbers(MAX_ARRAY_ELEMENTS + 1)}\n",
                                f"an array of more than {MAX_ARRAY_ELEMENTS} elements"),
    "a 2 000 000-element array": (HEAD + f"    initial_state: {_numbers(2_000_000)}\n",
                                  f"larger than {MAX_FILE_BYTES // 1024} KiB"),
    "too many values": (HEAD + "".join(f"    a{i}: {_numbers(MAX_ARRAY_ELEMENTS)}\n"
                                       for i in range(MAX_FILE_VALUES // MAX_ARRAY_ELEMENTS + 1)),
                        f"more than {MAX_FILE_VALUES} values"),
    "deep nesting": (HEAD + "    a: " + "[" * (MAX_DEPTH + 5) + "]" * (MAX_DEPTH + 5) + "\n",
                     f"nested deeper than {MAX_DEPTH} levels"),
}


def write(folder: Path, content: str | bytes) -> Path:
    path = folder / "params.yaml"
    if isinstance(content, str):
        content = content.encode()
    path.write_bytes(content)
    return path


@pytest.mark.parametrize("case", REFUSED)
def test_a_file_not_of_the_ros_form_is_refused_in_one_line_naming_it(tmp_path, case):
    content, says = REFUSED[case]
    path = write(tmp_path, content)
    with pytest.raises(ParameterError) as refused:
        load_parameter_file(path)
    line = str(refused.value)
    assert "\n" not in line
    assert str(path) in line and says in line, line


def test_a_refused_alias_names_its_line_and_column(tmp_path):
    path = write(tmp_path, HEAD + "    a: 1.0\n    b: &x 2.0\n")
    with pytest.raises(ParameterError, match=r"\(line 4, column 8\): an anchor \(&x\)"):
        load_parameter_file(path)


def test_the_longest_array_allowed_and_a_str_tag_load(tmp_path):
    # !!str is the one tag rcl reads (as a string): it stays allowed.
    path = write(tmp_path, HEAD + f"    a: {_numbers(MAX_ARRAY_ELEMENTS)}\n    b: !!str 5\n")
    values = load_parameter_file(path)["/**"]
    assert len(values["a"]) == MAX_ARRAY_ELEMENTS and values["b"] == "5"


def test_every_shipped_file_is_well_inside_the_bounds():
    files = [config_path("default"), config_path("seed")] + [
        config_path("default").parent / "scenarios" / f"{name}.yaml" for name in scenario_names()]
    for path in files:
        assert path.stat().st_size < MAX_FILE_BYTES // 10, path
        for values in load_parameter_file(path).values():
            for value in values.values():
                assert not isinstance(value, list) or len(value) < MAX_ARRAY_ELEMENTS // 100


def test_a_vector_set_at_run_time_is_bounded_before_it_is_walked():
    with pytest.raises(ParameterError, match=f"has {MAX_ARRAY_ELEMENTS + 1} elements, at most "
                                             f"{MAX_ARRAY_ELEMENTS}"):
        get_vector({"k": [0.0] * (MAX_ARRAY_ELEMENTS + 1)}, "k")
    assert len(get_vector({"k": [0.0] * MAX_ARRAY_ELEMENTS}, "k")) == MAX_ARRAY_ELEMENTS
