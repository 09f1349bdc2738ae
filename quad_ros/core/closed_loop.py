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

"""The closed loop without ROS: plant, wind, sensors, estimator, controller and reference.

This is the baseline the node graph is measured against: the same core
objects, called in the same order the lockstep graph calls them, in one
Python loop. At each control tick ``t_k``:

1. the sensors that are due sample the true state at ``t_k``;
2. the estimator predicts from ``t_{k-1}`` with the inputs applied since, then
   takes the new measurements (:meth:`~quad_ros.core.estimation.fusion.TickFusion.fuse`,
   as the estimator node does);
3. the reference is sampled at ``t_k`` and the controller computes ``γ_k`` from
   the estimate (or the truth, or plays open-loop inputs);
4. the plant integrates ``γ_k`` and the wind over ``[t_k, t_{k+1})`` at the
   physics rate.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from quad_ros.core.control.config import controller_config
from quad_ros.core.control.landing import Landing
from quad_ros.core.control.law import ControlLaw
from quad_ros.core.estimation.config import estimator_config
from quad_ros.core.estimation.fusion import tally, tally_reset
from quad_ros.core.metrics.streaming import flight_figures
from quad_ros.core.params.files import load_run_parameters, node_parameters
from quad_ros.core.params.getters import get_bool, get_str
from quad_ros.core.rng import make_rng
from quad_ros.core.sensors.config import sensor_config
from quad_ros.core.sensors.spec import Truth
from quad_ros.core.timing import contact_stamp_ns, tick_stamp_ns
from quad_ros.core.trajectory import trajectory_from_params
from quad_ros.core.vehicle.model import as_commanded
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.vehicle.plant import plant_config
from quad_ros.core.vehicle.wind import WindModel


@dataclass
class SimulationResult:
    """Time series of a closed-loop run, sampled at the control rate (N samples).

    Attributes
    ----------
    time_s : (N,) sim time of each control tick.
    state : (N, 12) true state.
    reference : (N, 12) the setpoint's position and velocity, with the feed-forward
        attitude and yaw the controller derived from it.
    gamma : (N, 4) rotor commands applied over the next period.
    wind_mps : (N, 3) true wind velocity, world frame.
    estimate, covariance : (N, 12) and (N, 12, 12), or ``None`` without estimator.
    contacts : (N, 4): the plant's first contact with the ground after sample ``k − 1``
        and by sample ``k`` (time s, world velocity m/s at impact), NaN where there
        was none; ``None`` when not known (see
        :func:`quad_ros.core.metrics.flight.landing_metrics`).
    extra : ``estimator_counts`` (the estimator node's fusion counts, see
        :func:`quad_ros.core.estimation.fusion.tally`, when there is an estimator),
        ``nis`` (``{channel: (dof, time_s, values)}``: the normalised innovation
        squared of every update whose innovation the filter computed, fused or
        gated, per fusion channel), design figures.
    """

    scenario: str
    seed: int
    time_s: np.ndarray
    state: np.ndarray
    reference: np.ndarray
    gamma: np.ndarray
    wind_mps: np.ndarray
    estimate: np.ndarray | None
    covariance: np.ndarray | None
    vehicle: VehicleParams
    landing_target_m: np.ndarray
    contacts: np.ndarray | None = None
    wall_time_s: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)

    def flight_figures(self) -> dict[str, Any]:
        """``sim_time_s`` and the tracking, estimation and landing figures."""
        return flight_figures(
            self.time_s, self.state, self.reference, self.gamma, self.estimate,
            self.covariance, gamma_min=self.vehicle.gamma_min,
            gamma_max=self.vehicle.gamma_max, landing_target_m=self.landing_target_m,
            contacts=self.contacts)

    def metrics(self) -> dict[str, Any]:
        """The figures of ``metrics.json`` (docs/interface.md, "Outputs") for this run.

        Computed by the accumulators a run read back from its bag goes through
        (:mod:`quad_ros.core.metrics.streaming`), so both give the same figures.
        """
        figures = self.flight_figures()
        sim_time = figures.pop("sim_time_s")
        return {
            "scenario": self.scenario,
            "seed": self.seed,
            "sim_time_s": sim_time,
            "wall_time_s": self.wall_time_s,
            "real_time_factor": sim_time / self.wall_time_s if self.wall_time_s > 0 else None,
            **figures,
        }


def simulate(sections: Mapping[str, Mapping[str, Any]], seed: int | None = None,
             duration_s: float | None = None, law: ControlLaw | None = None
             ) -> SimulationResult:
    """Run the closed loop described by merged parameter sections.

    Parameters
    ----------
    sections : mapping
        ``{node pattern: flat parameters}``, e.g. from
        :func:`quad_ros.core.params.files.load_run_parameters`.
    seed : int, optional
        Run seed; defaults to the ``seed`` parameter.
    duration_s : float, optional
        Sim time to run; defaults to ``scenario.duration_s`` (0: the reference's duration).
    law : ControlLaw, optional
        The control law to fly instead of the one ``controller.law`` names (a law of
        one's own, :class:`~quad_ros.core.control.law.ControlLaw`), inside the
        controller's landing.
    """
    # The nodes' own builders, on each node's parameters.
    shared = node_parameters(sections, "plant")
    plant_cfg = plant_config(shared)
    vehicle = plant_cfg.vehicle
    seed = plant_cfg.seed if seed is None else seed
    scenario = get_str(shared, "scenario.name")
    ratio, dt = plant_cfg.steps_per_tick, plant_cfg.physics_dt_s
    control_dt = ratio * dt

    plant = plant_cfg.make_vehicle()
    wind_params = plant_cfg.wind
    wind = WindModel(wind_params, make_rng(seed, wind_params.seed))
    wind_on = wind_params.enabled

    reference = trajectory_from_params(node_parameters(sections, "reference"))
    if duration_s is None:
        duration_s = plant_cfg.duration_s or reference.duration_s
    ticks = int(round(duration_s / control_dt)) + 1

    control = controller_config(node_parameters(sections, "controller"))
    feedback, controller = control.feedback, control.law
    if law is not None:
        controller = Landing(law, vehicle, controller.settings, controller.period_s)
    fixed_gamma = control.open_loop_gamma

    use_estimator = get_bool(shared, "scenario.estimator") or feedback == "estimate"
    estimator = fusion = None
    counts: dict[str, int] = {}
    nis: dict[str, tuple[int, list[float], list[float]]] = {}
    if use_estimator:
        estimator_cfg = estimator_config(node_parameters(sections, "estimator"))
        estimator = estimator_cfg.make_filter()
        fusion = estimator_cfg.fusion
        counts = fusion.new_counts()
        # Each behind its faults, as the sensor nodes build them.
        sensors = [(spec.name, sensor_config(spec.name, node_parameters(sections, spec.name))
                    .make_sensor(seed)) for spec in fusion.sensors]

    # Rows collected as Python lists and made arrays once at the end: a row
    # assignment into a numpy array costs about a microsecond each.
    states, references, gammas, winds, estimates, covariances = [], [], [], [], [], []
    # The plant's contacts with the ground, as its node publishes them (stamped in
    # whole nanoseconds): row k the first one of the period that ends at tick k.
    contacts = np.full((ticks, 4), np.nan)

    gamma = fixed_gamma
    wind_at = wind.velocity if wind_on else None
    started = time.perf_counter()
    for k in range(ticks):
        t = k * control_dt
        x = plant.state
        if estimator is not None:
            if k > 0:
                estimator.predict(gamma)
            truth = Truth(x, plant.acceleration_mps2, vehicle.gravity_mps2)
            samples = {name: sensor.measure(truth) for name, sensor in sensors if sensor.due(t)}
            # The command applied since the last tick (none before the first).
            for update in fusion.fuse(estimator, samples, gamma if k > 0 else None,
                                      estimator_cfg.datum):
                if update.error is not None:  # the core's own samples: a bug, not an input
                    raise update.error
                tally(counts, update.channel.name, update.outcome)
                if update.reset:
                    tally_reset(counts, update.channel.name)
                if update.nis is not None:
                    _, times, values = nis.setdefault(update.channel.name,
                                                      (update.channel.dof, [], []))
                    times.append(t)
                    values.append(update.nis)
        setpoint = reference.sample(t)
        # As floats: the controller's arithmetic on numpy scalars costs several times more.
        estimate = estimator.x.tolist() if estimator is not None else None
        if feedback == "open_loop":
            gamma = fixed_gamma
            r = controller.reference(setpoint)
        else:
            gamma, r = controller.track(estimate if feedback == "estimate" else x, setpoint)
        # What the plant and the filter get through rotor_cmd (rotor speeds √γ).
        gamma = as_commanded(gamma)

        states.append(x)
        references.append([*setpoint.position_m, *r[3:]])  # the setpoint, not the landing press
        gammas.append(gamma)
        winds.append(wind.velocity(t))
        if estimator is not None:
            estimates.append(estimate)
            covariances.append(estimator.P)

        # Without wind the plant has no air model (the course template, Q1–Q3).
        plant.advance(gamma, dt, ratio, wind_at)
        touched = plant.take_contacts()
        if touched and k + 1 < ticks:
            stamp_ns = contact_stamp_ns(touched[0].time_s, tick_stamp_ns(k + 1, ratio, dt))
            contacts[k + 1] = (stamp_ns * 1e-9, *touched[0].velocity_mps)
    result = SimulationResult(
        scenario=scenario, seed=seed, time_s=np.arange(ticks) * control_dt,
        state=np.array(states, dtype=float).reshape(ticks, 12),
        reference=np.array(references, dtype=float).reshape(ticks, 12),
        gamma=np.array(gammas, dtype=float).reshape(ticks, 4),
        wind_mps=np.array(winds, dtype=float).reshape(ticks, 3),
        estimate=np.array(estimates, dtype=float) if estimator else None,
        covariance=np.array(covariances, dtype=float) if estimator else None,
        vehicle=vehicle,
        landing_target_m=np.asarray(reference.sample(reference.duration_s).position_m),
        contacts=contacts,
        extra={**controller.law.figures(),
               **({"estimator_counts": counts,
                   "nis": {channel: (dof, np.array(times), np.array(values))
                           for channel, (dof, times, values) in nis.items()}}
                        if estimator else {})},
    )
    result.wall_time_s = time.perf_counter() - started
    return result


def run_scenario(name: str, seed: int = 0, profile: str = "default",
                 duration_s: float | None = None) -> SimulationResult:
    """Run a shipped scenario (``config/scenarios/NAME.yaml``) in the core closed loop."""
    return simulate(load_run_parameters(name, profile), seed=seed, duration_s=duration_s)
