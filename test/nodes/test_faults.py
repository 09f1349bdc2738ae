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

"""Sensor faults (docs/faults.md) in the sensor nodes: a node behind a fault sends,
tick by tick, what the core sensor behind the same fault sends, and its faults
are parameters set at run time (the faults themselves: ``core/test_faults.py``).
"""

from __future__ import annotations

import math

import pytest
from rclpy.parameter import Parameter

from quad_ros.core import sensors
from quad_ros.core.sensors.config import sensor_config
from quad_ros.core.sensors.faults import Window
from quad_ros.core.sensors.gps import COVARIANCE_TYPE_UNKNOWN, STATUS_NO_FIX
from quad_ros.core.sensors.spec import Truth
from quad_ros.core.timing import tick_stamp_ns
from quad_ros.nodes.sensor import sensor_node
from quad_ros.ros import codecs, conversions
from quad_ros.ros.bus import LocalBus

from helpers import FAULT_BIAS, due_ticks, moving_acceleration, moving_truth, sensor_values

#: The sensors that can fail: every sensor of the catalog.
FAULTY_SENSORS = sensors.NAMES
G = 9.8
RUN_SEED = 7
CONTROL_DT_S = 0.01
#: Ticks fed to a node: t = 0 to 0.4 s.
TICKS = 41
#: The outage the nodes are fed through, [start, end) s, and a bias after it.
OUTAGE_S = (0.1, 0.25)
BIAS_S = (0.25, 0.3)


NODES = {name: (sensor_node(name), sensors.spec_of(name).topic) for name in FAULTY_SENSORS}


def feed(context, sensor: str, ticks: int, overrides: dict) -> tuple[object, list]:
    """A sensor node on a local bus fed ``ticks`` ticks of :func:`moving_truth`; returns
    it and the records it published."""
    node_class, topic = NODES[sensor]
    bus = LocalBus()
    node = node_class(context=context, bus=bus, parameter_overrides=[
        Parameter("run_seed", value=RUN_SEED),
        *(Parameter(f"faults.{k}", value=v) for k, v in overrides.items())])
    sent: list = []
    bus.subscribe(f"/quad/{topic}", sent.append)
    for k in range(ticks):
        stamp = tick_stamp_ns(k, 10, 0.001)
        t = k * CONTROL_DT_S
        bus.publish("/quad/ground_truth/odom", conversions.odometry_from_state(moving_truth(t),
                                                                               stamp))
        bus.publish("/quad/ground_truth/accel",
                    conversions.accel_stamped(moving_acceleration(t), stamp))
        bus.drain()
    return node, sent


def expected_messages(sensor: str, ticks: int, overrides: dict) -> list:
    """What the core sensor behind the same faults sends for the truth the node gets
    (the IMU reads its attitude back from the Odometry's quaternion, as the node does)."""
    core = sensor_config(sensor, sensor_values(sensor, **overrides)).make_sensor(RUN_SEED)
    sent = []
    for k in range(ticks):
        stamp = tick_stamp_ns(k, 10, 0.001)
        odom = conversions.odometry_from_state(moving_truth(k * CONTROL_DT_S), stamp)
        if not core.due(stamp * 1e-9):
            continue
        sample = core.measure(Truth(conversions.state_from_odometry(odom),
                                    moving_acceleration(k * CONTROL_DT_S), G))
        sent.append(conversions.sensor_message(sensors.spec_of(sensor), sample, stamp))
    return sent


@pytest.mark.parametrize("sensor", FAULTY_SENSORS)
def test_a_sensor_node_in_outage_answers_each_due_tick_with_the_core_loops_messages(
        context, sensor):
    overrides = {"outage_s": list(OUTAGE_S), "bias_s": list(BIAS_S), **FAULT_BIAS[sensor]}
    node, sent = feed(context, sensor, TICKS, overrides)
    try:
        expected = expected_messages(sensor, TICKS, overrides)
        values = sensor_values(sensor)
        due = due_ticks(values, sensor, TICKS)  # every due tick answered, in the outage too
        duration_s = (TICKS - 1) * CONTROL_DT_S
        assert len(due) == math.floor(duration_s * values[f"{sensor}_rate_hz"] + 1e-9) + 1
        assert [r.stamp_ns for r in sent] == [r.stamp_ns for r in expected]
        assert [r.stamp_ns for r in sent] == [tick_stamp_ns(k, 10, 0.001) for k in due]
        codec = codecs.CODECS[sensors.spec_of(sensor).message]
        # Byte for byte (NaN != NaN, so not as records): the node sends the core's samples.
        assert [codec.encode(r) for r in sent] == [codec.encode(r) for r in expected]
        start, end = (round(t / CONTROL_DT_S) for t in OUTAGE_S)  # its ticks
        lost = [r for r in sent if tick_stamp_ns(start, 10, 0.001) <= r.stamp_ns
                < tick_stamp_ns(end, 10, 0.001)]
        assert len(lost) == sum(start <= k < end for k in due) > 0
        for record in lost:
            if sensor == "gps":
                assert record.status == STATUS_NO_FIX and math.isnan(record.latitude)
                assert record.position_covariance_type == COVARIANCE_TYPE_UNKNOWN
            elif sensor == "imu":
                assert record.orientation_covariance[0] == -1.0
                assert record.linear_acceleration_covariance[0] == -1.0
            elif sensor == "baro":
                assert math.isnan(record.fluid_pressure) and record.variance == 0.0
            else:
                assert record.angular_velocity_covariance[0] == -1.0
    finally:
        node.destroy_node()


def test_faults_can_be_set_at_run_time_and_a_bad_window_is_refused(context):
    node, _ = feed(context, "gps", 1, {})
    try:
        assert not node.config.faults.any
        result = node.set_parameters([Parameter("faults.outage_s", value=[12.0, 22.0])])[0]
        assert result.successful, result.reason
        assert node.config.faults.outage == Window(12.0, 22.0)
        assert not node.describe_parameters(["faults.outage_s"])[0].read_only
        result = node.set_parameters([Parameter("faults.stuck_s", value=[5.0, 4.0])])[0]
        assert not result.successful and "'faults.stuck_s'" in result.reason
        assert node.config.faults.stuck == Window()
    finally:
        node.destroy_node()
