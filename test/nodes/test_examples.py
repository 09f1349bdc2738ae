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

"""The example in ``examples/``: a user's own controller node in the loop.

Its control law is flown in the project's core closed loop as a law of its own
(``simulate(..., law=...)``, inside the controller's landing: Q3, the course
mission on ground truth, 1 kHz physics, 100 Hz control, no wind; and Q4 on the
estimate in the wind), through the same Odometry conversion the node makes. Its signs
are checked against the model's derivative rather than against the law's own
algebra. No ROS graph is needed: the node's message helpers build messages without a context.

Measured with the default gains (the bounds below leave a modest margin):
tracking rmse 0.024 m, largest error 0.093 m (entering the circle), landed
within 1e-9 m of (2.5, 2.5, 0) and resting, γ within 0.62..0.86.
"""

import importlib.util
import math
from pathlib import Path

import numpy as np
import pytest

from quad_ros.core.closed_loop import simulate
from quad_ros.core.control.law import ControlLaw
from quad_ros.core.params.files import load_profile, load_run_parameters
from quad_ros.core.vehicle.model import derivative
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.ros import conversions

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "pd_controller.py"
LANDING_TARGET_M = np.array([2.5, 2.5, 0.0])


def load_example():
    spec = importlib.util.spec_from_file_location("pd_controller", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


pd = load_example()


def state_through_odometry(x):
    """The law's state from a 12-state vector, the way the node gets it: through the
    project's Odometry (twist in the body frame)."""
    msg = conversions.odometry_from_state(x, 0)
    return pd.state_from_odometry(msg.position, msg.orientation, msg.linear, msg.angular)


class ExampleLaw(ControlLaw):
    """The example's cascaded PD as a law of the core loop: it gets the feedback the
    way its node does, through the project's Odometry."""

    name = "pd (examples/pd_controller.py)"

    def __init__(self):
        self.pd = pd.CascadedPD(pd.Vehicle(), pd.Gains())

    def reference(self, setpoint):
        return [*setpoint.position_m, *setpoint.velocity_mps, 0.0, 0.0, setpoint.yaw_rad,
                0.0, 0.0, 0.0]

    def track(self, state, setpoint):
        gamma = self.pd.command(state_through_odometry(state), pd.Setpoint(*setpoint))
        return list(gamma), self.reference(setpoint)


def fly(scenario, seed=0):
    """The example's law in the core closed loop of a shipped scenario, inside the
    controller's landing; it feeds back the estimate when the scenario has an
    estimator, else the ground truth."""
    result = simulate(load_run_parameters(scenario), seed=seed, law=ExampleLaw())
    return {
        "state": result.state, "setpoint": result.reference[:, 0:3], "gamma": result.gamma,
        "final": result.state[-1], "vehicle": result.vehicle, "duration_s": result.time_s[-1],
        "ticks": len(result.time_s),
    }


def resting(final):
    """Whether a state is one the ground holds: on it, still, level, not turning."""
    return all(final[i] == 0.0 for i in (2, 3, 4, 5, 6, 7, 9, 10, 11))


@pytest.fixture(scope="module")
def mission():
    return fly("mission")


@pytest.fixture(scope="module")
def noisy_mission():
    return fly("mission_noisy", seed=0)


def tracking_error(run):
    return np.linalg.norm(run["state"][:, 0:3] - run["setpoint"], axis=1)


# --- the course mission ---------------------------------------------------------------


def test_mission_flies_to_the_end_with_finite_numbers(mission):
    assert mission["duration_s"] > 90.0  # the whole mission, not a part of it
    assert mission["state"].shape == (mission["ticks"], 12)
    assert np.all(np.isfinite(mission["state"])) and np.all(np.isfinite(mission["gamma"]))


def test_mission_tracking_rmse(mission):
    rmse = float(np.sqrt(np.mean(tracking_error(mission) ** 2)))
    assert rmse < 0.03, f"tracking rmse {rmse:.4f} m"  # measured 0.024 m


def test_mission_largest_tracking_error(mission):
    largest = float(tracking_error(mission).max())
    assert largest < 0.12, f"largest tracking error {largest:.4f} m"  # measured 0.093 m


def test_mission_ends_landed_and_resting_at_the_target(mission):
    landing_error = float(np.linalg.norm(mission["final"][0:3] - LANDING_TARGET_M))
    assert landing_error < 0.01, f"landed {landing_error:.4f} m from the target"
    assert resting(mission["final"]), "the thrust still holds the vehicle up at the end"


def test_mission_inputs_within_limits_and_never_saturated(mission):
    v, gamma = mission["vehicle"], mission["gamma"]
    assert gamma.min() >= v.gamma_min and gamma.max() <= v.gamma_max
    # The course mission asks for gentle manoeuvres: no input reaches a limit in flight
    # (once landed, the landing idles the rotors at gamma_min).
    flying = gamma[mission["setpoint"][:, 2] > 0.0]
    assert flying.min() > v.gamma_min + 0.3 and flying.max() < v.gamma_max - 0.3, \
        f"inputs between {flying.min():.3f} and {flying.max():.3f}"


def test_mission_stays_nearly_level(mission):
    tilt = float(np.abs(mission["state"][:, 6:8]).max())
    assert tilt < 0.1, f"largest roll or pitch {tilt:.3f} rad"  # measured 0.058 rad


def test_noisy_mission_on_the_estimate_in_the_wind(noisy_mission):
    # What the node flies by default: the Kalman estimate, with the wind on.
    run = noisy_mission
    assert np.all(np.isfinite(run["state"])) and np.all(np.isfinite(run["gamma"]))
    error = tracking_error(run)
    rmse = float(np.sqrt(np.mean(error ** 2)))
    assert rmse < 0.11, f"tracking rmse {rmse:.4f} m"  # measured 0.088 m (the LQR: 0.087 m)
    assert error.max() < 0.27, f"largest tracking error {error.max():.4f} m"  # measured 0.221 m
    landing_error = float(np.linalg.norm(run["final"][0:3] - LANDING_TARGET_M))
    assert landing_error < 0.06, f"landed {landing_error:.4f} m from the target"  # 0.021 m
    assert resting(run["final"])


# --- the law against the model --------------------------------------------------------


@pytest.mark.parametrize("thrust, torque", [
    (2.94, (0.0, 0.0, 0.0)),
    (3.2, (0.05, -0.03, 0.02)),
    (2.5, (-0.1, 0.08, -0.05)),
])
def test_mixer_inverts_the_models_thrust_and_torques(thrust, torque):
    vehicle = VehicleParams()
    law = pd.CascadedPD()
    gamma = law.mix(thrust, torque)
    # At rest and level the model's derivative is (T/m − g) upwards and τ/I.
    d = derivative([0.0] * 12, gamma, vehicle)
    assert d[5] == pytest.approx(thrust / vehicle.mass_kg - vehicle.gravity_mps2, abs=1e-12)
    alpha = [torque[i] / vehicle.inertia_kgm2[i] for i in range(3)]
    assert d[9:12] == pytest.approx(alpha, abs=1e-12)


def test_mixer_clamps_to_the_input_limits():
    gamma = pd.CascadedPD().mix(10.0, (2.0, 0.0, 0.0))
    assert min(gamma) >= 0.0 and max(gamma) == 1.5


@pytest.mark.parametrize("yaw", [0.0, 0.7, math.pi / 2, -2.5])
@pytest.mark.parametrize("wanted", [(0.3, 0.0, 0.0), (0.0, 0.3, 0.0), (-0.2, 0.25, 0.4)])
def test_tilt_and_thrust_give_the_wanted_acceleration_in_the_model(yaw, wanted):
    # The commanded attitude and thrust, put into the model at rest, accelerate
    # the vehicle as wanted: the ENU/FLU signs of the inversion are the model's.
    vehicle = VehicleParams()
    law = pd.CascadedPD()
    level = pd.State((0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 0.0, yaw), (0.0, 0.0, 0.0))
    thrust, roll, pitch = law.thrust_and_tilt(level, wanted)
    tilted = pd.State(level.position, level.velocity, (roll, pitch, yaw), level.body_rates)
    thrust, _, _ = law.thrust_and_tilt(tilted, wanted)  # thrust for the tilted attitude
    x = [0.0, 0.0, 5.0, 0.0, 0.0, 0.0, roll, pitch, yaw, 0.0, 0.0, 0.0]
    d = derivative(x, [thrust / 4.0] * 4, vehicle)
    # Small-angle inversion: within 1 % of the tilt's size.
    assert d[3:6] == pytest.approx(wanted, abs=0.01 * vehicle.gravity_mps2 * 0.04)


def test_yaw_error_is_corrected_the_short_way_round():
    law = pd.CascadedPD()
    state = pd.State((0.0, 0.0, 5.0), (0.0, 0.0, 0.0), (0.0, 0.0, math.pi - 0.1), (0.0, 0.0, 0.0))
    torque = law.attitude_torque(state, (0.0, 0.0, -math.pi + 0.1))
    assert torque[2] > 0.0  # through ±π, not back across 0
    assert torque[2] == pytest.approx(0.4 * 4.0 * 0.2)


def test_setpoint_resting_on_the_ground_presses_the_vehicle_down():
    law = pd.CascadedPD()
    on_ground = pd.State((1.0, 2.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))
    gamma = law.command(on_ground, pd.hold_here(on_ground))
    assert sum(gamma) < 4 * VehicleParams().hover_gamma  # less than the weight: stays down


@pytest.mark.parametrize("seed", range(3))
def test_state_from_odometry_is_the_projects_state(seed):
    rng = np.random.default_rng(seed)
    x = np.concatenate([rng.normal(size=6), rng.uniform(-0.5, 0.5, size=2),
                        rng.uniform(-3.0, 3.0, size=1), rng.normal(size=3)])
    state = state_through_odometry(x.tolist())
    got = [*state.position, *state.velocity, *state.attitude, *state.body_rates]
    np.testing.assert_allclose(got, x, atol=1e-12)


def test_vehicle_defaults_are_the_projects_parameter_file():
    # The node declares vehicle.<field> for each field: the same names and
    # defaults as the project's YAML, so the file can be passed to the node.
    shared = load_profile("default")
    project = VehicleParams.from_params(shared)
    for name, default in pd._defaults(pd.Vehicle):
        assert f"vehicle.{name}" in shared
        assert getattr(project, name) == pytest.approx(default)


def test_bad_constants_are_refused():
    with pytest.raises(ValueError, match="mass_kg"):
        pd.Vehicle(mass_kg=0.0)
    with pytest.raises(ValueError, match="hover"):
        pd.Vehicle(gamma_max=0.5)
    with pytest.raises(ValueError, match="position_kp"):
        pd.Gains(position_kp=(1.0, 1.0))


# --- the node's messages and its pairing of estimate and reference --------------------


def test_rotor_command_is_a_joint_state_of_rotor_speeds():
    from builtin_interfaces.msg import Time

    gamma = [0.735, 1.5, 0.0, 0.25]
    msg = pd.rotor_command(gamma, Time(sec=12, nanosec=340_000_000))
    assert msg.name == ["rotor_1", "rotor_2", "rotor_3", "rotor_4"]
    assert list(msg.velocity) == pytest.approx([math.sqrt(g) for g in gamma], abs=1e-15)
    assert len(msg.position) == 0 and len(msg.effort) == 0
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (12, 340_000_000)


def test_setpoint_and_state_from_ros_messages():
    from nav_msgs.msg import Odometry
    from trajectory_msgs.msg import MultiDOFJointTrajectory, MultiDOFJointTrajectoryPoint
    from geometry_msgs.msg import Transform, Twist

    point = MultiDOFJointTrajectoryPoint()
    transform = Transform()
    transform.translation.x, transform.translation.y, transform.translation.z = 1.0, 2.0, 3.0
    transform.rotation.z, transform.rotation.w = math.sin(0.25), math.cos(0.25)  # yaw 0.5
    velocity, acceleration = Twist(), Twist()
    velocity.linear.x, acceleration.linear.z = 0.5, -0.25
    point.transforms, point.velocities = [transform], [velocity]
    point.accelerations = [acceleration]
    reference = MultiDOFJointTrajectory(points=[point])
    setpoint = pd.setpoint_from_message(reference)
    assert setpoint.position == (1.0, 2.0, 3.0)
    assert setpoint.velocity == (0.5, 0.0, 0.0) and setpoint.acceleration == (0.0, 0.0, -0.25)
    assert setpoint.yaw == pytest.approx(0.5)
    assert pd.setpoint_from_message(MultiDOFJointTrajectory()) is None

    odom = Odometry()
    odom.pose.pose.orientation.w = 1.0
    odom.twist.twist.linear.x = 1.0
    assert pd.state_from_message(odom).velocity == pytest.approx((1.0, 0.0, 0.0))
    odom.pose.pose.position.z = float("nan")
    assert pd.state_from_message(odom) is None


def test_pairing_waits_for_the_reference_of_the_same_stamp():
    pairing = pd.Pairing()
    assert pairing.add_reference(0, "r0") == []
    assert pairing.add_estimate(0, "e0", now=0.0) == [(0, "e0", "r0")]
    assert pairing.add_estimate(10, "e10", now=0.0) == []  # r10 not here yet
    assert pairing.add_reference(10, "r10") == [(10, "e10", "r10")]
    assert pairing.add_estimate(10, "again", now=0.0) == []  # answered once only
    assert pairing.add_reference(20, "r20") == []
    assert pairing.add_estimate(20, "e20", now=0.0) == [(20, "e20", "r20")]


def test_pairing_answers_with_the_latest_reference_when_its_own_is_late():
    pairing = pd.Pairing()
    assert pairing.add_estimate(0, "e0", now=5.0) == []
    assert pairing.expire(now=5.05, timeout=0.1) == []
    assert pairing.expire(now=5.2, timeout=0.1) == [(0, "e0", None)]  # no reference at all
    assert pairing.add_reference(0, "r0") == []  # came too late: kept as the latest
    assert pairing.add_estimate(10, "e10", now=6.0) == []
    assert pairing.add_estimate(20, "e20", now=6.0) == [(10, "e10", "r0")]  # a newer tick
    assert pairing.expire(now=7.0, timeout=0.1) == [(20, "e20", "r0")]
    assert pairing.expire(now=8.0, timeout=0.1) == []
