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

"""A cascaded PD controller as a plain rclpy node, in place of the built-in controller.

Run the graph without its controller and start this file beside it::

    quad-ros run mission --without controller
    python examples/pd_controller.py --ros-args -r __ns:=/quad -p use_sim_time:=true

The file has two halves. The first is the control law, plain Python with no
ROS in it (:class:`CascadedPD`), so it can be read and tested without a graph. The
second is the node, a thin shell as the ROS 2 tutorials write one: it
subscribes to the state estimate and the reference, and answers every
estimate with one rotor command stamped with the estimate's stamp.

Conventions (REP-103/105, the project's vehicle model):

* world frame ``map``, ENU, z up; body frame ``base_link``, FLU;
* attitude as ZYX Euler angles (roll φ, pitch θ, yaw ψ), body to world
  ``R = Rz(ψ)·Ry(θ)·Rx(φ)``;
* rotor inputs γ_i = ω_i² (squared rotor speed), thrust ``k·γ_i`` along body z,
  torques ``τ = [L·k·(γ1 − γ3), L·k·(γ2 − γ4), b·(γ1 − γ2 + γ3 − γ4)]``.
"""

from dataclasses import dataclass, fields
import math
import time

from nav_msgs.msg import Odometry
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import MultiDOFJointTrajectory

# --- the control law (no ROS below this line until the node) ------------------------


@dataclass(frozen=True)
class Vehicle:
    """The vehicle's constants, SI units; the defaults are the course vehicle's.

    The field names are those of the project's parameter file (``vehicle.<name>``).
    """

    mass_kg: float = 0.3
    gravity_mps2: float = 9.8
    thrust_coefficient: float = 1.0       # k: thrust in N per unit of γ
    linear_drag_nspm: float = 0.2         # k_d: drag force per unit of velocity, N·s/m
    arm_length_m: float = 0.25            # L
    yaw_torque_coefficient: float = 0.2   # b: yaw torque in N·m per unit of γ
    inertia_kgm2: tuple = (1.0, 1.0, 0.4)  # diagonal of I
    gamma_min: float = 0.0
    gamma_max: float = 1.5

    def __post_init__(self):
        positive = ('mass_kg', 'gravity_mps2', 'thrust_coefficient', 'arm_length_m',
                    'yaw_torque_coefficient')
        for name in positive:
            if not getattr(self, name) > 0.0:
                raise ValueError(f'vehicle.{name} must be > 0, got {getattr(self, name)}')
        if not self.linear_drag_nspm >= 0.0:
            raise ValueError(f'vehicle.linear_drag_nspm must be >= 0, got {self.linear_drag_nspm}')
        if len(self.inertia_kgm2) != 3 or not all(i > 0.0 for i in self.inertia_kgm2):
            raise ValueError(f'vehicle.inertia_kgm2 must be 3 values > 0, got {self.inertia_kgm2}')
        if not 0.0 <= self.gamma_min < self.gamma_max:
            raise ValueError('vehicle.gamma_min must be >= 0 and below vehicle.gamma_max')
        if self.hover_gamma > self.gamma_max:
            raise ValueError(f'vehicle.gamma_max = {self.gamma_max} is below the hover input '
                             f'{self.hover_gamma:.4g}: the vehicle cannot hover')

    @property
    def hover_gamma(self):
        """γ_i that holds the vehicle in hover: m·g / (4·k)."""
        return self.mass_kg * self.gravity_mps2 / (4.0 * self.thrust_coefficient)


@dataclass(frozen=True)
class Gains:
    """The two PD loops, per axis.

    The position gains turn a position error (m) and a velocity error (m/s)
    into a world acceleration (m/s²). The attitude gains turn an angle error
    (rad) and a body rate (rad/s) into an angular acceleration (rad/s²), so
    they do not depend on the inertia; the torque is I times it.

    The attitude loop is the inner one and must be several times faster than
    the position loop: the horizontal acceleration is the tilt, and the tilt
    follows its command only as fast as the attitude loop lets it. Both loops
    are critically damped by default (kd = 2·sqrt(kp)).
    """

    position_kp: tuple = (1.0, 1.0, 4.0)      # 1/s², east, north, up
    position_kd: tuple = (2.0, 2.0, 4.0)      # 1/s
    attitude_kp: tuple = (16.0, 16.0, 4.0)    # 1/s², roll, pitch, yaw
    attitude_kd: tuple = (8.0, 8.0, 4.0)      # 1/s
    max_tilt_rad: float = 0.35                # limit of the commanded roll and pitch
    # Landing: once the setpoint rests on the ground, aim this far below it, so
    # the thrust falls under the weight and the vehicle settles on the ground
    # instead of hovering a hair above it.
    touchdown_press_m: float = 0.05

    def __post_init__(self):
        for name in ('position_kp', 'position_kd', 'attitude_kp', 'attitude_kd'):
            values = getattr(self, name)
            if len(values) != 3 or not all(v >= 0.0 for v in values):
                raise ValueError(f'{name} must be 3 values >= 0, got {values}')
        if not 0.0 < self.max_tilt_rad < 0.5 * math.pi:
            raise ValueError(f'max_tilt_rad must lie in (0, pi/2), got {self.max_tilt_rad}')
        if not self.touchdown_press_m >= 0.0:
            raise ValueError(f'touchdown_press_m must be >= 0, got {self.touchdown_press_m}')


@dataclass(frozen=True)
class State:
    """What the law feeds back: world position (m) and velocity (m/s), ZYX Euler
    angles (rad), body rates (rad/s)."""

    position: tuple
    velocity: tuple
    attitude: tuple
    body_rates: tuple


@dataclass(frozen=True)
class Setpoint:
    """What the law tracks, world frame: position (m), velocity (m/s) and acceleration
    (m/s²) feed-forward, yaw (rad)."""

    position: tuple
    velocity: tuple = (0.0, 0.0, 0.0)
    acceleration: tuple = (0.0, 0.0, 0.0)
    yaw: float = 0.0


def wrap_angle(angle):
    """An angle in rad wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def clamp(value, low, high):
    return low if value < low else high if value > high else value


def quaternion_to_euler(x, y, z, w):
    """Unit quaternion (x, y, z, w) to ZYX Euler angles (roll, pitch, yaw), rad."""
    roll = math.atan2(2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y))
    pitch = math.asin(clamp(2.0 * (w * y - z * x), -1.0, 1.0))
    yaw = math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z))
    return roll, pitch, yaw


def body_to_world(roll, pitch, yaw, vector):
    """R·v with R = Rz(yaw)·Ry(pitch)·Rx(roll): a body-frame vector in the world frame."""
    cf, sf = math.cos(roll), math.sin(roll)
    ct, st = math.cos(pitch), math.sin(pitch)
    cp, sp = math.cos(yaw), math.sin(yaw)
    x, y, z = vector
    return (cp * ct * x + (cp * st * sf - sp * cf) * y + (cp * st * cf + sp * sf) * z,
            sp * ct * x + (sp * st * sf + cp * cf) * y + (sp * st * cf - cp * sf) * z,
            -st * x + ct * sf * y + ct * cf * z)


def state_from_odometry(position, orientation_xyzw, body_linear, body_angular):
    """The fed-back state from the fields of a nav_msgs/Odometry.

    The pose is in the world frame; the twist is in the body frame (REP-105),
    so the linear velocity is rotated to the world frame with the orientation.
    """
    x, y, z, w = orientation_xyzw
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    roll, pitch, yaw = quaternion_to_euler(x / norm, y / norm, z / norm, w / norm)
    return State(position=tuple(position),
                 velocity=body_to_world(roll, pitch, yaw, body_linear),
                 attitude=(roll, pitch, yaw),
                 body_rates=tuple(body_angular))


def hold_here(state):
    """A setpoint that holds the vehicle where it is (used until a reference arrives)."""
    return Setpoint(position=state.position, yaw=state.attitude[2])


def rotor_speeds(gamma):
    """Rotor speeds ω_i = sqrt(γ_i) in rad/s (γ_i is a squared speed)."""
    return [math.sqrt(max(0.0, g)) for g in gamma]


class CascadedPD:
    """Position PD → tilt and thrust → attitude PD → torques → rotor inputs γ1..γ4.

    Parameters
    ----------
    vehicle : Vehicle
    gains : Gains
    """

    def __init__(self, vehicle=Vehicle(), gains=Gains()):
        self.vehicle = vehicle
        self.gains = gains

    def command(self, state, setpoint):
        """γ1..γ4 for one control period, clamped to [gamma_min, gamma_max]."""
        acceleration = self.desired_acceleration(state, setpoint)
        thrust, roll, pitch = self.thrust_and_tilt(state, acceleration)
        torque = self.attitude_torque(state, (roll, pitch, setpoint.yaw))
        return self.mix(thrust, torque)

    def desired_acceleration(self, state, setpoint):
        """Outer loop: the world acceleration that brings the vehicle onto the setpoint,
        a_r + Kp·(p_r − p) + Kd·(v_r − v), m/s²."""
        target = list(setpoint.position)
        at_rest = not any(setpoint.velocity) and not any(setpoint.acceleration)
        if target[2] <= 0.0 and at_rest:
            target[2] -= self.gains.touchdown_press_m
        kp, kd = self.gains.position_kp, self.gains.position_kd
        return tuple(setpoint.acceleration[i]
                     + kp[i] * (target[i] - state.position[i])
                     + kd[i] * (setpoint.velocity[i] - state.velocity[i]) for i in range(3))

    def thrust_and_tilt(self, state, acceleration):
        """The collective thrust (N) and the roll and pitch (rad) that give ``acceleration``.

        The model is p̈ = R·[0, 0, T/m] − [0, 0, g] − (k_d/m)·ṗ, so the thrust per
        unit mass must point along f = a + [0, 0, g] + (k_d/m)·ṗ. Its vertical part
        is carried by the tilted thrust, hence the division by cos φ·cos θ. For
        small angles at yaw ψ the horizontal part is

            f_x = g·(cos ψ·θ + sin ψ·φ),   f_y = g·(sin ψ·θ − cos ψ·φ)

        (ENU, FLU: a positive pitch tilts the thrust towards +x of the body, a
        positive roll towards −y), which inverts to the roll and pitch below.
        """
        v = self.vehicle
        drag = v.linear_drag_nspm / v.mass_kg
        fx = acceleration[0] + drag * state.velocity[0]
        fy = acceleration[1] + drag * state.velocity[1]
        # Never ask for less than a tenth of g upwards: the tilt below divides by it.
        fz = max(acceleration[2] + drag * state.velocity[2] + v.gravity_mps2,
                 0.1 * v.gravity_mps2)
        roll, pitch, yaw = state.attitude
        c, s = math.cos(yaw), math.sin(yaw)
        limit = self.gains.max_tilt_rad
        pitch_cmd = clamp((c * fx + s * fy) / fz, -limit, limit)
        roll_cmd = clamp((s * fx - c * fy) / fz, -limit, limit)
        thrust = v.mass_kg * fz / (math.cos(roll) * math.cos(pitch))
        max_thrust = 4.0 * v.thrust_coefficient * v.gamma_max
        min_thrust = 4.0 * v.thrust_coefficient * v.gamma_min
        return clamp(thrust, min_thrust, max_thrust), roll_cmd, pitch_cmd

    def attitude_torque(self, state, attitude_cmd):
        """Inner loop: body torques (N·m) from the angle error, with the body rates as
        damping, τ = I·(Kp·e − Kd·ω) + ω × I·ω (the last term cancels the gyroscopic one)."""
        kp, kd = self.gains.attitude_kp, self.gains.attitude_kd
        inertia = self.vehicle.inertia_kgm2
        w = state.body_rates
        error = [attitude_cmd[i] - state.attitude[i] for i in range(3)]
        error[2] = wrap_angle(error[2])
        alpha = [kp[i] * error[i] - kd[i] * w[i] for i in range(3)]
        iw = [inertia[i] * w[i] for i in range(3)]
        gyroscopic = (w[1] * iw[2] - w[2] * iw[1],
                      w[2] * iw[0] - w[0] * iw[2],
                      w[0] * iw[1] - w[1] * iw[0])
        return tuple(inertia[i] * alpha[i] + gyroscopic[i] for i in range(3))

    def mix(self, thrust, torque):
        """γ1..γ4 from the thrust and torques: the model's
        T = k·Σγ, τx = L·k·(γ1 − γ3), τy = L·k·(γ2 − γ4), τz = b·(γ1 − γ2 + γ3 − γ4)
        solved for γ, then clamped to the input limits."""
        v = self.vehicle
        total = thrust / v.thrust_coefficient                 # γ1 + γ2 + γ3 + γ4
        roll = torque[0] / (v.arm_length_m * v.thrust_coefficient)   # γ1 − γ3
        pitch = torque[1] / (v.arm_length_m * v.thrust_coefficient)  # γ2 − γ4
        yaw = torque[2] / v.yaw_torque_coefficient            # (γ1 + γ3) − (γ2 + γ4)
        gamma = (0.25 * (total + yaw) + 0.5 * roll,
                 0.25 * (total - yaw) + 0.5 * pitch,
                 0.25 * (total + yaw) - 0.5 * roll,
                 0.25 * (total - yaw) - 0.5 * pitch)
        return [clamp(g, v.gamma_min, v.gamma_max) for g in gamma]


class Pairing:
    """Which estimate to answer, and with which reference: each estimate stamp is
    answered once, with the reference of the same stamp when it comes in time.

    In lockstep the estimate and the reference of a tick arrive in either order.
    An estimate whose reference has not arrived yet waits for it; :meth:`expire`
    answers it with the latest reference once it has waited too long (the
    reference node is gone, or a message was lost), so the graph never stalls.
    Stamps are integer nanoseconds; estimates and references are opaque here.
    Every method returns the answers due, ``(stamp, estimate, reference)``, where
    the reference is ``None`` before the first one arrived.
    """

    def __init__(self):
        self.reference = None
        self.reference_stamp = -1
        self.answered_stamp = -1
        self.waiting = None     # (stamp, estimate, since)

    def add_estimate(self, stamp, estimate, now):
        """An estimate arrived at wall-clock time ``now`` (s)."""
        if stamp <= self.answered_stamp or (self.waiting and stamp <= self.waiting[0]):
            return []   # answered (or waiting) already: a repeat, or out of order
        answers = self._answer_waiting()  # a newer tick came: the old one goes now
        if self.reference_stamp >= stamp:
            answers.append(self._answer(stamp, estimate))
        else:
            self.waiting = (stamp, estimate, now)
        return answers

    def add_reference(self, stamp, reference):
        """A reference arrived; an older one than the latest is ignored."""
        if stamp < self.reference_stamp:
            return []
        self.reference, self.reference_stamp = reference, stamp
        if self.waiting and stamp >= self.waiting[0]:
            return self._answer_waiting()
        return []

    def expire(self, now, timeout):
        """Answer the waiting estimate if it has waited ``timeout`` s or more."""
        if self.waiting and now - self.waiting[2] >= timeout:
            return self._answer_waiting()
        return []

    def _answer_waiting(self):
        if self.waiting is None:
            return []
        stamp, estimate, _ = self.waiting
        self.waiting = None
        return [self._answer(stamp, estimate)]

    def _answer(self, stamp, estimate):
        self.answered_stamp = stamp
        return (stamp, estimate, self.reference)


# --- the node ------------------------------------------------------------------------

ROTOR_NAMES = ['rotor_1', 'rotor_2', 'rotor_3', 'rotor_4']


def rotor_command(gamma, stamp):
    """sensor_msgs/JointState of γ1..γ4: the rotor speeds sqrt(γ_i) in rad/s as
    velocities, stamped with ``stamp`` (the estimate it answers)."""
    msg = JointState()
    msg.header.stamp = stamp
    msg.name = list(ROTOR_NAMES)
    msg.velocity = rotor_speeds(gamma)
    return msg


def stamp_ns(stamp):
    """A builtin_interfaces/Time as integer nanoseconds."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def finite(*values):
    return all(math.isfinite(v) for v in values)


def state_from_message(msg):
    """The fed-back :class:`State` of a nav_msgs/Odometry, or None if a value is not finite."""
    p, q = msg.pose.pose.position, msg.pose.pose.orientation
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    numbers = (p.x, p.y, p.z, q.x, q.y, q.z, q.w, v.x, v.y, v.z, w.x, w.y, w.z)
    if not finite(*numbers) or q.x == q.y == q.z == q.w == 0.0:
        return None
    return state_from_odometry((p.x, p.y, p.z), (q.x, q.y, q.z, q.w),
                               (v.x, v.y, v.z), (w.x, w.y, w.z))


def setpoint_from_message(msg):
    """The :class:`Setpoint` of the first point of a MultiDOFJointTrajectory, or None
    if it has no transform or a value is not finite."""
    if not msg.points or not msg.points[0].transforms:
        return None
    point = msg.points[0]
    t, q = point.transforms[0].translation, point.transforms[0].rotation
    velocity = acceleration = (0.0, 0.0, 0.0)
    if point.velocities:
        linear = point.velocities[0].linear
        velocity = (linear.x, linear.y, linear.z)
    if point.accelerations:
        linear = point.accelerations[0].linear
        acceleration = (linear.x, linear.y, linear.z)
    if not finite(t.x, t.y, t.z, q.x, q.y, q.z, q.w, *velocity, *acceleration):
        return None
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    return Setpoint((t.x, t.y, t.z), velocity, acceleration, yaw)


class PDController(Node):
    """Subscribes to the state and the reference; publishes one rotor command per state."""

    def __init__(self):
        super().__init__('pd_controller')
        self.declare_parameter(
            'feedback_topic', 'estimate/odom',
            ParameterDescriptor(description='nav_msgs/Odometry to feed back: estimate/odom '
                                'or ground_truth/odom', read_only=True))
        self.declare_parameter(
            'reference_timeout_s', 0.1,
            ParameterDescriptor(description='wall-clock seconds a state waits for the '
                                'reference of its stamp before the latest one is used'))
        for name, value in _defaults(Vehicle):
            self.declare_parameter(f'vehicle.{name}', _parameter_value(value),
                                   ParameterDescriptor(description=VEHICLE_HELP[name]))
        for name, value in _defaults(Gains):
            self.declare_parameter(name, _parameter_value(value),
                                   ParameterDescriptor(description=GAINS_HELP[name]))
        self.law = CascadedPD(*self.law_settings({}))
        self.add_on_set_parameters_callback(self.check_parameters)
        self.add_post_set_parameters_callback(self.apply_parameters)

        self.pairing = Pairing()
        feedback = self.get_parameter('feedback_topic').value
        self.create_subscription(Odometry, feedback, self.on_state, 10)
        self.create_subscription(MultiDOFJointTrajectory, 'reference', self.on_reference, 10)
        # The publisher last: in lockstep the plant sends its first tick once it
        # sees a rotor_cmd publisher, and the subscriptions should be up by then.
        self.publisher = self.create_publisher(JointState, 'rotor_cmd', 10)
        # Sim time stands still while the graph waits for this node: the wait
        # for a late reference is measured on the wall clock.
        self.create_timer(0.02, self.on_timer, clock=Clock(clock_type=ClockType.STEADY_TIME))
        if not self.get_parameter('use_sim_time').value:
            self.get_logger().warn('use_sim_time is false: the graph runs on sim time '
                                   '(pass -p use_sim_time:=true)')
        self.get_logger().info(f'cascaded PD on {feedback}; hover gamma '
                               f'{self.law.vehicle.hover_gamma:.4g}')

    # --- parameters ---

    def law_settings(self, changes):
        """Vehicle and Gains from the current parameters, with ``changes`` {name: value}."""
        def value(name):
            return changes[name] if name in changes else self.get_parameter(name).value
        vehicle = Vehicle(**{name: _field_value(value(f'vehicle.{name}'))
                             for name, _ in _defaults(Vehicle)})
        gains = Gains(**{name: _field_value(value(name)) for name, _ in _defaults(Gains)})
        return vehicle, gains

    def check_parameters(self, parameters):
        """Refuse a change that does not make a valid vehicle and gains, with the reason."""
        changes = {p.name: p.value for p in parameters}
        if changes.get('reference_timeout_s', 0.0) < 0.0:
            return SetParametersResult(successful=False, reason='reference_timeout_s must be >= 0')
        try:
            self.law_settings(changes)
        except (ValueError, TypeError) as error:
            return SetParametersResult(successful=False, reason=str(error))
        return SetParametersResult(successful=True)

    def apply_parameters(self, parameters):
        self.law = CascadedPD(*self.law_settings({}))

    # --- the loop ---

    def on_state(self, msg):
        state = state_from_message(msg)
        if state is None:
            self.get_logger().error('state with a non-finite value: ignored',
                                    throttle_duration_sec=1.0)
            return
        answers = self.pairing.add_estimate(stamp_ns(msg.header.stamp), (msg.header.stamp, state),
                                            time.monotonic())
        self.answer(answers)

    def on_reference(self, msg):
        setpoint = setpoint_from_message(msg)
        if setpoint is None:
            self.get_logger().error('reference without a finite first point: ignored',
                                    throttle_duration_sec=1.0)
            return
        self.answer(self.pairing.add_reference(stamp_ns(msg.header.stamp), setpoint))

    def on_timer(self):
        timeout = self.get_parameter('reference_timeout_s').value
        answers = self.pairing.expire(time.monotonic(), timeout)
        if answers:
            self.get_logger().warn('no reference for this tick: flying the latest one',
                                   throttle_duration_sec=5.0)
        self.answer(answers)

    def answer(self, answers):
        for _, (stamp, state), setpoint in answers:
            gamma = self.law.command(state, setpoint or hold_here(state))
            self.publisher.publish(rotor_command(gamma, stamp))


VEHICLE_HELP = {
    'mass_kg': 'vehicle mass m, kg',
    'gravity_mps2': 'gravitational acceleration g, m/s^2',
    'thrust_coefficient': 'k: thrust per unit of gamma (squared rotor speed), N',
    'linear_drag_nspm': 'k_d: linear translational drag, N s/m',
    'arm_length_m': 'L: rotor arm length, m',
    'yaw_torque_coefficient': 'b: yaw reaction torque per unit of gamma, N m',
    'inertia_kgm2': 'diagonal of the inertia I (Ixx, Iyy, Izz), kg m^2',
    'gamma_min': 'lowest rotor input gamma (squared rotor speed), rad^2/s^2',
    'gamma_max': 'highest rotor input gamma (squared rotor speed), rad^2/s^2',
}

GAINS_HELP = {
    'position_kp': 'position gain (east, north, up): acceleration per m of error, 1/s^2',
    'position_kd': 'velocity gain (east, north, up): acceleration per m/s of error, 1/s',
    'attitude_kp': 'attitude gain (roll, pitch, yaw): angular acceleration per rad, 1/s^2',
    'attitude_kd': 'body-rate damping (x, y, z): angular acceleration per rad/s, 1/s',
    'max_tilt_rad': 'limit of the commanded roll and pitch, rad',
    'touchdown_press_m': 'landing: how far below a setpoint resting on the ground to aim, m',
}


def _defaults(settings):
    """(name, default) of each field of a settings dataclass."""
    return [(f.name, f.default) for f in fields(settings)]


def _parameter_value(value):
    """A dataclass default as a ROS parameter value (tuples become double arrays)."""
    return [float(v) for v in value] if isinstance(value, tuple) else float(value)


def _field_value(value):
    """A ROS parameter value as a dataclass field (arrays become tuples)."""
    return float(value) if isinstance(value, (int, float)) else tuple(float(v) for v in value)


def main(args=None):
    rclpy.init(args=args)
    node = PDController()
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == '__main__':
    main()
