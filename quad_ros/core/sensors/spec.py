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

"""What a sensor is: the interface each module of :mod:`quad_ros.core.sensors` implements.

A sensor is one module holding three things:

* its parameters, a frozen dataclass with ``from_params(values)`` built from
  its node's flat parameters (``<name>_rate_hz``, its noise, ``seed``);
* its model, a :class:`SensorModel`: when it samples (:class:`RateSchedule`),
  what it measures of the :class:`Truth` of a tick with its noise, and which
  fields of a sample its faults act on;
* ``SPEC``, a :class:`SensorSpec`: its name, the message it publishes and how
  a sample fills that message's fields, the truth it needs, its fault fields,
  and its fusion :class:`Channel` objects, each an update of the estimator
  with its degrees of freedom, gate and ``fuse`` function.

Everything else is derived from the specifications: the registry's sensor
nodes and the estimator's subscriptions, the estimator's update order, the
fault parameters, the upper bounds of the rates, the NIS and ANIS degrees of
freedom, the bench and the command line's help. Noise is zero-mean Gaussian,
independent per channel and per sample; every 3×3 covariance is 9 floats,
row-major, as ``sensor_msgs`` carries it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from quad_ros.core.geodesy import GeodeticDatum
from quad_ros.core.params.getters import ParameterError, get_int, get_positive
from quad_ros.core.rng import make_rng

Vector3 = tuple[float, float, float]
Covariance9 = tuple[float, float, float, float, float, float, float, float, float]

#: Covariance of a field the sensor does not measure (REP-145: element 0 is −1).
UNKNOWN_COVARIANCE: Covariance9 = (-1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)

#: Tolerance, in samples, on the sample index of a time: ``t·rate`` that is an
#: integer up to float rounding (0.3·10 = 2.9999…) counts as that sample.
_INDEX_TOLERANCE = 1e-9


def diagonal_covariance(sigmas: Sequence[float]) -> Covariance9:
    """Row-major 3×3 covariance ``diag(σ²)`` from three standard deviations."""
    sx, sy, sz = sigmas
    return (sx * sx, 0.0, 0.0, 0.0, sy * sy, 0.0, 0.0, 0.0, sz * sz)


def rate_parameter(values: Mapping[str, Any], sensor: str) -> float:
    """A sensor's sample rate, Hz: the shared ``<sensor>_rate_hz`` (> 0)."""
    return get_positive(values, f"{sensor}_rate_hz")


def seed_parameter(values: Mapping[str, Any]) -> int:
    """A sensor's component seed: its node's ``seed`` (≥ 0)."""
    return get_int(values, "seed", minimum=0)


class RateSchedule:
    """When a sensor samples: at ``t = n / rate_hz``, n = 0, 1, 2, …

    Sample instants come from an integer count, not from adding periods, so
    they stay exact over long runs: stepping ``T`` seconds from ``t = 0``
    (excluded ``T``) gives exactly ``rate·T`` samples when that is an integer.

    Parameters
    ----------
    rate_hz : float
        Sample rate, Hz (> 0).
    """

    def __init__(self, rate_hz: float) -> None:
        if not rate_hz > 0.0 or not math.isfinite(rate_hz):
            raise ParameterError(f"sample rate must be a finite number > 0, got {rate_hz}")
        self.rate_hz = float(rate_hz)
        self.next_index = 0

    @property
    def period_s(self) -> float:
        """Time between samples, s."""
        return 1.0 / self.rate_hz

    @property
    def next_time_s(self) -> float:
        """Sim time of the next sample instant, s."""
        return self.next_index / self.rate_hz

    def due(self, t_s: float) -> bool:
        """Whether a sample is due at ``t_s``; if so, the instant counts as taken.

        Call it at every time step, with non-decreasing times. When several
        sample instants passed since the last call (a coarse caller), it answers
        true once and skips to the next instant after ``t_s``: a sensor does not
        produce a burst of stale samples.
        """
        index = math.floor(t_s * self.rate_hz + _INDEX_TOLERANCE)
        if index < self.next_index:
            return False
        self.next_index = index + 1
        return True

    def reset(self, t_s: float = 0.0) -> None:
        """Start again: the next sample is the first instant at or after ``t_s``."""
        self.next_index = max(0, math.ceil(t_s * self.rate_hz - _INDEX_TOLERANCE))


def due_at(rate_hz: float, t_s: float, previous_t_s: float | None) -> bool:
    """Whether a sensor at ``rate_hz`` samples at the tick ``t_s``, the tick before
    being at ``previous_t_s`` (``None`` for the first tick): what its
    :class:`RateSchedule`, asked at every tick, answers there."""
    schedule = RateSchedule(rate_hz)
    if previous_t_s is not None:
        schedule.due(previous_t_s)  # the schedule after the tick before, whatever it said
    return schedule.due(t_s)


@dataclass(frozen=True, slots=True)
class Truth:
    """What the plant tells the sensors at a tick.

    Attributes
    ----------
    state : sequence of 12 floats, the true state (:mod:`quad_ros.core.vehicle.model`).
    acceleration_mps2 : 3 floats, the true acceleration ``p̈``, world frame, m/s².
    gravity_mps2 : float, g, m/s² (gravity is ``(0, 0, −g)`` in ENU).
    """

    state: Sequence[float]
    acceleration_mps2: Sequence[float] = (0.0, 0.0, 0.0)
    gravity_mps2: float = 9.8


class SensorModel:
    """Base of a sensor's model: its parameters, schedule and noise stream.

    Parameters
    ----------
    params
        The sensor's parameters (``rate_hz``, ``seed`` and its noise).
    rng : numpy.random.Generator
        The noise stream (:func:`quad_ros.core.rng.make_rng` of the run seed and
        ``params.seed``; :meth:`seeded` builds it).

    A subclass implements :meth:`measure` and says which fields of a sample its
    faults act on (:meth:`fault_values`, :meth:`with_fault_values`) and what it
    sends in an outage (:meth:`invalid_sample`).
    """

    def __init__(self, params: Any, rng: np.random.Generator) -> None:
        self.params = params
        self.rng = rng
        self.schedule = RateSchedule(params.rate_hz)

    @classmethod
    def seeded(cls, params: Any, run_seed: int) -> "SensorModel":
        """The sensor of one run: noise stream ``make_rng(run_seed, params.seed)``."""
        return cls(params, make_rng(run_seed, params.seed))

    @property
    def rate_hz(self) -> float:
        """Sample rate, Hz."""
        return self.params.rate_hz

    def due(self, t_s: float) -> bool:
        """Whether a sample is due at ``t_s`` (see :meth:`RateSchedule.due`)."""
        return self.schedule.due(t_s)

    def measure(self, truth: Truth) -> Any:
        """A noisy sample of ``truth``."""
        raise NotImplementedError

    def fault_values(self, sample: Any) -> list[list[float]]:
        """The values of each of the spec's fault fields in ``sample``, in their units."""
        raise NotImplementedError

    def with_fault_values(self, sample: Any, values: Sequence[Sequence[float]]) -> Any:
        """``sample`` with its fault fields set to ``values``."""
        raise NotImplementedError

    def invalid_sample(self) -> Any:
        """What the sensor sends in an outage: a sample flagged invalid the ROS way."""
        raise NotImplementedError


@dataclass(frozen=True)
class Fusion:
    """What an update needs beside its measurement.

    Attributes
    ----------
    gate : float, the largest normalised innovation squared fused (``inf``: no gate).
    gamma : the inputs applied since the last tick (``None`` before the first command).
    datum : GeodeticDatum, the ``map`` frame's origin.
    """

    gate: float
    gamma: Sequence[float] | None
    datum: GeodeticDatum


@dataclass(frozen=True)
class Channel:
    """One update of the estimator from a sensor's sample, counted on its own.

    Attributes
    ----------
    name : str, the counts' prefix (``<name>_accepted``, ``<name>_rejected_<reason>``).
    dof : int, the values it measures: the degrees of freedom of its NIS.
    gate_key : str, its gate in standard deviations, ``innovation_gate.<gate_key>``
        of the estimator.
    label : str, what the update is, for log lines (``GPS fix``).
    fuse : ``fuse(filter, sample, fusion) -> outcome``: the sample's fields
        checked (:mod:`quad_ros.core.sensors.checks`) and fused; never raises for
        bad values, returns ``accepted`` or why not.
    enabled_by : str or None, the estimator's boolean parameter that switches it
        on (``use_specific_force``); ``None``: always fused.
    needs_command : bool, fused only once a command has been applied.
    """

    name: str
    dof: int
    gate_key: str
    label: str
    fuse: Callable[[Any, Any, Fusion], str]
    enabled_by: str | None = None
    needs_command: bool = False

    def enabled(self, estimator_values: Mapping[str, Any]) -> bool:
        """Whether the estimator with these parameters fuses this channel."""
        return self.enabled_by is None or bool(estimator_values.get(self.enabled_by, False))


@dataclass(frozen=True)
class FaultField:
    """A field of a sample that a bias or an outlier acts on.

    Attributes
    ----------
    bias_key, outlier_key : its ``faults.*`` parameters: the offset added in the
        bias window (``size`` numbers) and the size of the error added in the
        outliers window (a Euclidean norm), in the field's unit.
    size : int, its number of values.
    """

    bias_key: str
    outlier_key: str
    size: int = 3


@dataclass(frozen=True)
class SensorSpec:
    """A sensor of the graph, described once (see the module docstring).

    Attributes
    ----------
    name : str, its node, YAML section and executable (``ros2 run quad_ros <name>``);
        its rate is the shared ``<name>_rate_hz``.
    summary : str, what it measures, for the registry.
    topic : str, what it publishes, relative to the vehicle namespace.
    message : str, the ROS type of that topic (``sensor_msgs/msg/NavSatFix``).
    fields : ``{message field: sample attribute}``; the message's other fields
        are those of a field not measured (REP-145), see :mod:`quad_ros.ros.conversions`.
    inputs : the truth it needs: ``odom`` (``ground_truth/odom``) and, if it
        measures accelerations, ``accel`` (``ground_truth/accel``).
    params : its parameters' class (``from_params(values)``).
    model : its :class:`SensorModel` class.
    sample : the class of its samples (the message's fields, in the core).
    channels : its fusion channels, in the order they are fused.
    fault_fields : the fields its bias and outliers act on.
    """

    name: str
    summary: str
    topic: str
    message: str
    fields: Mapping[str, str]
    inputs: tuple[str, ...]
    params: Any
    model: type
    sample: type
    channels: tuple[Channel, ...]
    fault_fields: tuple[FaultField, ...] = field(default=())

    def make(self, params: Any, run_seed: int) -> SensorModel:
        """The clean model of one run (noise stream from the run seed and its own)."""
        return self.model.seeded(params, run_seed)

    def fused_channels(self, estimator_values: Mapping[str, Any]) -> tuple[Channel, ...]:
        """The channels the estimator with these parameters fuses."""
        return tuple(c for c in self.channels if c.enabled(estimator_values))
