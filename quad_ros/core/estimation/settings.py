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

"""The filters built from the ``estimator`` parameters."""

from __future__ import annotations

import math
from typing import Any, Mapping, Sequence

import numpy as np

from quad_ros.core.control.design import discretize
from quad_ros.core.estimation.filters import ExtendedKalmanFilter, HoverKalmanFilter, finite_vector
from quad_ros.core.estimation.noise import (discrete_process_noise, initial_covariance,
                                            process_noise_density)
from quad_ros.core.params.getters import ParameterError, get_bool, get_float, get_str
from quad_ros.core.vehicle.linearize import hover_jacobians, hover_trim
from quad_ros.core.vehicle.model import STATE_SIZE
from quad_ros.core.vehicle.params import VehicleParams


#: Values of the ``filter`` parameter.
FILTER_CHOICES = ("kf", "ekf")


class EstimatorSettings:
    """The validated ``estimator`` section.

    Attributes
    ----------
    filter : str, ``kf`` or ``ekf``.
    clamp_to_ground : bool.
    ground_height_m : float or None, from ``ground_contact.*`` (None: not enabled).
    noise_density : (12, 12) ``Q_c`` (see :func:`process_noise_density`).
    P0 : (12, 12) initial covariance.

    What the filter fuses and how each update is gated is the fusion's
    (:class:`quad_ros.core.estimation.fusion.TickFusion`).
    """

    def __init__(self, values: Mapping[str, Any]) -> None:
        self.filter = get_str(values, "filter", choices=FILTER_CHOICES)
        self.clamp_to_ground = get_bool(values, "clamp_to_ground")
        height = get_float(values, "ground_contact.height_m", minimum=0.0)
        self.ground_height_m = height if get_bool(values, "ground_contact.enabled") else None
        self.noise_density = process_noise_density(values)
        self.P0 = initial_covariance(values)


def _checked_setup(estimator_values: Mapping[str, Any], dt_s: float,
                   initial_state: Any) -> tuple[EstimatorSettings, np.ndarray]:
    settings = EstimatorSettings(estimator_values)
    if isinstance(dt_s, bool) or not isinstance(dt_s, (int, float)) or not (
            math.isfinite(dt_s) and dt_s > 0.0):
        raise ParameterError(f"estimator period dt_s = {dt_s!r} must be a finite number > 0")
    try:
        x0 = finite_vector(initial_state, STATE_SIZE, "initial_state")
    except ValueError:
        raise ParameterError(
            f"parameter 'initial_state' must be {STATE_SIZE} finite numbers") from None
    return settings, x0


def _hover_model(vehicle: VehicleParams, settings: EstimatorSettings, dt_s: float
                 ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """``(Ad, Bd, u0, Q)`` of the hover model over one period; ``Q`` by Van Loan."""
    _, u0 = hover_trim(vehicle)
    A, B = hover_jacobians(vehicle)
    Ad, Bd = discretize(A, B, dt_s)
    _, Q = discrete_process_noise(A, settings.noise_density, dt_s)
    return Ad, Bd, u0, Q


def kalman_filter_from_params(vehicle: VehicleParams, estimator_values: Mapping[str, Any],
                              dt_s: float, initial_state: Sequence[float]) -> HoverKalmanFilter:
    """The linear hover filter from the ``estimator`` parameters (``filter`` is not read).

    Parameters
    ----------
    vehicle : VehicleParams
    estimator_values : mapping
        Flat parameters of the estimator node (``process_sigma.*``,
        ``initial_sigma.*``, ``clamp_to_ground``, ``ground_contact.*``, ``filter``).
    dt_s : float
        Filter period, s (the control period).
    initial_state : sequence of 12 floats
        Prior mean; ``P0`` from ``initial_sigma.*`` is its covariance.

    Raises
    ------
    ParameterError
        Naming the key that is missing or out of range.
    """
    settings, x0 = _checked_setup(estimator_values, dt_s, initial_state)
    Ad, Bd, u0, Q = _hover_model(vehicle, settings, dt_s)
    return HoverKalmanFilter(Ad, Bd, u0, Q, settings.P0, x0, vehicle=vehicle,
                             clamp_to_ground=settings.clamp_to_ground,
                             ground_height_m=settings.ground_height_m)


def extended_kalman_filter_from_params(vehicle: VehicleParams,
                                       estimator_values: Mapping[str, Any], dt_s: float,
                                       initial_state: Sequence[float]) -> ExtendedKalmanFilter:
    """The EKF from the ``estimator`` parameters; arguments as :func:`kalman_filter_from_params`."""
    settings, x0 = _checked_setup(estimator_values, dt_s, initial_state)
    _, _, _, Q = _hover_model(vehicle, settings, dt_s)
    return ExtendedKalmanFilter(vehicle, dt_s, Q, settings.P0, x0,
                                clamp_to_ground=settings.clamp_to_ground,
                                ground_height_m=settings.ground_height_m)


def estimator_from_params(vehicle: VehicleParams, estimator_values: Mapping[str, Any],
                          dt_s: float, initial_state: Sequence[float]
                          ) -> HoverKalmanFilter | ExtendedKalmanFilter:
    """The filter the ``filter`` parameter selects (``kf`` or ``ekf``), built from parameters."""
    kind = get_str(estimator_values, "filter", choices=FILTER_CHOICES)
    build = kalman_filter_from_params if kind == "kf" else extended_kalman_filter_from_params
    return build(vehicle, estimator_values, dt_s, initial_state)
