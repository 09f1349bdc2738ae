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

"""The numerical core imports no ROS: it is usable and testable without rclpy."""

import ast
import subprocess
import sys
from pathlib import Path

import quad_ros.core

CORE = Path(quad_ros.core.__file__).parent
ROS_MODULES = ("rclpy", "rosidl", "std_msgs", "geometry_msgs", "sensor_msgs", "nav_msgs",
               "rosgraph_msgs", "trajectory_msgs", "builtin_interfaces", "rosbags", "rcl")


def imported_modules(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
        elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
            names.add(node.module)
    return names


def test_no_core_module_imports_ros():
    sources = sorted(CORE.rglob("*.py"))
    assert len(sources) >= 20
    for path in sources:
        ros = {n for n in imported_modules(path) if n.split(".")[0] in ROS_MODULES}
        assert not ros, f"{path.relative_to(CORE)} imports {ros}"


def test_importing_the_whole_core_loads_no_ros_module():
    modules = [".".join(("quad_ros", "core", *p.relative_to(CORE).with_suffix("").parts))
               for p in sorted(CORE.rglob("*.py")) if p.stem != "__init__"]
    code = ("import sys\n" + "".join(f"import {m}\n" for m in modules)
            + f"bad = [m for m in sys.modules if m.split('.')[0] in {ROS_MODULES!r}]\n"
            + "print(','.join(bad))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == ""


def test_the_cores_tests_run_without_rclpy():
    # test/core holds the tests of the numerical core alone: collecting them, with
    # their fixtures and helpers, loads no rclpy (messages they may build, as the
    # core's callers do).
    tests = Path(__file__).resolve().parents[1]
    code = ("import sys, pytest\n"
            f"code = pytest.main(['--collect-only', '-q', '-p', 'no:cacheprovider', "
            f"{str(tests / 'core')!r}])\n"
            "print(code, sorted(m for m in sys.modules if m.split('.')[0] == 'rclpy'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True, cwd=tests.parent).stdout
    assert out.strip().splitlines()[-1] == "0 []", out[-2000:]
