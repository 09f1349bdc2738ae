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

"""The package's layout holds: no import cycle, no private name used across modules,
imports at the top of a module unless a comment says what waiting saves, the
command's help quick, and a node's start free of the pole-placing controller's
python-control.

Read from the source with :mod:`ast`, every import statement counts, wherever it
is (a function-level import is a dependency too).
"""

from __future__ import annotations

import ast
import subprocess
import sys
import time
from pathlib import Path

import pytest

import quad_ros
from quad_ros.ros import registry

PACKAGE = Path(quad_ros.__file__).parent
ROOT = PACKAGE.parent


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


SOURCES = {module_name(path): path for path in sorted(PACKAGE.rglob("*.py"))}
TREES = {name: ast.parse(path.read_text()) for name, path in SOURCES.items()}


def imported(tree: ast.AST) -> list[tuple[ast.AST, str, list[str]]]:
    """``(node, module, names)`` of every import of a package module, names ``[]`` for
    ``import x``; ``from a.b import c`` where ``a.b.c`` is a module counts as ``a.b.c``."""
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [(node, alias.name, []) for alias in node.names
                      if alias.name.startswith("quad_ros")]
        elif isinstance(node, ast.ImportFrom) and node.module and \
                node.module.startswith("quad_ros"):
            for alias in node.names:
                full = f"{node.module}.{alias.name}"
                found.append((node, full, []) if full in SOURCES
                             else (node, node.module, [alias.name]))
    return found


def dependencies() -> dict[str, set[str]]:
    return {name: {module for _, module, _ in imported(tree) if module in SOURCES} - {name}
            for name, tree in TREES.items()}


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found: list[list[str]] = []

    def visit(node: str) -> None:
        index[node] = low[node] = len(index)
        stack.append(node)
        on_stack.add(node)
        for target in graph[node]:
            if target not in index:
                visit(target)
                low[node] = min(low[node], low[target])
            elif target in on_stack:
                low[node] = min(low[node], index[target])
        if low[node] == index[node]:
            component = []
            while True:
                member = stack.pop()
                on_stack.discard(member)
                component.append(member)
                if member == node:
                    break
            if len(component) > 1:
                found.append(sorted(component))

    for node in sorted(graph):
        if node not in index:
            visit(node)
    return found


def test_the_cycle_finder_finds_a_cycle():
    assert cycles({"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def test_no_module_imports_itself_back():
    found = cycles(dependencies())
    assert not found, "import cycles: " + "; ".join(" -> ".join(c) for c in found)


def test_the_core_imports_nothing_above_it():
    for name, targets in dependencies().items():
        if name.startswith("quad_ros.core"):
            above = {t for t in targets if not t.startswith("quad_ros.core") and t != "quad_ros"}
            assert not above, f"{name} imports {above}"


def private_uses(name: str, tree: ast.AST) -> list[str]:
    """Private names of other modules that ``name`` imports or reaches through a module."""
    uses = []
    modules = {}
    for node, module, names in imported(tree):
        if module == name:
            continue
        uses += [f"{module}.{n}" for n in names if n.startswith("_")]
        if not names:
            for alias in node.names:
                modules[alias.asname or alias.name.rsplit(".", 1)[-1]] = module
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and \
                node.value.id in modules and node.attr.startswith("_") and \
                not node.attr.startswith("__"):
            uses.append(f"{modules[node.value.id]}.{node.attr}")
    return uses


def test_no_module_uses_another_ones_private_names():
    found = {name: private_uses(name, tree) for name, tree in TREES.items()}
    found = {name: uses for name, uses in found.items() if uses}
    assert not found, found


def test_a_function_level_import_says_what_it_waits_for():
    # A package import inside a function dodges a cycle or defers a cost; only the
    # second is a reason, and its comment says so (``# noqa: PLC0415 (why)``), or
    # that of the import above it.
    unexplained = []
    for name, tree in TREES.items():
        lines = SOURCES[name].read_text().splitlines()
        for function in ast.walk(tree):
            if not isinstance(function, (ast.FunctionDef, ast.AsyncFunctionDef)):
                continue
            imports = [n for n in function.body if isinstance(n, (ast.Import, ast.ImportFrom))]
            if imports and not any("(" in lines[n.lineno - 1].split("#", 1)[-1]
                                   or lines[n.lineno - 2].strip().startswith("#")
                                   for n in imports):
                unexplained.append(f"{name}:{imports[0].lineno} ({function.name})")
    assert not unexplained, unexplained


@pytest.mark.parametrize("argv", [["--help"], ["run", "--help"], ["sweep", "--help"],
                                  ["bag", "repair", "--help"]])
def test_help_imports_no_numpy_rclpy_or_dask(argv):
    # What --help costs is what the command modules import up front: no more than the
    # standard library and the light modules that name their choices.
    code = ("import sys; from quad_ros.cli import main\n"
            f"try:\n    main({argv!r})\nexcept SystemExit:\n    pass\n"
            "print(sorted(m for m in ('numpy', 'rclpy', 'distributed', 'matplotlib', "
            "'scipy', 'rosbags') if m in sys.modules))")
    started = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=ROOT).stdout
    print(f"quad-ros {' '.join(argv)}: {time.perf_counter() - started:.2f} s")
    assert out.strip().splitlines()[-1] == "[]"


def test_no_node_but_a_pole_placing_controller_imports_python_control():
    # python-control takes seconds to import (it brings matplotlib): a node process
    # started by hand must not wait for it.
    code = ("import sys, quad_ros.nodes.{m}; "
            "print('control' in sys.modules, 'matplotlib' in sys.modules)")
    for module in {entry.module.rsplit(".", 1)[1] for entry in registry.NODES.values()}:
        found = subprocess.run([sys.executable, "-c", code.format(m=module)],
                               capture_output=True, text=True, check=True).stdout.split()
        assert found == ["False", "False"], module
