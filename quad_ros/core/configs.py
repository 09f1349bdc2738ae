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

"""Each node's parameters, parsed once into the typed configuration it runs with.

One builder per node: the node calls it on its ROS parameters (at start and for
every change, refusing what raises :class:`ParameterError`), and the no-ROS
loop (:func:`quad_ros.core.simulation.simulate`) calls the same builders on
the same files, so the two cannot read a value differently. The reference
has its builder beside its model (``trajectory_from_params``); the sensors'
one (:func:`sensor_config`) joins each sensor's model parameters
(``GpsParams.from_params`` …) and its faults (:mod:`quad_ros.core.faults`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Mapping

from quad_ros.core.control.lqr import LandingSettings, TrackingController
from quad_ros.core.sensors.faults import FaultySensor, SensorFaults, faults_from_params, with_faults
from quad_ros.core.vehicle.linearize import hover_trim, linear_dynamics
from quad_ros.core.vehicle.model import Quadcopter, clamp_inputs
from quad_ros.core.params.getters import (ParameterError, get_bool, get_float, get_int,
                                          get_positive, get_str, get_vector)
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.rng import make_rng
from quad_ros.core.sensors.models import (GeodeticDatum, GpsParams, GpsSensor, GyroParams,
                                          GyroSensor, ImuParams, ImuSensor)
from quad_ros.core.vehicle.wind import WindParams

if TYPE_CHECKING:
    from quad_ros.core.control.design import ControllerDesign

FEEDBACK_CHOICES = ("estimate", "ground_truth", "open_loop")
#: The sensors the estimator fuses, in its update order.
SENSORS = ("gps", "imu", "gyro")


def control_ratio(physics_rate_hz: float, control_rate_hz: float) -> int:
    """Physics steps per control period; the rates must divide exactly."""
    ratio = physics_rate_hz / control_rate_hz
    if ratio < 1 or abs(ratio - round(ratio)) > 1e-9:
        raise ParameterError(
            f"parameter 'physics_rate_hz' = {physics_rate_hz} must be a whole multiple of "
            f"'control_rate_hz' = {control_rate_hz}")
    return int(round(ratio))


def tick_stamp_ns(tick: int, steps_per_tick: int, physics_dt_s: float) -> int:
    """Sim time of lockstep tick ``tick`` in whole nanoseconds: ``tick`` control
    periods of ``steps_per_tick`` physics steps of ``physics_dt_s``. The plant
    stamps its ticks with it and the nodes that expect ticks compute them with it,
    so the integers agree exactly."""
    return int(round(tick * steps_per_tick * physics_dt_s * 1e9))


def contact_stamp_ns(time_s: float, tick_ns: int) -> int:
    """The stamp of a contact with the ground at ``time_s`` (s), reported with the
    tick stamped ``tick_ns`` that follows it: whole nanoseconds, never after that tick.
    The plant stamps its touchdowns with it, the no-ROS loop its contacts."""
    return min(int(round(time_s * 1e9)), tick_ns)


def open_loop_inputs(vehicle: VehicleParams, values: Mapping[str, Any]) -> list[float]:
    """Fixed inputs ``γ_i = scale·mg/(4k) + offset_i`` of the open-loop scenarios (Q1, Q2)."""
    scale = get_float(values, "open_loop_hover_scale", minimum=0.0)
    offset = get_vector(values, "open_loop_offset", 4)
    return clamp_inputs([scale * vehicle.hover_gamma + o for o in offset], vehicle)


def _timing(values: Mapping[str, Any]) -> tuple[int, float]:
    """(physics steps per control tick, physics step in s)."""
    physics_rate = get_positive(values, "physics_rate_hz")
    return (control_ratio(physics_rate, get_positive(values, "control_rate_hz")),
            1.0 / physics_rate)


# --- the plant -------------------------------------------------------------------------


@dataclass
class PlantConfig:
    """What the plant runs with."""

    vehicle: VehicleParams
    physics_dt_s: float
    steps_per_tick: int
    model: str
    initial_state: tuple[float, ...]
    wind: WindParams
    seed: int
    lockstep: bool
    realtime_factor: float
    duration_s: float
    autostart: bool
    tick_timeout_s: float
    own_clock: bool

    def make_vehicle(self) -> Quadcopter:
        """The simulated vehicle at its initial state (the linear twin: the Jacobian
        at hover there)."""
        dynamics = None
        if self.model == "linear":
            x0, u0 = hover_trim(self.vehicle, self.initial_state[0:3])
            dynamics = linear_dynamics(self.vehicle, x0, u0)
        return Quadcopter(self.vehicle, self.initial_state, dynamics)


def plant_config(values: Mapping[str, Any]) -> PlantConfig:
    """The plant's parameters as a :class:`PlantConfig`; raise :class:`ParameterError`."""
    steps, physics_dt = _timing(values)
    return PlantConfig(
        vehicle=VehicleParams.from_params(values),
        physics_dt_s=physics_dt,
        steps_per_tick=steps,
        model=get_str(values, "model", choices=("nonlinear", "linear")),
        initial_state=get_vector(values, "initial_state", 12),
        wind=WindParams.from_params(values),
        seed=get_int(values, "run_seed", minimum=0),
        lockstep=get_bool(values, "lockstep"),
        realtime_factor=get_float(values, "realtime_factor", minimum=0.0,
                                  exclusive_minimum=True),
        duration_s=get_float(values, "scenario.duration_s", minimum=0.0),
        autostart=get_bool(values, "autostart"),
        tick_timeout_s=get_float(values, "tick_timeout_s", minimum=0.01, maximum=3600.0),
        own_clock=get_str(values, "clock", choices=("own", "follow")) == "own",
    )


# --- the sensors -----------------------------------------------------------------------

#: Each sensor node's parameters and model, by role.
SENSOR_MODELS: dict[str, tuple[Any, Any]] = {
    "gps": (GpsParams, GpsSensor), "imu": (ImuParams, ImuSensor), "gyro": (GyroParams, GyroSensor)}


@dataclass(frozen=True)
class SensorConfig:
    """What a sensor node runs with: its model's parameters and its faults."""

    role: str
    params: Any
    faults: SensorFaults

    def make_sensor(self, run_seed: int, rng: Any = None) -> FaultySensor:
        """The sensor of one run behind its faults: noise stream ``rng``, or
        ``make_rng(run_seed, params.seed)``; outlier stream from the same seeds."""
        model = SENSOR_MODELS[self.role][1]
        sensor = model(self.params, make_rng(run_seed, self.params.seed) if rng is None else rng)
        return with_faults(sensor, self.faults, run_seed)


def sensor_config(role: str, values: Mapping[str, Any]) -> SensorConfig:
    """A sensor node's parameters as a :class:`SensorConfig`; raise :class:`ParameterError`."""
    if role not in SENSOR_MODELS:
        raise ParameterError(f"unknown sensor '{role}' (one of {', '.join(SENSOR_MODELS)})")
    return SensorConfig(role, SENSOR_MODELS[role][0].from_params(values),
                        faults_from_params(role, values))


# --- the estimator ---------------------------------------------------------------------


@dataclass
class EstimatorConfig:
    """What the estimator runs with."""

    vehicle: VehicleParams
    dt_s: float
    steps_per_tick: int
    physics_dt_s: float
    values: dict
    initial_state: tuple[float, ...]
    rates_hz: dict
    datum: GeodeticDatum
    #: The last tick of the scenario (no end when its duration is 0), ns.
    final_stamp_ns: float

    def make_filter(self, state=None):
        """The filter (the kind and tuning of ``values``), at ``state`` or the initial one."""
        from quad_ros.core.estimation.settings import estimator_from_params  # noqa: PLC0415

        return estimator_from_params(self.vehicle, self.values, self.dt_s,
                                     self.initial_state if state is None else state)


def estimator_config(values: Mapping[str, Any]) -> EstimatorConfig:
    """The estimator's parameters as an :class:`EstimatorConfig`; raise :class:`ParameterError`."""
    # Imported here, as the design below: scipy.linalg takes half a second to import,
    # and the plant and the sensors, which import this module, need neither.
    from quad_ros.core.estimation.settings import estimator_from_params  # noqa: PLC0415

    vehicle = VehicleParams.from_params(values)
    steps, physics_dt = _timing(values)
    dt = steps * physics_dt
    initial_state = get_vector(values, "initial_state", 12)
    estimator_from_params(vehicle, values, dt, initial_state)  # validates the filter keys
    duration = get_float(values, "scenario.duration_s", minimum=0.0)
    return EstimatorConfig(
        final_stamp_ns=(tick_stamp_ns(round(duration / dt), steps, physics_dt)
                        if duration > 0.0 else float("inf")),
        vehicle=vehicle, dt_s=dt, steps_per_tick=steps, physics_dt_s=physics_dt,
        values=dict(values), initial_state=initial_state,
        rates_hz={name: get_positive(values, f"{name}_rate_hz") for name in SENSORS},
        datum=GeodeticDatum(
            latitude_deg=get_float(values, "map_datum.latitude_deg", minimum=-90, maximum=90),
            longitude_deg=get_float(values, "map_datum.longitude_deg", minimum=-180,
                                    maximum=180),
            altitude_m=get_float(values, "map_datum.altitude_m")))


# --- the controller --------------------------------------------------------------------


@dataclass
class ControllerConfig:
    """The control law and where its feedback comes from."""

    feedback: str
    design: ControllerDesign
    law: TrackingController
    open_loop_gamma: list[float]


def landing_settings(values: Mapping[str, Any]) -> LandingSettings:
    """The controller's ``landing.*`` parameters; raise :class:`ParameterError`."""
    return LandingSettings(
        press_m=get_float(values, "landing.press_m", minimum=0.0),
        descent_height_m=get_float(values, "landing.descent_height_m", minimum=0.0),
        max_descent_speed_mps=get_positive(values, "landing.max_descent_speed_mps"),
        touchdown_height_m=get_float(values, "landing.touchdown_height_m", minimum=0.0),
        touchdown_speed_mps=get_float(values, "landing.touchdown_speed_mps", minimum=0.0),
        touchdown_hold_s=get_float(values, "landing.touchdown_hold_s", minimum=0.0))


def controller_config(values: Mapping[str, Any]) -> ControllerConfig:
    """The controller's parameters as a :class:`ControllerConfig`; raise :class:`ParameterError`."""
    from quad_ros.core.control.design import design_from_params  # noqa: PLC0415

    vehicle = VehicleParams.from_params(values)
    steps, physics_dt = _timing(values)
    period = steps * physics_dt
    design = design_from_params(vehicle, values, period)
    return ControllerConfig(
        feedback=get_str(values, "feedback", choices=FEEDBACK_CHOICES),
        design=design,
        law=TrackingController(vehicle, design.K, get_bool(values, "use_feed_forward"),
                               landing_settings(values), period),
        open_loop_gamma=open_loop_inputs(vehicle, values),
    )
