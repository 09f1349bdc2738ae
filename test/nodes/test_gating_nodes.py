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

"""Bad sensor messages in a running graph (SPEC §8): refused, counted, logged once, flown through.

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

from helpers import restamped, stamp_ns

GpsNode = sensor_node("gps")
GyroNode = sensor_node("gyro")
ImuNode = sensor_node("imu")

DURATION_S = 3.0
TICK_NS = 10_000_000
QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: What ``ros2 topic pub`` offers: reliable, volatile, depth 10.
PUB_QOS = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)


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


def warnings_about(err: str, text: str) -> list[str]:
    return [line for line in err.splitlines() if "[WARN]" in line and text in line]


def test_bad_fixes_are_refused_counted_and_logged_once_and_the_run_flies_on(rig_with, capfd):
    # GPS ticks are every 10th: ticks 50-90 (t = 0.5-0.9 s) NaN latitude; ticks 100-240
    # (t = 1-2.4 s) no fix, 1 km east; the fix of tick 250 copied to tick 255 (GPS not
    # due), to tick 250 plus 1 ns (no tick), and the fix of tick 260 copied to tick
    # 240 (estimated already).
    def spoil(sensor, tick, msg):
        if sensor != "gps":
            return [msg]
        if 50 <= tick < 100:
            msg.latitude = math.nan
        elif 100 <= tick < 250:
            msg.status.status = NavSatStatus.STATUS_NO_FIX
            msg.longitude += 1000.0 / (111_320.0 * math.cos(math.radians(msg.latitude)))
        elif tick == 250:
            not_due = restamped(NavSatFix(), 255 * TICK_NS)
            off_grid = restamped(NavSatFix(), 250 * TICK_NS + 1)
            for copy in (not_due, off_grid):
                copy.latitude, copy.longitude, copy.altitude = (msg.latitude, msg.longitude,
                                                                msg.altitude)
                copy.position_covariance = msg.position_covariance
                copy.position_covariance_type = msg.position_covariance_type
            return [msg, not_due, off_grid]
        elif tick == 260:
            return [msg, restamped(NavSatFix(), 240 * TICK_NS)]
        return [msg]

    rig = rig_with(spoil)
    capfd.readouterr()
    counts = rig.fly()
    err = capfd.readouterr().err
    print({k: v for k, v in counts.items() if k.startswith("gps")})
    assert counts["gps_rejected_nonfinite"] == 5
    assert counts["gps_rejected_no_fix"] == 15
    assert counts["gps_rejected_not_due"] == 2
    assert counts["gps_rejected"] == 5 + 15 + 2
    assert counts["gps_stale"] == 1
    assert counts["gps_accepted"] == 31 - 5 - 15  # t = 0, 0.1, ..., 3.0
    assert counts["callback_errors"] == 0
    for key in ("imu_orientation", "imu_specific_force", "gyro"):
        assert counts[f"{key}_rejected"] == 0
    # One line per reason as it starts (the next ones at most once a second), no traceback.
    assert 1 <= len(warnings_about(err, "GPS fix rejected: nonfinite")) <= 2, err
    assert 1 <= len(warnings_about(err, "GPS fix rejected: no_fix")) <= 3, err
    assert "Traceback" not in err and "[ERROR]" not in err, err
    # Observation: the no-fix fixes 1 km off were fused (287 m estimate error).
    errors = rig.relay.position_errors_m()
    print("largest estimate error, m:", errors.max())
    assert np.all(np.isfinite(errors)) and errors.max() < 0.5
    assert np.all(np.isfinite(rig.estimator.filter.x))


def test_bad_imu_samples_are_refused_field_by_field_and_the_run_flies_on(rig_with, capfd):
    # IMU every tick: ticks 20-29 a NaN quaternion; 40-49 a specific force of 1e9 m/s²;
    # 60-69 both fields marked unknown (covariance element 0 = -1, as in an outage).
    def spoil(sensor, tick, msg):
        if sensor != "imu":
            return [msg]
        if 20 <= tick < 30:
            msg.orientation.x = math.nan
        elif 40 <= tick < 50:
            msg.linear_acceleration.z = 1e9
        elif 60 <= tick < 70:
            msg.orientation_covariance[0] = -1.0
            msg.linear_acceleration_covariance[0] = -1.0
        return [msg]

    rig = rig_with(spoil)
    capfd.readouterr()
    counts = rig.fly()
    err = capfd.readouterr().err
    print({k: v for k, v in counts.items() if k.startswith("imu")})
    assert counts["imu_orientation_rejected_nonfinite"] == 10
    assert counts["imu_specific_force_rejected_innovation"] == 10
    assert counts["imu_orientation_rejected_unknown_covariance"] == 10
    assert counts["imu_specific_force_rejected_unknown_covariance"] == 10
    assert counts["imu_orientation_rejected"] == counts["imu_specific_force_rejected"] == 20
    assert counts["imu_orientation_accepted"] == 301 - 20
    assert counts["imu_specific_force_accepted"] == 300 - 20  # none at tick 0: no command yet
    assert counts["gps_rejected"] == counts["gyro_rejected"] == counts["callback_errors"] == 0
    assert len(warnings_about(err, "IMU orientation rejected: nonfinite")) == 1, err
    assert len(warnings_about(err, "IMU specific force rejected: innovation")) == 1, err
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
