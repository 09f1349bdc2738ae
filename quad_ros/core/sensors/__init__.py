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

"""The sensors: one module each, described once by its ``SPEC`` (:mod:`.spec`).

:data:`NAMES` is the catalog: every sensor, in the order the estimator fuses
them. Adding a sensor is one module in this folder (its parameters, model and
``SPEC``, :mod:`.gyro` is the smallest to start from) and its name here; its
node, its topic in the registry, its fault parameters, its rate bound and its
fusion follow from the specification. A sensor's module is imported when its
specification is first asked for (:func:`spec_of`), so what needs the names only
(``setup.py``'s executables, the registry's roles, ``--help``) imports no numpy.
"""

from __future__ import annotations

import importlib
from functools import cache
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from quad_ros.core.sensors.spec import SensorSpec

#: Every sensor, in the order the estimator fuses them.
NAMES = ("gps", "imu", "gyro", "baro")


@cache
def spec_of(name: str) -> SensorSpec:
    """The specification of sensor ``name`` (one of :data:`NAMES`)."""
    if name not in NAMES:
        raise KeyError(f"unknown sensor '{name}' (one of {', '.join(NAMES)})")
    return importlib.import_module(f"{__name__}.{name}").SPEC


def specs() -> tuple[SensorSpec, ...]:
    """Every sensor's specification, in :data:`NAMES` order."""
    return tuple(spec_of(name) for name in NAMES)
