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

"""Test set-up shared by every module.

* Each test is marked with its kind, the folder it sits in (``core``,
  ``nodes``, ``graph``, ``tools``, ``packaging``; the markers are registered in
  setup.cfg): ``pytest -m core`` runs the numerical core's tests.
* quad_ros is imported first, so its single-threaded BLAS setting applies
  before any test module loads numpy.
* Each test module runs on a ROS domain of its own, reserved for as long as
  the module runs with ``domain_coordinator`` (as ``launch_testing`` does), so
  test runs side by side on one machine never hear each other. A domain set
  by the caller (``ROS_DOMAIN_ID=7 make test``) is kept as it is.
* Discovery stays on this host (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``)
  unless the caller chose a range.
* Log lines have rclpy's default format, with the wall time of each record
  (``RCUTILS_CONSOLE_OUTPUT_FORMAT``): tests read them.

rclpy reads these variables when a context is initialised, and node processes
inherit them, so a test needs nothing more than ``os.environ``.

The ``context`` fixture is an rclpy context of the module's own, initialised
with the module's ``ros_args`` (none, unless the module overrides that fixture
to give a parameter file, say). Plain helpers, no fixtures, are in helpers.py;
fixtures of one folder's tests in that folder's conftest.py.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import pytest

import quad_ros  # noqa: F401

#: The folders of test/, each a kind of test and the marker its tests get.
KINDS = ("core", "nodes", "graph", "tools", "packaging")
HERE = Path(__file__).resolve().parent

#: The domain the caller chose, if any: it wins over the reserved ones.
CALLER_DOMAIN = os.environ.get("ROS_DOMAIN_ID")
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
os.environ["RCUTILS_CONSOLE_OUTPUT_FORMAT"] = "[{severity}] [{time}] [{name}]: {message}"


def pytest_collection_modifyitems(config, items):
    """Mark each test with the kind of its folder; a test outside them is an error,
    as no choice by kind would run it."""
    for item in items:
        path = Path(item.path).resolve()
        kind = path.relative_to(HERE).parts[0] if path.is_relative_to(HERE) else None
        if kind not in KINDS:
            raise pytest.UsageError(f"{item.nodeid}: a test module belongs in one of the "
                                    f"folders {', '.join(KINDS)} of test/")
        item.add_marker(kind)


@pytest.fixture(scope="module", autouse=True)
def ros_domain():
    """Reserve an unused ROS domain for this module and put it in ``ROS_DOMAIN_ID``.

    A quad_ros graph started outside the coordinator (``ROS_DOMAIN_ID=3 quad-ros
    run`` in another terminal) holds its domain's claim without the coordinator's
    reservation: such a domain is kept reserved, so as not to be offered again,
    and the next one taken."""
    if CALLER_DOMAIN:
        yield int(CALLER_DOMAIN)
        return
    from domain_coordinator import domain_id  # noqa: PLC0415
    from quad_ros.ros.domain import DomainBusy, DomainClaim  # noqa: PLC0415

    with contextlib.ExitStack() as reserved:
        for _ in range(100):
            domain = reserved.enter_context(domain_id())
            try:
                DomainClaim(domain).release()
            except DomainBusy:
                continue
            break
        else:
            raise RuntimeError("every ROS domain the coordinator offers runs a quad_ros graph")
        os.environ["ROS_DOMAIN_ID"] = str(domain)
        try:
            yield domain
        finally:
            os.environ.pop("ROS_DOMAIN_ID", None)


@pytest.fixture(scope="module")
def ros_args() -> list[str]:
    """The arguments the module's rclpy ``context`` is initialised with; a module
    overrides this fixture to start its nodes from a parameter file."""
    return []


@pytest.fixture(scope="module")
def context(ros_domain, ros_args):
    """An rclpy context of the module's own, on its ROS domain; shut down after the
    module's last test."""
    import rclpy  # noqa: PLC0415  (the core's tests run without ROS)

    ctx = rclpy.Context()
    rclpy.init(args=ros_args, context=ctx)
    yield ctx
    rclpy.try_shutdown(context=ctx)
