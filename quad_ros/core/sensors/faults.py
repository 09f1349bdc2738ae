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

"""Sensor faults of a scenario (docs/faults.md): outage, stuck, bias and a burst of outliers.

Each sensor node's ``faults`` parameter group (``/**/gps`` … in
``config/default.yaml``) describes its faults, each over a window of sim time
``[start, end)``: ``outage_s: [40.0, 50.0]``. A window whose end equals its
start (the default ``[0.0, 0.0]``) is no fault. What a bias and an outlier act
on is each sensor's (its ``SPEC.fault_fields`` and its model's
``fault_values``), and so is what it sends in an outage.

* **outage**: the sensor still answers every tick it is due at (the lockstep
  waits for it) but flags each sample invalid, the way ROS messages say so: a
  fix with status NO_FIX, a NaN position and an unknown covariance type; an
  IMU or gyro sample with element 0 of the covariance of each field it
  provides at −1 ("not provided", REP-145) and the message's default values
  (zero vectors, the identity orientation).
* **stuck**: every sample repeats the last one the sensor sent before the
  window (the last one outside an outage; the window's first sample if there
  was none), stamped with the time it is sent.
* **bias**: a constant offset added to each sample, in the field's unit: m in
  ENU on the GPS position, rad on the IMU's roll, pitch and yaw, m/s² on its
  specific force (body axes), rad/s on the gyro rates (body axes).
* **outliers**: an error of the given size (Euclidean norm, per field) in a
  random direction added to every sample in the window.

When windows overlap, an outage wins over everything, a stuck sensor repeats
its held sample whatever the bias or outliers, and bias and outliers add up.

The clean sensor samples every due instant, in and out of the windows, so its
noise stream is drawn exactly as without faults: outside the windows every
sample is the one of the run without faults, bit for bit. The outlier
directions come from a stream of their own (:func:`fault_rng`, from the run
seed and the sensor's seed), drawn only in an outliers window.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

import numpy as np

from quad_ros.core import sensors
from quad_ros.core.params.getters import ParameterError, get_float, get_vector
from quad_ros.core.sensors.spec import SensorModel, SensorSpec, Truth

#: The kinds of fault, each with its window parameter ``faults.<kind>_s``.
FAULT_KINDS = ("outage", "stuck", "bias", "outliers")
#: Prefix of the fault parameters in a sensor node's section.
PREFIX = "faults."

#: Spawn key of the outlier stream: a child of the sensor's own seed sequence,
#: independent of its noise stream (``make_rng(run_seed, seed)``).
_OUTLIER_STREAM = 1


@dataclass(frozen=True)
class Window:
    """A span of sim time ``[start_s, end_s)``; empty when ``end_s == start_s``.

    Samples are matched on whole nanoseconds, as the nodes stamp them, so a
    tick at the boundary is in or out the same way in the graph and in the
    no-ROS loop.
    """

    start_s: float = 0.0
    end_s: float = 0.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "_start_ns", round(self.start_s * 1e9))
        object.__setattr__(self, "_end_ns", round(self.end_s * 1e9))

    @property
    def active(self) -> bool:
        """Whether the window holds any time."""
        return self._end_ns > self._start_ns  # type: ignore[attr-defined]

    @property
    def duration_s(self) -> float:
        """Length of the window, s."""
        return self.end_s - self.start_s

    def contains_ns(self, stamp_ns: int) -> bool:
        """Whether sim time ``stamp_ns`` (ns) lies in ``[start, end)``."""
        return self._start_ns <= stamp_ns < self._end_ns  # type: ignore[attr-defined]


NO_WINDOW = Window()


@dataclass(frozen=True)
class SensorFaults:
    """The faults of one sensor.

    Attributes
    ----------
    sensor : a sensor's name (one of :data:`quad_ros.core.sensors.NAMES`).
    outage, stuck, bias, outliers : the window of each kind (empty: none).
    bias_values : per fault field of the sensor (``SPEC.fault_fields``), the
        offset added in the bias window, in the field's unit.
    outlier_sizes : per field, the size of the error added to each sample in
        the outliers window, in the field's unit (≥ 0).
    """

    sensor: str
    outage: Window = NO_WINDOW
    stuck: Window = NO_WINDOW
    bias: Window = NO_WINDOW
    outliers: Window = NO_WINDOW
    bias_values: tuple[tuple[float, ...], ...] = ()
    outlier_sizes: tuple[float, ...] = ()

    def __post_init__(self) -> None:
        fields = _spec(self.sensor).fault_fields
        if not self.bias_values:
            object.__setattr__(self, "bias_values", tuple((0.0,) * f.size for f in fields))
        if not self.outlier_sizes:
            object.__setattr__(self, "outlier_sizes", (0.0,) * len(fields))
        if len(self.bias_values) != len(fields) or len(self.outlier_sizes) != len(fields) or \
                any(len(b) != f.size for b, f in zip(self.bias_values, fields)):
            raise ParameterError(f"faults of the {self.sensor}: {len(fields)} field(s) take a "
                                 f"bias of {', '.join(str(f.size) for f in fields)} value(s) "
                                 "and an outlier size each")

    def window(self, kind: str) -> Window:
        """The window of fault ``kind`` (one of :data:`FAULT_KINDS`)."""
        if kind not in FAULT_KINDS:
            raise ValueError(f"unknown fault kind '{kind}' (one of {', '.join(FAULT_KINDS)})")
        return getattr(self, kind)

    @property
    def windows(self) -> dict[str, Window]:
        """The active windows, by kind."""
        return {kind: self.window(kind) for kind in FAULT_KINDS if self.window(kind).active}

    @property
    def any(self) -> bool:
        """Whether the sensor has any fault."""
        return bool(self.windows)

    def describe(self) -> str:
        """One line: the active faults and their windows, or ``no faults``."""
        parts = [f"{kind} [{w.start_s:g}, {w.end_s:g}) s" for kind, w in self.windows.items()]
        return f"{self.sensor} faults: {', '.join(parts) or 'none'}"


def _window(values: Mapping[str, Any], key: str) -> Window:
    start, end = get_vector(values, key, 2, minimum=0.0)
    if end < start:
        raise ParameterError(f"parameter '{key}' = [{start}, {end}]: the end {end} s is before "
                             f"the start {start} s (equal values: no fault)")
    return Window(start, end)


def _spec(sensor: str) -> SensorSpec:
    if sensor not in sensors.NAMES:
        raise ParameterError(f"faults: unknown sensor '{sensor}' "
                             f"(one of {', '.join(sensors.NAMES)})")
    return sensors.spec_of(sensor)


def faults_from_params(sensor: str, values: Mapping[str, Any]) -> SensorFaults:
    """The faults of ``sensor`` from its node's flat parameters (``faults.outage_s`` …).

    Raises
    ------
    ParameterError
        One line naming the key: an unknown sensor, a window that is not two
        numbers, a negative time, an end before its start, a bias that is not
        the field's number of finite values, a negative outlier size.
    """
    fields = _spec(sensor).fault_fields
    windows = {kind: _window(values, f"{PREFIX}{kind}_s") for kind in FAULT_KINDS}
    return SensorFaults(
        sensor=sensor, **windows,
        bias_values=tuple(get_vector(values, PREFIX + f.bias_key, f.size) for f in fields),
        outlier_sizes=tuple(get_float(values, PREFIX + f.outlier_key, minimum=0.0)
                            for f in fields))


def fault_rng(run_seed: int, sensor_seed: int) -> np.random.Generator:
    """The outlier stream of a sensor: independent of its noise stream
    (``make_rng(run_seed, sensor_seed)``) and reproducible from the same seeds."""
    sequence = np.random.SeedSequence([int(run_seed), int(sensor_seed)],
                                      spawn_key=(_OUTLIER_STREAM,))
    return np.random.Generator(np.random.PCG64(sequence))


# --- from the clean sample to the faulty one ---------------------------------------------


class FaultInjector:
    """Turns a sensor's clean samples into the faulty ones, sample by sample.

    Parameters
    ----------
    faults : SensorFaults
    rng : numpy.random.Generator
        The outlier stream (:func:`fault_rng`).
    model : SensorModel
        The sensor: which fields of a sample a fault acts on, and its outage sample.
    """

    def __init__(self, faults: SensorFaults, rng: np.random.Generator,
                 model: SensorModel) -> None:
        self.faults = faults
        self.rng = rng
        self.model = model
        #: The last sample sent outside an outage: what a stuck sensor repeats.
        self.held: Any = None

    def reconfigured(self, faults: SensorFaults, model: SensorModel) -> "FaultInjector":
        """The same injector with other faults and sensor (a change at run time): the
        outlier stream carries on, and so does the sample a stuck sensor holds."""
        if faults.sensor != self.faults.sensor:
            raise ValueError(f"faults of the {faults.sensor} for the {self.faults.sensor}")
        other = FaultInjector(faults, self.rng, model)
        other.held = self.held
        return other

    def apply(self, sample: Any, stamp_ns: int) -> Any:
        """The sample the sensor sends at sim time ``stamp_ns`` (ns) for the clean ``sample``."""
        f = self.faults
        if f.bias.contains_ns(stamp_ns) or f.outliers.contains_ns(stamp_ns):
            sample = self._offset(sample, stamp_ns)
        if f.outage.contains_ns(stamp_ns):
            return self.model.invalid_sample()
        if f.stuck.contains_ns(stamp_ns):
            if self.held is None:  # stuck from its first sample on
                self.held = sample
            return self.held
        self.held = sample
        return sample

    def _offset(self, sample: Any, stamp_ns: int) -> Any:
        f = self.faults
        fields = self.model.fault_values(sample)
        if f.bias.contains_ns(stamp_ns):
            for values, bias in zip(fields, f.bias_values):
                for i, offset in enumerate(bias):
                    values[i] += offset
        if f.outliers.contains_ns(stamp_ns):
            for values, size in zip(fields, f.outlier_sizes):
                # One draw per value of the field and sample whatever the size: the
                # stream moves on by the count of samples in the window only.
                direction = self.rng.standard_normal(len(values))
                direction *= size / max(float(np.linalg.norm(direction)), 1e-300)
                for i in range(len(values)):
                    values[i] += float(direction[i])
        return self.model.with_fault_values(sample, fields)


class FaultySensor:
    """A sensor's model (a :class:`~quad_ros.core.sensors.spec.SensorModel`) behind
    its faults, with the model's own interface.

    :meth:`due` is the sensor's schedule; :meth:`measure` takes the clean
    sample (drawing its noise as always) and returns the faulty one of the
    instant :meth:`due` last counted, so callers of a sensor need no change.

    Parameters
    ----------
    sensor : the clean sensor.
    injector : FaultInjector
    """

    def __init__(self, sensor: Any, injector: FaultInjector) -> None:
        self.sensor = sensor
        self.injector = injector
        self._stamp_ns: int | None = None

    @property
    def params(self) -> Any:
        """The clean sensor's parameters."""
        return self.sensor.params

    @property
    def faults(self) -> SensorFaults:
        """The faults applied."""
        return self.injector.faults

    @property
    def rng(self) -> np.random.Generator:
        """The clean sensor's noise stream."""
        return self.sensor.rng

    @property
    def schedule(self) -> Any:
        """The clean sensor's rate schedule."""
        return self.sensor.schedule

    @property
    def rate_hz(self) -> float:
        """Sample rate, Hz."""
        return self.sensor.rate_hz

    def due(self, t_s: float) -> bool:
        """Whether a sample is due at ``t_s`` (s); if so :meth:`measure` samples that instant."""
        if not self.sensor.due(t_s):
            return False
        self._stamp_ns = round(t_s * 1e9)
        return True

    def measure(self, truth: Truth) -> Any:
        """The sample of the instant :meth:`due` last counted, with the faults of
        that instant."""
        if self._stamp_ns is None:
            raise RuntimeError("FaultySensor.measure before any due() instant")
        return self.injector.apply(self.sensor.measure(truth), self._stamp_ns)

    def reconfigured(self, sensor: SensorModel, faults: SensorFaults) -> "FaultySensor":
        """Another clean sensor (new noise or rate) and other faults, for a change
        made at run time: the fault state (outlier stream, held sample) carries on."""
        other = FaultySensor(sensor, self.injector.reconfigured(faults, sensor))
        other._stamp_ns = self._stamp_ns
        return other


def with_faults(sensor: SensorModel, faults: SensorFaults, run_seed: int) -> FaultySensor:
    """``sensor`` (seeded for the run) behind ``faults``, its outlier stream from
    ``run_seed`` and the sensor's own seed (:func:`fault_rng`)."""
    return FaultySensor(sensor, FaultInjector(faults, fault_rng(run_seed, sensor.params.seed),
                                              sensor))

