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

"""Packaging: every node is an executable where ``ros2 run quad_ros <node>`` looks.

Three installs are checked (README.md; docs/interface.md, "Outputs"):

* the wheel that ``pip install .`` builds: console scripts for ``bin/`` plus
  one executable launcher per node in ``lib/quad_ros/``, the ament index
  marker, the manifest and the parameter files;
* the project venv, where the package is installed as the Makefile does it:
  the launchers are executable, the ament index finds the package under
  ``AMENT_PREFIX_PATH=<venv>``, and a launcher really runs its node;
* a colcon workspace, built with colcon from PyPI as a Jazzy workspace
  would be: the console scripts themselves are in ``install/quad_ros/lib/
  quad_ros/`` and no launcher overwrote one.

The wheel and the workspace are built from a copy of the package in a
temporary folder, so the tree under test is never written to.
"""

from __future__ import annotations

import configparser
import os
import re
import shutil
import stat
import subprocess
import sys
import zipfile
from collections.abc import Iterator
from importlib import metadata
from pathlib import Path

import pytest

from quad_ros.core import sensors

ROOT = Path(__file__).resolve().parents[2]
PACKAGE = "quad_ros"

#: Node executable -> entry point: one executable per node, each sensor of the catalog's
#: from the one sensor node.
NODES = {
    "plant": "quad_ros.nodes.plant:main",
    **{name: f"quad_ros.nodes.sensor:mains.{name}" for name in sensors.NAMES},
    "estimator": "quad_ros.nodes.estimator:main",
    "controller": "quad_ros.nodes.controller:main",
    "reference": "quad_ros.nodes.reference:main",
    "clock": "quad_ros.nodes.clock:main",
    "recorder": "quad_ros.nodes.recorder:main",
}

#: What a build of the package needs from the tree.
PACKAGE_FILES = ("setup.py", "setup.cfg", "package.xml", "resource", "config", PACKAGE)

#: A parameter every gps node validates, given a value it must refuse.
BAD_PARAMETER = ("sigma_m", "[-1.0,0.0,0.0]")

#: What pip prints when it cannot reach the package index at all.
OFFLINE_MARKS = ("NewConnectionError", "Failed to establish a new connection",
                 "Temporary failure in name resolution", "Name or service not known",
                 "Network is unreachable", "ConnectTimeoutError", "ProxyError",
                 "Connection refused")


def share_files() -> list[str]:
    """Files of ``share/`` every install must hold, relative to the prefix."""
    files = [f"share/ament_index/resource_index/packages/{PACKAGE}",
             f"share/{PACKAGE}/package.xml",
             f"share/{PACKAGE}/config/default.yaml",
             f"share/{PACKAGE}/config/seed.yaml"]
    scenarios = sorted(p.name for p in (ROOT / "config" / "scenarios").glob("*.yaml"))
    assert scenarios, "no scenario files in config/scenarios"
    return files + [f"share/{PACKAGE}/config/scenarios/{name}" for name in scenarios]


def copy_package(destination: Path) -> Path:
    """Copy the files a build needs into ``destination`` (no caches, no build output)."""
    destination.mkdir(parents=True)
    for name in PACKAGE_FILES:
        source = ROOT / name
        if source.is_dir():
            shutil.copytree(source, destination / name,
                            ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
        else:
            shutil.copy2(source, destination / name)
    return destination


def node_env(tmp: Path, **extra: str) -> dict[str, str]:
    """Environment for starting a node: own log folder, own domain, local discovery only."""
    env = {key: value for key, value in os.environ.items()
           if key not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    env.update(ROS_LOG_DIR=str(tmp / "ros_log"))
    env.update(extra)
    return env


def assert_rejects_bad_parameter(command: list[str], env: dict[str, str], cwd: Path) -> None:
    """The node exits non-zero with one line naming the bad key, and no traceback."""
    key, value = BAD_PARAMETER
    result = subprocess.run([*command, "--ros-args", "-p", f"{key}:={value}"],
                            capture_output=True, text=True, timeout=60, env=env, cwd=cwd)
    output = result.stdout + result.stderr
    assert result.returncode != 0, f"node accepted {key}:={value}:\n{output}"
    assert "Traceback" not in output, output
    lines = [line for line in result.stderr.splitlines() if line.strip()]
    assert len(lines) == 1, f"expected one error line, got:\n{result.stderr}"
    assert key in lines[0], lines[0]


def is_executable_file(path: Path) -> bool:
    return path.is_file() and os.access(path, os.X_OK)


# --- the wheel ------------------------------------------------------------------------


@pytest.fixture(scope="module")
def wheel(tmp_path_factory: pytest.TempPathFactory) -> Iterator[zipfile.ZipFile]:
    """The wheel ``pip install .`` installs, built from a copy of the package."""
    tmp = tmp_path_factory.mktemp("wheel")
    source = copy_package(tmp / "src")
    out = tmp / "dist"
    result = subprocess.run(
        [sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
         "--disable-pip-version-check", "--quiet", "--wheel-dir", str(out), str(source)],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stdout + result.stderr
    wheels = sorted(out.glob(f"{PACKAGE}-*.whl"))
    assert len(wheels) == 1, wheels
    with zipfile.ZipFile(wheels[0]) as archive:
        yield archive


def data_dir(archive: zipfile.ZipFile) -> str:
    names = {name.split("/", 1)[0] for name in archive.namelist()}
    data = [name for name in names if name.startswith(f"{PACKAGE}-") and name.endswith(".data")]
    assert len(data) == 1, sorted(names)
    return data[0]


@pytest.mark.parametrize("node", sorted(NODES))
def test_wheel_ships_an_executable_launcher_per_node(wheel: zipfile.ZipFile, node: str) -> None:
    name = f"{data_dir(wheel)}/data/lib/{PACKAGE}/{node}"
    assert name in wheel.namelist(), f"{name} missing from the wheel"
    mode = wheel.getinfo(name).external_attr >> 16
    assert stat.S_ISREG(mode), oct(mode)
    assert mode & 0o111 == 0o111, f"{name} is not executable in the wheel: {oct(mode)}"
    text = wheel.read(name).decode()
    assert text.startswith("#!/bin/sh\n"), text
    assert f'exec "$(dirname "$0")/../../bin/{node}" "$@"' in text, text


def test_wheel_has_no_other_launchers(wheel: zipfile.ZipFile) -> None:
    prefix = f"{data_dir(wheel)}/data/lib/{PACKAGE}/"
    shipped = {name[len(prefix):] for name in wheel.namelist() if name.startswith(prefix)}
    assert shipped == set(NODES)


def test_wheel_ships_index_manifest_and_parameter_files(wheel: zipfile.ZipFile) -> None:
    names = set(wheel.namelist())
    missing = [f for f in share_files() if f"{data_dir(wheel)}/data/{f}" not in names]
    assert not missing, f"missing from the wheel: {missing}"


def test_wheel_declares_a_console_script_per_node(wheel: zipfile.ZipFile) -> None:
    entry_points = [n for n in wheel.namelist() if n.endswith(".dist-info/entry_points.txt")]
    assert len(entry_points) == 1, entry_points
    parser = configparser.ConfigParser()
    parser.read_string(wheel.read(entry_points[0]).decode())
    scripts = dict(parser["console_scripts"])
    assert scripts.pop("quad-ros") == "quad_ros.cli:main"
    assert scripts == NODES


def test_every_node_of_the_registry_has_an_executable() -> None:
    from quad_ros.ros.registry import NODES as REGISTRY
    assert set(REGISTRY) == set(NODES)
    for role, entry in REGISTRY.items():
        assert NODES[role] == entry.entry_point, role


# --- the project venv -----------------------------------------------------------------


@pytest.fixture(scope="module")
def venv_prefix() -> Path:
    """The prefix the package is installed in (the project venv under ``make test``)."""
    try:
        dist = metadata.distribution(PACKAGE)
    except metadata.PackageNotFoundError:
        pytest.skip(f"{PACKAGE} is not installed in {sys.prefix} (`make test` installs it)")
    location = Path(str(dist.locate_file(""))).resolve()
    prefix = Path(sys.prefix).resolve()
    if prefix not in location.parents:
        pytest.skip(f"{PACKAGE} is installed in {location}, outside {prefix}")
    return prefix


@pytest.mark.parametrize("node", sorted(NODES))
def test_venv_has_executable_launcher_and_console_script(venv_prefix: Path, node: str) -> None:
    launcher = venv_prefix / "lib" / PACKAGE / node
    assert is_executable_file(launcher), f"{launcher} missing or not executable"
    script = venv_prefix / "bin" / node
    assert is_executable_file(script), f"{script} missing or not executable"


def test_ament_index_finds_the_package_in_the_venv(venv_prefix: Path, tmp_path: Path) -> None:
    # What `ros2 run quad_ros <node>` does: the package's prefix from the ament
    # index, then an executable file named <node> in <prefix>/lib/quad_ros/.
    code = ("import ament_index_python as a; "
            f"print(a.get_package_prefix({PACKAGE!r}))")
    env = node_env(tmp_path, AMENT_PREFIX_PATH=str(venv_prefix))
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, env=env, cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    prefix = Path(result.stdout.strip().splitlines()[-1]).resolve()
    assert prefix == venv_prefix
    lib = prefix / "lib" / PACKAGE
    found = {p.name for p in lib.iterdir() if is_executable_file(p)}
    assert set(NODES) <= found, f"not found by ros2 run: {sorted(set(NODES) - found)}"


def test_venv_launcher_execs_the_node(venv_prefix: Path, tmp_path: Path) -> None:
    launcher = venv_prefix / "lib" / PACKAGE / "gps"
    assert_rejects_bad_parameter([str(launcher)], node_env(tmp_path), tmp_path)


# --- a colcon workspace ---------------------------------------------------------------


@pytest.fixture(scope="module")
def colcon(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """colcon from PyPI (``requirements-colcon.txt``) in a throwaway venv.

    colcon runs ``setup.py`` with the interpreter it runs under, so that venv
    also holds the project's setuptools pin.
    """
    venv = tmp_path_factory.mktemp("colcon") / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True, timeout=120,
                   capture_output=True)
    pip = subprocess.run(
        [str(venv / "bin" / "python"), "-m", "pip", "install", "--disable-pip-version-check",
         "--quiet", "--timeout", "20", "--retries", "1",
         "-r", str(ROOT / "requirements-colcon.txt")],
        capture_output=True, text=True, timeout=300)
    if pip.returncode != 0:
        output = pip.stdout + pip.stderr
        offline = [line.strip() for line in output.splitlines()
                   if any(mark in line for mark in OFFLINE_MARKS)]
        if offline:
            pytest.skip(f"the package index is unreachable, colcon cannot be installed: "
                        f"{offline[-1][:300]}")
        pytest.fail(f"pip could not install requirements-colcon.txt:\n{output}")
    return venv / "bin" / "colcon"


@pytest.fixture(scope="module", params=["install", "symlink-install"])
def colcon_ws(request: pytest.FixtureRequest, colcon: Path,
              tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A workspace with the package in ``src/``, built by ``colcon build`` (both ways)."""
    ws = tmp_path_factory.mktemp(f"ws-{request.param}")
    source = copy_package(ws / "src" / PACKAGE)
    copied = [p.relative_to(source) for p in sorted(source.rglob("*"))]
    env = {key: value for key, value in os.environ.items()
           if key not in ("PYTHONPATH", "AMENT_PREFIX_PATH", "VIRTUAL_ENV", "PYTHONHOME")
           and not key.startswith("COLCON_")}
    env["COLCON_HOME"] = str(ws / "colcon_home")
    command = [str(colcon), "--log-base", str(ws / "log"), "build", "--base-paths", "src",
               "--executor", "sequential", "--event-handlers", "desktop_notification-"]
    if request.param == "symlink-install":
        command.append("--symlink-install")
    build = subprocess.run(command, capture_output=True, text=True, timeout=300,
                           env=env, cwd=ws)
    log = ws / "log" / "latest_build" / PACKAGE / "stdout_stderr.log"
    output = log.read_text(encoding="utf-8") if log.is_file() else build.stdout + build.stderr
    assert build.returncode == 0, output[-6000:]
    (ws / "copied.txt").write_text("".join(f"{path}\n" for path in copied), encoding="utf-8")
    return ws


def test_colcon_build_writes_nothing_into_the_source_folder(colcon_ws: Path) -> None:
    # colcon builds out of the source folder, and under colcon setup.py
    # generates no launchers there.
    source = colcon_ws / "src" / PACKAGE
    now = [f"{p.relative_to(source)}" for p in sorted(source.rglob("*"))]
    before = (colcon_ws / "copied.txt").read_text(encoding="utf-8").splitlines()
    assert sorted(set(now) - set(before)) == []


@pytest.mark.parametrize("node", sorted(NODES))
def test_colcon_installs_the_console_script_of_each_node(colcon_ws: Path, node: str) -> None:
    path = colcon_ws / "install" / PACKAGE / "lib" / PACKAGE / node
    assert is_executable_file(path), f"{path} missing or not executable"
    text = path.read_text(encoding="utf-8")
    # A console script written by setuptools, not a launcher that overwrote it.
    assert text.startswith("#!") and "python" in text.splitlines()[0], text[:200]
    assert "/bin/sh" not in text.splitlines()[0], text[:200]
    assert f"'console_scripts', '{node}'" in text, text


def test_colcon_installs_nothing_else_in_lib(colcon_ws: Path) -> None:
    lib = colcon_ws / "install" / PACKAGE / "lib" / PACKAGE
    assert {p.name for p in lib.iterdir()} == set(NODES) | {"quad-ros"}
    # setuptools installs data files before scripts, so a launcher put into
    # lib/quad_ros would be overwritten without a word: what reached that
    # folder is read from the build output instead.
    lib_dir = str(colcon_ws / "install" / PACKAGE / "lib" / PACKAGE)
    log = colcon_ws / "log" / "latest_build" / PACKAGE / "stdout_stderr.log"
    into_lib = [line for line in log.read_text(encoding="utf-8").splitlines()
                if lib_dir in line and not re.fullmatch(
                    rf"Installing \S+ script to {re.escape(lib_dir)}/?", line.strip())]
    assert not into_lib, "installed into lib/quad_ros besides the console scripts:\n" + (
        "\n".join(into_lib))


def test_colcon_installs_index_manifest_and_parameter_files(colcon_ws: Path) -> None:
    prefix = colcon_ws / "install" / PACKAGE
    missing = [f for f in share_files() if not (prefix / f).is_file()]
    assert not missing, f"missing from the colcon install: {missing}"


def in_workspace(ws: Path, command: list[str]) -> list[str]:
    """``command`` run as a user runs it: after sourcing the workspace's ``install/setup.sh``."""
    return ["sh", "-c", '. "$1/install/setup.sh" && shift && exec "$@"', "sh", str(ws), *command]


def test_colcon_installed_node_runs(colcon_ws: Path, tmp_path: Path) -> None:
    # The workspace's console script, run by an interpreter that has rclpy
    # (the workspace was built by one that has only colcon).
    script = colcon_ws / "install" / PACKAGE / "lib" / PACKAGE / "gps"
    assert_rejects_bad_parameter(in_workspace(colcon_ws, [sys.executable, str(script)]),
                                 node_env(tmp_path), tmp_path)


def test_colcon_installed_package_reads_its_own_parameter_files(colcon_ws: Path,
                                                              tmp_path: Path) -> None:
    # In a Jazzy workspace sys.prefix is the system's: the parameter files
    # are in the workspace's share/quad_ros/config, and only there.
    code = ("import quad_ros; from quad_ros.core.params.files import config_path; "
            "print(quad_ros.__file__); print(config_path('default').resolve())")
    result = subprocess.run(in_workspace(colcon_ws, [sys.executable, "-c", code]),
                            capture_output=True, text=True, timeout=60,
                            env=node_env(tmp_path), cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    module, found = (Path(line) for line in result.stdout.strip().splitlines()[-2:])
    assert colcon_ws in module.parents, f"imported {module}, not the workspace's package"
    prefix = colcon_ws / "install" / PACKAGE
    assert found == (prefix / "share" / PACKAGE / "config" / "default.yaml").resolve(), (
        f"the colcon-installed package read {found}, not its own share/{PACKAGE}/config")
