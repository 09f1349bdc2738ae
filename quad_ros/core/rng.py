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

"""Seeded random streams: one run seed plus each component's own seed.

Every random component (wind, each sensor) takes a :class:`numpy.random.Generator`.
Building it from the pair ``(run_seed, component_seed)`` through a
:class:`numpy.random.SeedSequence` gives streams that are reproducible for a
given run seed, independent between components, and different between runs.
"""

from __future__ import annotations

import numpy as np

from quad_ros.core.params.getters import ParameterError


def make_rng(run_seed: int, component_seed: int) -> np.random.Generator:
    """The random stream of one component in one run.

    Parameters
    ----------
    run_seed : int
        Seed of the whole run (``quad-ros run --seed N``), ≥ 0.
    component_seed : int
        The component's own ``seed`` parameter, ≥ 0.

    Returns
    -------
    numpy.random.Generator
        PCG64 generator seeded with the entropy ``[run_seed, component_seed]``.

    Raises
    ------
    ParameterError
        If either seed is not a non-negative integer.
    """
    for name, seed in (("run seed", run_seed), ("component seed", component_seed)):
        if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
            raise ParameterError(f"{name} must be a non-negative integer, got {seed!r}")
    return np.random.default_rng([int(run_seed), int(component_seed)])
