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

"""Build script: an ament_python package that also installs with plain pip.

``ros2 run quad_ros <node>`` looks for an executable file named ``<node>`` in
``<prefix>/lib/quad_ros/`` of a prefix on ``AMENT_PREFIX_PATH``. The two ways
this package gets installed put the console scripts in different places:

* colcon (a Jazzy workspace) runs ``setup.py ... install --install-scripts
  $base/lib/quad_ros install_data`` through setuptools directly, with the
  script directory of ``setup.cfg``: the console scripts themselves land in
  ``install/quad_ros/lib/quad_ros/``. Nothing more is needed.
* pip builds a wheel (``setup.py bdist_wheel``, or the PEP 517 backend, which
  runs the same command). A wheel always puts console scripts in
  ``<prefix>/bin/``, whatever ``setup.cfg`` says (setuptools ignores the
  ``[install]`` directories of configuration files inside a virtual
  environment, and ``bdist_wheel`` sets them itself anyway). So for a wheel
  this script also ships, as data files, one small ``/bin/sh`` launcher per
  node into ``<prefix>/lib/quad_ros/<node>`` that execs ``<prefix>/bin/<node>``.

The launchers are added only when a wheel is being built: under colcon they
would be installed into the very folder the console scripts go to, and one
would overwrite the other.

A launcher is written with mode 0755 before it is listed as a data file:
``install_data`` copies files with their mode, ``bdist_wheel`` stores the
mode in the wheel's zip entries, and pip restores the executable bit of any
file of a wheel that had it. ``test/test_packaging.py`` checks each step.
"""

import os
import sys
from glob import glob

from setuptools import find_packages, setup

PACKAGE = "quad_ros"

# The node registry of the source tree: it imports neither ROS nor numpy, and
# nothing of the package is installed yet when this script runs.
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from quad_ros.ros.registry import console_scripts  # noqa: E402

# Console scripts: the bringup and one executable per node.
CONSOLE_SCRIPTS = console_scripts()
#: One executable per node (``ros2 run quad_ros <name>``), from the node registry.
NODES = {name.strip(): target.strip() for name, target in
         (script.split("=") for script in CONSOLE_SCRIPTS) if name.strip() != "quad-ros"}

#: Setuptools commands that build a wheel; only a wheel needs the launchers.
WHEEL_COMMANDS = ("bdist_wheel", "editable_wheel")

#: Where the launchers are written before they are copied into the wheel.
LAUNCHER_DIR = os.path.join("build", "ros2_run_launchers")

LAUNCHER = """\
#!/bin/sh
# ros2 run {package} {name}: pip installed the console script in <prefix>/bin.
exec "$(dirname "$0")/../../bin/{name}" "$@"
"""


def node_launchers() -> list[str]:
    """Write the ``lib/quad_ros/<node>`` launchers with mode 0755; return their paths."""
    os.makedirs(LAUNCHER_DIR, exist_ok=True)
    paths = []
    for name in NODES:
        path = os.path.join(LAUNCHER_DIR, name)
        with open(path, "w", encoding="utf-8", newline="\n") as stream:
            stream.write(LAUNCHER.format(package=PACKAGE, name=name))
        os.chmod(path, 0o755)
        paths.append(path)
    return paths


DATA_FILES = [
    ("share/ament_index/resource_index/packages", [f"resource/{PACKAGE}"]),
    (f"share/{PACKAGE}", ["package.xml"]),
    (f"share/{PACKAGE}/config", sorted(glob("config/*.yaml") + glob("config/*.xml"))),
    (f"share/{PACKAGE}/config/scenarios", sorted(glob("config/scenarios/*.yaml"))),
]
if any(command in sys.argv[1:] for command in WHEEL_COMMANDS):
    DATA_FILES.append((f"lib/{PACKAGE}", node_launchers()))

setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=DATA_FILES,
    install_requires=["setuptools"],
    zip_safe=True,
    maintainer="quad_ros maintainers",
    maintainer_email="maintainers@quad-ros.invalid",
    description="Quadcopter simulation closed through noisy sensors, a Kalman filter and LQR.",
    license="Apache-2.0",
    tests_require=["pytest"],
    entry_points={"console_scripts": CONSOLE_SCRIPTS},
)
