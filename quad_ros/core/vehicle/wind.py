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

"""Wind velocity in the world frame (docs/model.md, "Wind"; the course's Q4 wind model).

``v_wind(t) = v_const + v_gradient(t) + v_random(t)``, per ENU axis, in m/s:

- ``v_const``: a steady wind;
- ``v_gradient``: a gust that ramps linearly from 0 at ``t0`` to ``v_max`` at
  ``t1`` and back to 0 at ``t2``;
- ``v_random = v_a·(U − ½)·sin(2πt + φ)``: ``U ~ U(0, 1)`` drawn again every
  ``random_period_s`` and held in between, ``φ ~ U(0, 2π)`` drawn once per axis.

The plant turns this velocity into a force (``F = ½ρC_D A |v_rel| v_rel``, see
:func:`quad_ros.core.vehicle.model.derivative`). :meth:`WindModel.velocity` is a pure
function of time for a given seed: its value at ``t`` does not depend on how
often, or in which order, it was asked before. Plain floats: the plant calls it
at the physics rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from quad_ros.core.params.getters import (ParameterError, get_bool, get_float, get_int,
                                          get_positive, get_vector)
from quad_ros.core.rng import make_rng

Vector3 = tuple[float, float, float]

#: Periods of ``U`` drawn at a time: the stream is consumed in fixed blocks, so
#: the values never depend on which period was asked for first.
_BLOCK_PERIODS = 1024

#: Tolerance, in periods, on the period index of ``t``: a time that lands on a
#: period boundary up to float rounding (0.3 / 0.1 = 2.9999…) counts as the new period.
_INDEX_TOLERANCE = 1e-9


@dataclass(frozen=True)
class WindParams:
    """Wind configuration, the ``wind.*`` parameters of the plant.

    Attributes
    ----------
    enabled : bool
        When false the wind is zero at all times.
    constant_mps : (3,) floats
        ``v_const``, world ENU, m/s.
    gradient_t0_s, gradient_t1_s, gradient_t2_s : float
        Start, peak and end of the gust, s of sim time, ``0 ≤ t0 ≤ t1 ≤ t2``.
    gradient_max_mps : (3,) floats
        ``v_max``, the gust's peak, world ENU, m/s.
    random_amplitude_mps : (3,) floats
        ``v_a`` ≥ 0 per axis, m/s; the random part stays within ``±v_a/2``.
    random_period_s : float
        How long each draw of ``U`` is held, s (> 0).
    seed : int
        The component seed (≥ 0), combined with the run seed by :func:`make_rng`.
    """

    enabled: bool = False
    constant_mps: Vector3 = (0.02, 0.02, 0.0)
    gradient_t0_s: float = 20.0
    gradient_t1_s: float = 30.0
    gradient_t2_s: float = 40.0
    gradient_max_mps: Vector3 = (1.0, 0.5, 0.0)
    random_amplitude_mps: Vector3 = (0.5, 0.5, 0.1)
    random_period_s: float = 0.1
    seed: int = 4

    @classmethod
    def from_params(cls, values: Mapping[str, Any], prefix: str = "wind.") -> "WindParams":
        """Build from the plant's flat parameters (``wind.enabled`` …).

        Raises
        ------
        ParameterError
            Naming the first key that is missing, mistyped or out of range
            (including ``t0 ≤ t1 ≤ t2``).
        """
        p = prefix
        t0 = get_float(values, p + "gradient_t0_s", minimum=0.0)
        t1 = get_float(values, p + "gradient_t1_s", minimum=t0)
        t2 = get_float(values, p + "gradient_t2_s", minimum=t1)
        return cls(
            enabled=get_bool(values, p + "enabled"),
            constant_mps=get_vector(values, p + "constant_mps", 3),  # type: ignore[arg-type]
            gradient_t0_s=t0,
            gradient_t1_s=t1,
            gradient_t2_s=t2,
            gradient_max_mps=get_vector(values, p + "gradient_max_mps",
                                        3),  # type: ignore[arg-type]
            random_amplitude_mps=get_vector(values, p + "random_amplitude_mps", 3,
                                            minimum=0.0),  # type: ignore[arg-type]
            random_period_s=get_positive(values, p + "random_period_s"),
            seed=get_int(values, p + "seed", minimum=0),
        )

    def __post_init__(self) -> None:
        if not self.gradient_t0_s <= self.gradient_t1_s <= self.gradient_t2_s:
            raise ParameterError(
                f"wind gradient times must satisfy t0 <= t1 <= t2, got {self.gradient_t0_s}, "
                f"{self.gradient_t1_s}, {self.gradient_t2_s}")
        if not self.random_period_s > 0.0:
            raise ParameterError(f"wind random period must be > 0, got {self.random_period_s}")


def gradient_fraction(t_s: float, t0_s: float, t1_s: float, t2_s: float) -> float:
    """The gust's shape: 0 before ``t0``, rising to 1 at ``t1``, back to 0 at ``t2``.

    The seed writes the down-ramp as ``v_max (t − t1)/(t1 − t2)``, which starts
    at 0 at ``t1`` and ends at ``−v_max`` at ``t2``, then jumps back to 0: a sign
    slip. The ramp that meets the up-ramp at ``v_max`` and returns to 0 is
    ``v_max (t2 − t)/(t2 − t1)``, used here.

    Parameters
    ----------
    t_s, t0_s, t1_s, t2_s : float
        Time and the gust's start, peak and end, s, ``t0 ≤ t1 ≤ t2``.

    Returns
    -------
    float
        In [0, 1]. A zero-length ramp is a step (no division by zero).
    """
    if t_s <= t0_s or t_s >= t2_s:
        return 0.0
    if t_s < t1_s:
        return (t_s - t0_s) / (t1_s - t0_s)
    return (t2_s - t_s) / (t2_s - t1_s)


class WindModel:
    """The wind velocity as a function of sim time.

    Parameters
    ----------
    params : WindParams
    rng : numpy.random.Generator
        Source of ``φ`` and of every ``U``; build it with
        ``make_rng(run_seed, params.seed)`` (or use :meth:`seeded`).
    """

    def __init__(self, params: WindParams, rng: np.random.Generator) -> None:
        self.params = params
        self._rng = rng
        # φ first, then U in blocks of periods: the stream order is fixed.
        self.phases_rad: Vector3 = tuple(float(v) for v in rng.uniform(0.0, 2.0 * math.pi, 3))
        self._blocks: list[np.ndarray] = []  # U of periods 0, 1, 2, …, each (_BLOCK_PERIODS, 3)
        self._held_index = -1
        self._held_offsets: Vector3 = (0.0, 0.0, 0.0)  # v_a·(U − ½) of the held period

    @classmethod
    def seeded(cls, params: WindParams, run_seed: int) -> "WindModel":
        """The wind of one run: stream ``make_rng(run_seed, params.seed)``."""
        return cls(params, make_rng(run_seed, params.seed))

    def period_index(self, t_s: float) -> int:
        """Index of the ``U`` draw in effect at ``t_s`` (0 for t < 0)."""
        index = math.floor(t_s / self.params.random_period_s + _INDEX_TOLERANCE)
        return index if index > 0 else 0

    def _offsets(self, index: int) -> Vector3:
        """``v_a·(U_index − ½)`` per axis, m/s, drawing further blocks when needed."""
        if index != self._held_index:
            block, row = divmod(index, _BLOCK_PERIODS)
            while block >= len(self._blocks):
                self._blocks.append(self._rng.random((_BLOCK_PERIODS, 3)))
            ax, ay, az = self.params.random_amplitude_mps
            ux, uy, uz = self._blocks[block][row].tolist()
            self._held_offsets = (ax * (ux - 0.5), ay * (uy - 0.5), az * (uz - 0.5))
            self._held_index = index
        return self._held_offsets

    def random_part(self, t_s: float) -> Vector3:
        """``v_random(t)``, world ENU, m/s (enabled or not)."""
        ox, oy, oz = self._offsets(self.period_index(t_s))
        angle = 2.0 * math.pi * t_s
        fx, fy, fz = self.phases_rad
        return (ox * math.sin(angle + fx), oy * math.sin(angle + fy), oz * math.sin(angle + fz))

    def gradient_part(self, t_s: float) -> Vector3:
        """``v_gradient(t)``, world ENU, m/s (enabled or not)."""
        p = self.params
        f = gradient_fraction(t_s, p.gradient_t0_s, p.gradient_t1_s, p.gradient_t2_s)
        mx, my, mz = p.gradient_max_mps
        return (f * mx, f * my, f * mz)

    def velocity(self, t_s: float) -> Vector3:
        """The wind velocity at sim time ``t_s`` (s), world ENU, m/s; zeros when disabled.

        ``v_const + gradient_part(t) + random_part(t)``, written out: the plant
        asks at every physics step, and the three calls were half the time.
        """
        p = self.params
        if not p.enabled:
            return (0.0, 0.0, 0.0)
        index = math.floor(t_s / p.random_period_s + _INDEX_TOLERANCE)
        ox, oy, oz = self._offsets(index if index > 0 else 0)
        angle = 2.0 * math.pi * t_s
        fx, fy, fz = self.phases_rad
        f = gradient_fraction(t_s, p.gradient_t0_s, p.gradient_t1_s, p.gradient_t2_s)
        mx, my, mz = p.gradient_max_mps
        cx, cy, cz = p.constant_mps
        return (cx + f * mx + ox * math.sin(angle + fx),
                cy + f * my + oy * math.sin(angle + fy),
                cz + f * mz + oz * math.sin(angle + fz))
