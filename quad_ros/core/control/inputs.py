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

"""What an estimate and a reference must be for the controller to act on them.

The controller node checks the feedback (``estimate/odom`` or
``ground_truth/odom``) and the ``reference`` of each tick with
:func:`feedback_problem` and :func:`reference_problem` before the law sees
them; one that fails is refused for the reason returned, and the tick is
answered from the last valid one. Reasons, in the order they are looked at:

* :data:`NONFINITE`: a NaN or an infinity among the values, or not numbers;
* :data:`QUATERNION`: an orientation whose norm is not 1 (zero among them),
  with the IMU's tolerance (:data:`quad_ros.core.sensors.imu.QUATERNION_NORM_TOLERANCE`);
* :data:`OUT_OF_RANGE`: farther, faster or spinning faster than the vehicle can
  be at that time (:class:`Envelope`).

The bounds are the vehicle's, from its parameters (docs/model.md), started at
``initial_state`` at time 0. Its forces other than drag add up to at most
``F = 4kγ_max + mg`` (every rotor at full thrust, gravity), so its acceleration
is at most ``a = F/m`` and the linear drag ``k_d`` caps its speed at
``F/k_d`` (44.7 m/s with the defaults; the wind's drag pulls it towards the
wind's velocity, slower than that). Its torques are at most ``Lk(γ_max −
γ_min)`` about x and y and ``2b(γ_max − γ_min)`` about z and the gyroscopic
term does no work, so ``√(ωᵀIω)`` grows at most by ``√(Σ τ_i²/I_i)`` per
second. Each bound is doubled and given a slack for the estimate's own error
(:data:`POSITION_SLACK_M`, :data:`SPEED_SLACK_MPS`, :data:`RATE_SLACK_RADPS`):
what fails it is no vehicle's state, whatever the estimate's error. A
reference may lead the vehicle (a hover point 5 m above the start at time 0),
by up to :data:`REFERENCE_LEAD_S` of flight at top speed; its velocity and
acceleration are bounded by the top speed and acceleration.

Nothing here rejects a plausible value that is wrong (an estimate 2 m off):
that is no check of one message's values.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Sequence

from quad_ros.core.sensors.checks import all_finite, floats
from quad_ros.core.sensors.imu import QUATERNION_NORM_TOLERANCE
from quad_ros.core.vehicle.params import VehicleParams

NONFINITE = "nonfinite"
QUATERNION = "quaternion"
OUT_OF_RANGE = "out_of_range"
#: Every reason an estimate or a reference is refused.
REASONS = (NONFINITE, QUATERNION, OUT_OF_RANGE)

#: Factor on every bound of the envelope: what fails twice the bound is far outside it.
MARGIN = 2.0
#: Slack on the distance from the start, m: the estimate's error, generously (the
#: estimate of a run that lost its sensors for seconds is metres off).
POSITION_SLACK_M = 20.0
#: Slack on the speed, m/s, for the estimate's velocity error.
SPEED_SLACK_MPS = 10.0
#: Slack on the body rates, rad/s, for the estimate's rate error (the seed profile's
#: gyro reads 1 rad/s of noise).
RATE_SLACK_RADPS = 10.0
#: How far ahead of the vehicle a reference may be, in seconds of flight at top speed.
REFERENCE_LEAD_S = 60.0


def _norm(values: Sequence[float]) -> float:
    return math.sqrt(sum(v * v for v in values))


@dataclass(frozen=True)
class Envelope:
    """Where the vehicle can be, how fast it can move and turn, ``t`` seconds after it
    started at ``initial_state`` (module docstring for the physics).

    Attributes
    ----------
    start_m : the initial position, world ENU, m.
    start_speed_mps : the initial speed, m/s.
    start_spin : ``√(ω₀ᵀIω₀)`` of the initial body rates, √(kg m²)·rad/s.
    max_acceleration_mps2 : ``(4kγ_max + mg)/m``, m/s².
    top_speed_mps : the larger of the initial speed and ``(4kγ_max + mg)/k_d``
        (``inf`` without drag), m/s.
    max_spin_rate : ``√(Σ τ_i,max²/I_i)``, how fast ``√(ωᵀIω)`` can grow, per s.
    min_inertia_kgm2 : the smallest principal inertia, kg m².
    """

    start_m: tuple[float, float, float]
    start_speed_mps: float
    start_spin: float
    max_acceleration_mps2: float
    top_speed_mps: float
    max_spin_rate: float
    min_inertia_kgm2: float

    @classmethod
    def of(cls, vehicle: VehicleParams, initial_state: Sequence[float]) -> "Envelope":
        """The envelope of ``vehicle`` started at ``initial_state`` (12 values)."""
        p = vehicle
        force_n = 4.0 * p.thrust_coefficient * p.gamma_max + p.mass_kg * p.gravity_mps2
        start_speed = _norm(initial_state[3:6])
        terminal = force_n / p.linear_drag_nspm if p.linear_drag_nspm > 0.0 else math.inf
        span = p.gamma_max - p.gamma_min
        torques = (p.arm_length_m * p.thrust_coefficient * span,) * 2 + (
            2.0 * p.yaw_torque_coefficient * span,)
        inertia = p.inertia_kgm2
        return cls(
            start_m=tuple(float(v) for v in initial_state[0:3]),  # type: ignore[arg-type]
            start_speed_mps=start_speed,
            start_spin=math.sqrt(sum(i * w * w for i, w in zip(inertia, initial_state[9:12]))),
            max_acceleration_mps2=force_n / p.mass_kg,
            top_speed_mps=max(start_speed, terminal),
            max_spin_rate=math.sqrt(sum(t * t / i for t, i in zip(torques, inertia))),
            min_inertia_kgm2=min(inertia))

    def speed_mps(self, t_s: float) -> float:
        """The highest speed the vehicle can have at ``t_s``, m/s."""
        return min(self.start_speed_mps + self.max_acceleration_mps2 * t_s, self.top_speed_mps)

    def distance_m(self, t_s: float) -> float:
        """The farthest the vehicle can be from its start at ``t_s``, m."""
        accelerating = t_s * (self.start_speed_mps + 0.5 * self.max_acceleration_mps2 * t_s)
        return min(accelerating, self.top_speed_mps * t_s)

    def rate_radps(self, t_s: float) -> float:
        """The largest body rate (the norm of ω) the vehicle can have at ``t_s``, rad/s."""
        return (self.start_spin + self.max_spin_rate * t_s) / math.sqrt(self.min_inertia_kgm2)

    def allows_position(self, position_m: Sequence[float], t_s: float,
                        lead_s: float = 0.0) -> bool:
        """Whether a position is within the doubled reach at ``t_s`` (plus ``lead_s``
        at top speed) and the slack."""
        distance = _norm([p - s for p, s in zip(position_m, self.start_m)])
        reach = self.distance_m(t_s) + self.top_speed_mps * lead_s
        return distance <= MARGIN * reach + POSITION_SLACK_M


def _numbers(fields: Sequence[tuple[Any, int]]) -> list[list[float]] | None:
    """Each ``(values, length)`` as that many finite floats, or ``None``."""
    checked = []
    for values, length in fields:
        numbers = floats(values, length)
        if numbers is None or not all_finite(numbers):
            return None
        checked.append(numbers)
    return checked


def _unit(quaternion: Sequence[float]) -> bool:
    return abs(_norm(quaternion) - 1.0) <= QUATERNION_NORM_TOLERANCE


def feedback_problem(position_m: Any, orientation_xyzw: Any, velocity_mps: Any,
                     rates_radps: Any, t_s: float, envelope: Envelope) -> str | None:
    """Why an estimate (or the ground truth) at ``t_s`` is no state of the vehicle, or
    ``None``: its position, orientation quaternion, velocity (any frame: only its
    norm is bounded) and body rates."""
    numbers = _numbers(((position_m, 3), (orientation_xyzw, 4), (velocity_mps, 3),
                        (rates_radps, 3)))
    if numbers is None:
        return NONFINITE
    position, quaternion, velocity, rates = numbers
    if not _unit(quaternion):
        return QUATERNION
    if not (envelope.allows_position(position, t_s)
            and _norm(velocity) <= MARGIN * envelope.speed_mps(t_s) + SPEED_SLACK_MPS
            and _norm(rates) <= MARGIN * envelope.rate_radps(t_s) + RATE_SLACK_RADPS):
        return OUT_OF_RANGE
    return None


def reference_problem(position_m: Any, rotation_xyzw: Any, velocity: Any, acceleration: Any,
                      t_s: float, envelope: Envelope) -> str | None:
    """Why a reference point at ``t_s`` is none the vehicle can fly, or ``None``: its
    position, heading quaternion, velocity and acceleration (each linear then
    angular, six values, as ``trajectory_msgs`` carries them; the linear parts
    are bounded)."""
    numbers = _numbers(((position_m, 3), (rotation_xyzw, 4), (velocity, 6), (acceleration, 6)))
    if numbers is None:
        return NONFINITE
    position, quaternion, velocity, acceleration = numbers
    if not _unit(quaternion):
        return QUATERNION
    if not (envelope.allows_position(position, t_s, REFERENCE_LEAD_S)
            and _norm(velocity[0:3]) <= MARGIN * envelope.top_speed_mps + SPEED_SLACK_MPS
            and _norm(acceleration[0:3]) <= MARGIN * envelope.max_acceleration_mps2):
        return OUT_OF_RANGE
    return None
