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

"""Bad sensor messages in a running graph (docs/faults.md): refused, counted, logged once,
flown through.

The whole vehicle graph of ``mission_noisy`` runs in this process on plain
rclpy, with the GPS and the IMU publishing on ``gps/raw`` and ``imu/raw``
(remapped). A relay node, as a user's node would, passes their messages on to
``gps/fix`` and ``imu/data`` and spoils chosen ones: a NaN latitude, a fix
without a fix 1 km off, a NaN quaternion, a specific force of 1e9 m/s²,
fields marked unknown, copies stamped at a tick when the sensor is not due or
at a tick estimated already. The estimator refuses each with its reason and
counts it, the run completes and the estimate stays close to the truth.
"""

from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, NavSatFix, NavSatStatus

from quad_ros.run.plan import plan_run, write_parameter_file
from quad_ros.nodes.controller import ControllerNode
from quad_ros.nodes.estimator import EstimatorNode
from quad_ros.nodes.plant import PlantNode
from quad_ros.nodes.reference import ReferenceNode
from quad_ros.nodes.sensor import sensor_node

from helpers import check_rate_limited, due_ticks, log_records, restamped, stamp_ns

GpsNode = sensor_node("gps")
GyroNode = sensor_node("gyro")
ImuNode = sensor_node("imu")

DURATION_S = 3.0
TICK_NS = 10_000_000  # the default profile's control period
QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: What ``ros2 topic pub`` offers: reliable, volatile, depth 10.
PUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


#: The estimator's warnings repeat at most once a second (wall time) for each
#: channel and reason.
RATE_LIMIT_S = 1.0


def check_warned(err: str, text: str, counted: bool = True) -> None:
    """The estimator's warnings holding ``text``: the first as the first such message
    came, the next ones at most once per RATE_LIMIT_S. A rejection's line says how
    many so far (``counted``): the first says one."""
    records = log_records(err, "WARN", text)
    check_rate_limited(records, RATE_LIMIT_S, f"{text!r} in {err}")
    if counted:
        assert ", 1 so far;" in records[0][1], records[0]


class Relay:
    """Passes ``gps/raw`` and ``imu/raw`` on to ``gps/fix`` and ``imu/data``; ``spoil``
    maps (sensor, tick, message) to the messages to send instead (default: itself)."""

    def __init__(self, context, spoil) -> None:
        self.node = Node("relay", namespace="quad", context=context)
        self.spoil = spoil
        self.out = {"gps": self.node.create_publisher(NavSatFix, "gps/fix", PUB_QOS),
                    "imu": self.node.create_publisher(Imu, "imu/data", PUB_QOS)}
        self.node.create_subscription(NavSatFix, "gps/raw", lambda m: self.pass_on("gps", m), QOS)
        self.node.create_subscription(Imu, "imu/raw", lambda m: self.pass_on("imu", m), QOS)
        self.truth: dict[int, np.ndarray] = {}
        self.estimate: dict[int, np.ndarray] = {}
        self.node.create_subscription(Odometry, "ground_truth/odom", lambda m: self.keep(
            self.truth, m), QOS)
        self.node.create_subscription(Odometry, "estimate/odom", lambda m: self.keep(
            self.estimate, m), QOS)

    @staticmethod
    def keep(into, msg) -> None:
        p = msg.pose.pose.position
        into.setdefault(stamp_ns(msg), np.array([p.x, p.y, p.z]))

    def pass_on(self, sensor: str, msg) -> None:
        for out in self.spoil(sensor, stamp_ns(msg) // TICK_NS, msg):
            self.out[sensor].publish(out)

    def position_errors_m(self) -> np.ndarray:
        return np.array([np.linalg.norm(self.estimate[s] - self.truth[s])
                         for s in sorted(self.estimate)])


class Rig:
    """The vehicle graph of ``mission_noisy`` (DURATION_S) in one process, through a relay."""

    def __init__(self, tmp_path, spoil) -> None:
        self.plan = plan_run("mission_noisy", seed=0, duration_s=DURATION_S)
        params = write_parameter_file(self.plan, tmp_path / "params.yaml")
        self.context = rclpy.Context()
        rclpy.init(args=["test_gating_nodes", "--ros-args", "--params-file", str(params)],
                   context=self.context)
        c = self.context
        self.plant = PlantNode(context=c)
        self.estimator = EstimatorNode(context=c)
        self.nodes = [
            self.plant, self.estimator, ControllerNode(context=c), ReferenceNode(context=c),
            GpsNode(context=c, cli_args=["--ros-args", "-r", "gps/fix:=gps/raw"]),
            ImuNode(context=c, cli_args=["--ros-args", "-r", "imu/data:=imu/raw"]),
            GyroNode(context=c)]
        self.relay = Relay(c, spoil)
        self.executor = SingleThreadedExecutor(context=c)
        for node in [*self.nodes, self.relay.node]:
            self.executor.add_node(node)
        # Every subscription of the graph matched before tick 0 goes out.
        self.spin_until(lambda: all(s.get_publisher_count() >= 1
                                    for node in [*self.nodes, self.relay.node]
                                    for s in node.subscriptions))

    def spin_until(self, condition, timeout_s: float = 60.0) -> None:
        deadline = time.perf_counter() + timeout_s
        while not condition():
            assert time.perf_counter() < deadline, "timed out"
            self.executor.spin_once(timeout_sec=0.01)

    def fly(self) -> dict[str, int]:
        """Run the scenario to its end; the estimator's counts."""
        self.plant.start()
        self.spin_until(lambda: self.plant.finished and self.estimator.tick == self.plan.ticks
                        and len(self.relay.estimate) == self.plan.ticks)
        return self.estimator.counts

    def close(self) -> None:
        self.executor.shutdown()
        for node in [*self.nodes, self.relay.node]:
            node.destroy_node()
        rclpy.try_shutdown(context=self.context)


@pytest.fixture
def rig_with(tmp_path):
    rigs = []

    def make(spoil):
        rigs.append(Rig(tmp_path, spoil))
        return rigs[-1]

    yield make
    for rig in rigs:
        rig.close()


#: The GPS fixes spoiled, by tick (the GPS samples every 10th): a NaN latitude
#: (t = 0.5-0.9 s); no fix and 1 km east (t = 1-2.4 s).
NAN_LATITUDE = range(50, 100)
NO_FIX = range(100, 250)
#: Copies of the fix of tick 250 stamped where the GPS is not due: at tick 255, and
#: at tick 250 plus 1 ns (no tick at all).
NOT_DUE_STAMPS = (255 * TICK_NS, 250 * TICK_NS + 1)
#: A copy of the fix of tick 260 stamped at tick 240, estimated already by then.
STALE_STAMPS = (240 * TICK_NS,)


def test_bad_fixes_are_refused_counted_and_logged_once_and_the_run_flies_on(rig_with, capfd):
    def spoil(sensor, tick, msg):
        if sensor != "gps":
            return [msg]
        if tick in NAN_LATITUDE:
            msg.latitude = math.nan
        elif tick in NO_FIX:
            msg.status.status = NavSatStatus.STATUS_NO_FIX
            msg.longitude += 1000.0 / (111_320.0 * math.cos(math.radians(msg.latitude)))
        elif tick == 250:
            copies = [restamped(NavSatFix(), stamp) for stamp in NOT_DUE_STAMPS]
            for copy in copies:
                copy.latitude, copy.longitude, copy.altitude = (msg.latitude, msg.longitude,
                                                                msg.altitude)
                copy.position_covariance = msg.position_covariance
                copy.position_covariance_type = msg.position_covariance_type
            return [msg, *copies]
        elif tick == 260:
            return [msg, *(restamped(NavSatFix(), stamp) for stamp in STALE_STAMPS)]
        return [msg]

    rig = rig_with(spoil)
    capfd.readouterr()
    counts = rig.fly()
    err = capfd.readouterr().err
    print({k: v for k, v in counts.items() if k.startswith("gps")})
    fixes = due_ticks(rig.plan.values("gps"), "gps", rig.plan.ticks)
    nonfinite = sum(tick in NAN_LATITUDE for tick in fixes)
    no_fix = sum(tick in NO_FIX for tick in fixes)
    assert counts["gps_rejected_nonfinite"] == nonfinite > 0
    assert counts["gps_rejected_no_fix"] == no_fix > 0
    assert counts["gps_rejected_not_due"] == len(NOT_DUE_STAMPS)
    assert counts["gps_rejected"] == nonfinite + no_fix + len(NOT_DUE_STAMPS)
    assert counts["gps_stale"] == len(STALE_STAMPS)
    assert counts["gps_accepted"] == len(fixes) - nonfinite - no_fix  # every other fix
    assert counts["callback_errors"] == 0
    for key in ("imu_orientation", "imu_specific_force", "gyro"):
        assert counts[f"{key}_rejected"] == 0
    # One line per reason as it starts, the next ones at most once a second; no traceback.
    for reason in ("nonfinite", "no_fix", "not_due"):
        check_warned(err, f"GPS fix rejected: {reason}")
    check_warned(err, "a tick estimated already", counted=False)
    assert "Traceback" not in err and "[ERROR]" not in err, err
    # Observation: the no-fix fixes 1 km off were fused (287 m estimate error).
    errors = rig.relay.position_errors_m()
    print("largest estimate error, m:", errors.max())
    assert np.all(np.isfinite(errors)) and errors.max() < 0.5
    assert np.all(np.isfinite(rig.estimator.filter.x))


#: The IMU samples spoiled, by tick (the IMU samples every tick): a NaN quaternion;
#: a specific force of 1e9 m/s²; both fields marked unknown (covariance element
#: 0 = -1, as in an outage).
NAN_QUATERNION = range(20, 30)
HUGE_FORCE = range(40, 50)
UNKNOWN = range(60, 70)


def test_bad_imu_samples_are_refused_field_by_field_and_the_run_flies_on(rig_with, capfd):
    def spoil(sensor, tick, msg):
        if sensor != "imu":
            return [msg]
        if tick in NAN_QUATERNION:
            msg.orientation.x = math.nan
        elif tick in HUGE_FORCE:
            msg.linear_acceleration.z = 1e9
        elif tick in UNKNOWN:
            msg.orientation_covariance[0] = -1.0
            msg.linear_acceleration_covariance[0] = -1.0
        return [msg]

    rig = rig_with(spoil)
    capfd.readouterr()
    counts = rig.fly()
    err = capfd.readouterr().err
    print({k: v for k, v in counts.items() if k.startswith("imu")})
    samples = due_ticks(rig.plan.values("imu"), "imu", rig.plan.ticks)

    def spoilt(ticks: range) -> int:
        return sum(tick in ticks for tick in samples)

    assert counts["imu_orientation_rejected_nonfinite"] == spoilt(NAN_QUATERNION) > 0
    assert counts["imu_specific_force_rejected_innovation"] == spoilt(HUGE_FORCE) > 0
    assert counts["imu_orientation_rejected_unknown_covariance"] == spoilt(UNKNOWN) > 0
    assert counts["imu_specific_force_rejected_unknown_covariance"] == spoilt(UNKNOWN)
    orientation = spoilt(NAN_QUATERNION) + spoilt(UNKNOWN)
    force = spoilt(HUGE_FORCE) + spoilt(UNKNOWN)
    assert counts["imu_orientation_rejected"] == orientation
    assert counts["imu_specific_force_rejected"] == force
    assert counts["imu_orientation_accepted"] == len(samples) - orientation
    # None at tick 0: the specific force needs the command applied since the last tick.
    assert counts["imu_specific_force_accepted"] == len(samples) - 1 - force
    assert counts["gps_rejected"] == counts["gyro_rejected"] == counts["callback_errors"] == 0
    check_warned(err, "IMU orientation rejected: nonfinite")
    check_warned(err, "IMU specific force rejected: innovation")
    check_warned(err, "IMU orientation rejected: unknown_covariance")
    assert "Traceback" not in err and "[ERROR]" not in err, err
    # Observation: the 1e9 m/s² specific force moved the estimate 1.3e7 m.
    errors = rig.relay.position_errors_m()
    print("largest estimate error, m:", errors.max())
    assert errors.max() < 0.3


def test_the_gates_are_parameters_that_take_effect_at_run_time():
    context = rclpy.Context()
    rclpy.init(args=["test_gating_nodes"], context=context)
    node = EstimatorNode(context=context)
    try:
        described = node.describe_parameters(["innovation_gate.gps_sd"])[0]
        assert "standard deviations" in described.description
        assert described.floating_point_range[0].from_value == 1.0
        refused = node.set_parameters([Parameter("innovation_gate.gps_sd", value=0.5)])[0]
        assert not refused.successful and "innovation_gate.gps_sd" in refused.reason
        x = node.filter.x
        result = node.set_parameters([Parameter("innovation_gate.gps_sd", value=3.0)])[0]
        assert result.successful, result.reason
        (gps,) = node.config.fusion.channels_of("gps")
        assert gps.gate == pytest.approx(14.156, abs=1e-3)  # 3 σ on three values
        np.testing.assert_array_equal(node.filter.x, x)  # the estimate carries on
    finally:
        node.destroy_node()
        rclpy.try_shutdown(context=context)
