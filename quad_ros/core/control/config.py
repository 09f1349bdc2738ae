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

"""What the controller runs with: its control law with the landing around it, and its feedback.

:func:`controller_config` is the controller node's builder and the no-ROS
loop's: the law the read-only ``law`` parameter names in
:data:`quad_ros.core.control.LAWS`, built from the controller's parameters,
wrapped in the landing of ``landing.*``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Mapping

from quad_ros.core.control import LAWS
from quad_ros.core.control.inputs import Envelope
from quad_ros.core.control.landing import Landing, LandingSettings
from quad_ros.core.params.getters import get_float, get_positive, get_str, get_vector
from quad_ros.core.timing import tick_timing
from quad_ros.core.vehicle.model import clamp_inputs
from quad_ros.core.vehicle.params import VehicleParams

FEEDBACK_CHOICES = ("estimate", "ground_truth", "open_loop")


def open_loop_inputs(vehicle: VehicleParams, values: Mapping[str, Any]) -> list[float]:
    """Fixed inputs ``γ_i = scale·mg/(4k) + offset_i`` of the open-loop scenarios (Q1, Q2)."""
    scale = get_float(values, "open_loop_hover_scale", minimum=0.0)
    offset = get_vector(values, "open_loop_offset", 4)
    return clamp_inputs([scale * vehicle.hover_gamma + o for o in offset], vehicle)


@dataclass
class ControllerConfig:
    """The control law (with its landing), where its feedback comes from, and what
    its inputs must be (:mod:`quad_ros.core.control.inputs`): the envelope of the
    vehicle started at ``initial_state``."""

    feedback: str
    law: Landing
    open_loop_gamma: list[float]
    initial_state: tuple[float, ...]
    envelope: Envelope


def landing_settings(values: Mapping[str, Any]) -> LandingSettings:
    """The controller's ``landing.*`` parameters; raise ``ParameterError``."""
    return LandingSettings(
        press_m=get_float(values, "landing.press_m", minimum=0.0),
        descent_height_m=get_float(values, "landing.descent_height_m", minimum=0.0),
        max_descent_speed_mps=get_positive(values, "landing.max_descent_speed_mps"),
        touchdown_height_m=get_float(values, "landing.touchdown_height_m", minimum=0.0),
        touchdown_speed_mps=get_float(values, "landing.touchdown_speed_mps", minimum=0.0),
        touchdown_hold_s=get_float(values, "landing.touchdown_hold_s", minimum=0.0))


def controller_config(values: Mapping[str, Any]) -> ControllerConfig:
    """The controller's parameters as a :class:`ControllerConfig`; raise ``ParameterError``."""
    vehicle = VehicleParams.from_params(values)
    steps, physics_dt = tick_timing(values)
    period = steps * physics_dt
    law = LAWS[get_str(values, "law", choices=tuple(LAWS))].from_params(vehicle, values, period)
    initial_state = get_vector(values, "initial_state", 12)
    return ControllerConfig(
        feedback=get_str(values, "feedback", choices=FEEDBACK_CHOICES),
        law=Landing(law, vehicle, landing_settings(values), period),
        open_loop_gamma=open_loop_inputs(vehicle, values),
        initial_state=initial_state,
        envelope=Envelope.of(vehicle, initial_state),
    )
