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

"""Property tests (hypothesis): whatever the fields of a message, no callback raises.

The estimator node and the plant node run in this process and are fed
through their subscription callbacks, unguarded, the records a publisher in
this process could hand them: fields finite, non-finite or extreme, arrays of
the wrong length, any frame, stamps of the due tick, of a tick when the sensor
is not due, between ticks, of ticks already done. Asserted: nothing raises,
every tick is still estimated (or answered), the state stays finite, nothing
non-finite is fused, and the counts add up: each update accepted or rejected
exactly once, each rejection under exactly one reason, each command counted
once.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quad_ros.run.plan import plan_run, write_parameter_file
from quad_ros.ros import conversions, codecs
from quad_ros.core import sensors
from quad_ros.core.sensors import checks
from quad_ros.core.sensors.baro import pressure_pa
from quad_ros.core.vehicle.frames import euler_to_quaternion
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.sensors.spec import UNKNOWN_COVARIANCE, diagonal_covariance
from quad_ros.core.geodesy import GeodeticDatum
from quad_ros.nodes.estimator import EstimatorNode
from quad_ros.nodes.plant import PlantNode

#: Modest and reproducible: a few seconds in all, the same examples on every run.
PROPERTIES = settings(max_examples=80, deadline=None, database=None, derandomize=True,
                      suppress_health_check=[HealthCheck.too_slow])

TICK_NS = 10_000_000  # the default profile's control period
DATUM = GeodeticDatum()
HOVER_SPEED = math.sqrt(VehicleParams().hover_gamma)
CHANNELS = {"gps": ("gps",), "imu": ("imu_orientation", "imu_specific_force"),
            "gyro": ("gyro",), "baro": ("baro",)}
#: The control ticks between two samples of each sensor (GPS 10 Hz, baro 20 Hz).
EVERY = {"gps": 10, "imu": 1, "gyro": 1, "baro": 5}


@pytest.fixture(scope="module")
def ros_args(tmp_path_factory) -> list[str]:
    """The module's context starts its nodes from a long scenario (the examples never
    reach its end) with every sensor fused."""
    plan = plan_run("mission_noisy", seed=0, duration_s=3600.0,
                    overrides={"/**/estimator": {"use_baro": True}})
    params = write_parameter_file(plan, tmp_path_factory.mktemp("properties") / "p.yaml")
    return ["test_properties", "--ros-args", "--params-file", str(params)]


@pytest.fixture(scope="module")
def estimator(context):
    node = EstimatorNode(context=context)
    yield node
    node.destroy_node()


@pytest.fixture(scope="module")
def plant(context):
    node = PlantNode(context=context)
    node.start()  # tick 0 out; nothing listens, the callbacks are called directly
    yield node
    node.destroy_node()


# --- strategies -------------------------------------------------------------------------------

SPECIAL = st.sampled_from([math.nan, math.inf, -math.inf, 1e308, -1e308, 1e154, 5e-324,
                           -0.0, 1e9, -1.0])
ANY_FLOAT = st.one_of(st.floats(allow_nan=True, allow_infinity=True), SPECIAL)


def vector(good, length: int):
    """Mostly ``length`` values near ``good``, else any values of any length up to length + 3."""
    near = st.tuples(*(st.floats(g - 0.05, g + 0.05) for g in good))
    return st.one_of(near, near, st.lists(ANY_FLOAT, min_size=length, max_size=length).map(tuple),
                     st.lists(ANY_FLOAT, max_size=length + 3).map(tuple))


def covariance(sigma: float):
    return st.one_of(st.just(diagonal_covariance((sigma,) * 3)), st.just(UNKNOWN_COVARIANCE),
                     st.lists(ANY_FLOAT, min_size=9, max_size=9).map(tuple),
                     st.lists(st.floats(0.0, 1.0), max_size=12).map(tuple))


FRAMES = st.one_of(st.sampled_from(["base_link", "map", "imu_link", ""]), st.text(max_size=8))
NEAR_LATITUDE = st.floats(DATUM.latitude_deg - 1e-5, DATUM.latitude_deg + 1e-5)  # ±1.1 m
NEAR_LONGITUDE = st.floats(DATUM.longitude_deg - 1e-5, DATUM.longitude_deg + 1e-5)
NEAR_ALTITUDE = st.floats(DATUM.altitude_m - 1.0, DATUM.altitude_m + 1.0)
GOOD_FIX = st.fixed_dictionaries({
    "frame_id": FRAMES, "status": st.just(0), "service": st.just(1),
    "latitude": NEAR_LATITUDE, "longitude": NEAR_LONGITUDE, "altitude": NEAR_ALTITUDE,
    "position_covariance": st.just(diagonal_covariance((0.5,) * 3)),
    "position_covariance_type": st.just(2),
})
ANY_FIX = st.fixed_dictionaries({
    "frame_id": FRAMES,
    "status": st.one_of(st.sampled_from([-1, 0, 1, 2]), st.integers(-128, 127)),
    "service": st.integers(0, 15),
    "latitude": st.one_of(NEAR_LATITUDE, ANY_FLOAT),
    "longitude": st.one_of(NEAR_LONGITUDE, ANY_FLOAT),
    "altitude": st.one_of(NEAR_ALTITUDE, ANY_FLOAT),
    "position_covariance": covariance(0.5),
    "position_covariance_type": st.one_of(st.sampled_from([0, 1, 2, 3]), st.integers(0, 255)),
})
GPS_FIELDS = st.one_of(GOOD_FIX, ANY_FIX)
#: Near level: a unit quaternion of small angles, or any four values of any length.
ORIENTATION = st.one_of(
    st.tuples(*[st.floats(-0.05, 0.05)] * 3).map(lambda angles: tuple(
        euler_to_quaternion(*angles))),
    st.lists(ANY_FLOAT, min_size=4, max_size=4).map(tuple),
    st.lists(ANY_FLOAT, max_size=7).map(tuple))
IMU_FIELDS = st.fixed_dictionaries({
    "frame_id": FRAMES,
    "orientation": ORIENTATION,
    "orientation_covariance": covariance(0.01),
    "angular_velocity": vector((0.0, 0.0, 0.0), 3),
    "angular_velocity_covariance": st.just(UNKNOWN_COVARIANCE),
    "linear_acceleration": vector((0.0, 0.0, 9.8), 3),
    "linear_acceleration_covariance": covariance(0.05),
})
GYRO_FIELDS = st.fixed_dictionaries({
    "frame_id": FRAMES,
    "orientation": st.just((0.0, 0.0, 0.0, 1.0)),
    "orientation_covariance": st.just(UNKNOWN_COVARIANCE),
    "angular_velocity": vector((0.0, 0.0, 0.0), 3),
    "angular_velocity_covariance": covariance(0.005),
    "linear_acceleration": st.just((0.0, 0.0, 0.0)),
    "linear_acceleration_covariance": st.just(UNKNOWN_COVARIANCE),
})
#: The pressure of a height within ±0.2 m of the ground (inside the gate of the
#: estimate there), or any value; a variance of (1.2 Pa)², the message's unknown
#: (0), REP-145's −1, or any value.
NEAR_PRESSURE = st.floats(pressure_pa(DATUM.altitude_m + 0.2), pressure_pa(DATUM.altitude_m - 0.2))
BARO_FIELDS = st.fixed_dictionaries({
    "frame_id": FRAMES,
    "fluid_pressure": st.one_of(NEAR_PRESSURE, NEAR_PRESSURE, ANY_FLOAT),
    "variance": st.one_of(st.just(1.44), st.just(1.44), st.just(0.0), st.just(-1.0), ANY_FLOAT),
})
FIELDS = {"gps": GPS_FIELDS, "imu": IMU_FIELDS, "gyro": GYRO_FIELDS, "baro": BARO_FIELDS}


def record(sensor: str, fields: dict, stamp_ns: int):
    return codecs.CODECS[sensors.spec_of(sensor).message].record(stamp_ns=stamp_ns, **fields)


COMMAND = st.fixed_dictionaries({
    "name": st.one_of(st.just(conversions.ROTOR_NAMES),
                      st.lists(st.sampled_from(["rotor_1", "rotor_2", "rotor_3", "rotor_4",
                                                "x"]), max_size=5).map(tuple)),
    "velocity": st.one_of(st.tuples(*[st.floats(0.8 * HOVER_SPEED, 1.2 * HOVER_SPEED)] * 4),
                          st.lists(ANY_FLOAT, max_size=6).map(tuple)),
})
#: Where an extra message is stamped, relative to the tick being estimated.
EXTRA_STAMPS = st.one_of(
    st.tuples(st.just("stale"), st.integers(2, 50)),        # that many ticks back
    st.tuples(st.just("between"), st.integers(1, TICK_NS - 1)),  # ns after a tick
    st.tuples(st.just("not_due"), st.integers(0, 30)),  # ticks ahead, the sensor not due there
    st.tuples(st.just("negative"), st.integers(1, 2 ** 40)),  # ns before t = 0
    st.tuples(st.just("huge"), st.sampled_from([2 ** 63 - 1, 2 ** 62 + 1])))
EXTRA = st.sampled_from(sensors.NAMES).flatmap(
    lambda sensor: st.tuples(st.just(sensor), EXTRA_STAMPS, FIELDS[sensor]))
TICK = st.fixed_dictionaries({
    "command": COMMAND,
    **FIELDS,
    "extras": st.lists(EXTRA, max_size=3),
})


# --- the estimator ---------------------------------------------------------------------------


def finite_fields(sensor: str, fields: dict, channel: str) -> bool:
    """Whether every number the update of ``channel`` reads is finite (lengths aside)."""
    keys = {"gps": ("latitude", "longitude", "altitude", "position_covariance"),
            "imu_orientation": ("orientation", "orientation_covariance"),
            "imu_specific_force": ("linear_acceleration", "linear_acceleration_covariance"),
            "gyro": ("angular_velocity", "angular_velocity_covariance"),
            "baro": ("fluid_pressure", "variance")}[channel]
    values = []
    for key in keys:
        value = fields[key]
        values.extend(value if isinstance(value, tuple) else (value,))
    return all(math.isfinite(v) for v in values)


def totals(counts: dict, channel: str) -> tuple[int, int, int]:
    """(accepted, rejected, rejected summed over the reasons) of ``channel``."""
    reasons = sum(counts.get(f"{channel}_rejected_{r}", 0) for r in checks.REASONS)
    return counts.get(f"{channel}_accepted", 0), counts.get(f"{channel}_rejected", 0), reasons


@PROPERTIES
@given(ticks=st.lists(TICK, min_size=1, max_size=4))
def test_the_estimator_takes_any_sensor_message_and_estimates_every_tick(estimator, ticks):
    node = estimator
    errors = node.counts["callback_errors"]
    for tick_input in ticks:
        k = node.tick
        stamp = k * TICK_NS
        before = dict(node.counts)
        expected = {channel: 0 for channels in CHANNELS.values() for channel in channels}
        stale = dict.fromkeys(CHANNELS, 0)
        if k > 0:  # the command applied since the last tick, whatever it holds
            node._on_command(codecs.JointStateRecord(stamp - TICK_NS, "base_link", position=(),
                                                   effort=(), **tick_input["command"]))
        for sensor, (kind, offset), fields in tick_input["extras"]:
            # Older than the tick done last: stale, dropped. Newer, but no tick when the
            # sensor is due: rejected, not due.
            if kind == "stale":
                if k < 2:
                    continue
                extra_stamp = max(0, k - offset) * TICK_NS
            elif kind == "between":
                extra_stamp = stamp + offset
            elif kind == "not_due":
                if (k + offset) % EVERY[sensor] == 0:
                    continue  # IMU and gyro are due at every tick, GPS at every 10th
                extra_stamp = (k + offset) * TICK_NS
            elif kind == "negative":
                extra_stamp = -offset
            else:
                extra_stamp = offset
            if extra_stamp < node.inbox.done_ns:
                stale[sensor] += 1
            else:
                for channel in CHANNELS[sensor]:
                    expected[channel] += 1
            node._on_input(sensor, record(sensor, fields, extra_stamp))
        due = [sensor for sensor in sensors.NAMES if k % EVERY[sensor] == 0]
        for sensor in due:
            node._on_input(sensor, record(sensor, tick_input[sensor], stamp))
            for channel in CHANNELS[sensor]:
                expected[channel] += channel != "imu_specific_force" or k > 0

        assert node.tick == k + 1  # estimated, whatever came
        assert node.inbox.answer.stamp_ns == stamp
        for channel, number in expected.items():
            accepted, rejected, reasons = totals(node.counts, channel)
            was = totals(before, channel)
            assert (accepted - was[0]) + (rejected - was[1]) == number, channel
            assert rejected == reasons, channel
            sensor = channel.split("_")[0]
            if sensor in due and not finite_fields(sensor, tick_input[sensor], channel):
                assert accepted == was[0], channel  # nothing non-finite is fused
        for sensor, number in stale.items():
            assert node.counts.get(f"{sensor}_stale", 0) - before.get(f"{sensor}_stale", 0) \
                == number
        assert node.counts["callback_errors"] == errors
        x, P = node.filter.x, node.filter.P
        assert np.all(np.isfinite(x)) and np.all(np.isfinite(P))
        assert np.allclose(P, P.T, rtol=0, atol=1e-12 * np.abs(P).max())
        assert np.linalg.eigvalsh(P).min() > -1e-12 * np.abs(P).max()


# --- the plant -------------------------------------------------------------------------------

COMMAND_STAMP = st.one_of(st.just("expected"), st.just("expected"),
                          st.tuples(st.just("offset"), st.integers(-3 * TICK_NS, 3 * TICK_NS)),
                          st.sampled_from([-1, 0, 2 ** 63 - 1]))
COUNTS = ("commands_accepted", "commands_invalid", "commands_stale", "commands_duplicate")


@PROPERTIES
@given(commands=st.lists(st.tuples(COMMAND, COMMAND_STAMP, FRAMES), min_size=1, max_size=8))
def test_the_plant_takes_any_command_and_counts_each_once(plant, commands):
    errors = plant.counts["callback_errors"]
    for fields, when, frame in commands:
        before = {name: plant.counts[name] for name in COUNTS}
        tick, gamma = plant.tick, list(plant.gamma)
        expected = plant.time_ns()
        stamp = expected if when == "expected" else (
            expected + when[1] if isinstance(when, tuple) else when)
        command = codecs.JointStateRecord(stamp, frame, position=(), effort=(), **fields)
        plant._on_command(command)
        delta = {name: plant.counts[name] - before[name] for name in COUNTS}
        assert sorted(delta.values()) == [0, 0, 0, 1], delta  # counted once, under one name
        answered = stamp == expected  # the tick's command, valid or not, lets the plant on
        assert plant.tick == tick + answered
        if delta["commands_accepted"]:
            assert plant.gamma == conversions.parse_rotor_command(command)
        else:
            assert plant.gamma == gamma  # the last valid command kept
        assert all(math.isfinite(g) and g >= 0.0 for g in plant.gamma)
        assert all(math.isfinite(v) for v in plant.plant.state)
        assert plant.counts["callback_errors"] == errors


#: Records no decoder makes (the local bus carries what a node in this process
#: publishes): the field of the wrong type, and what they cost.
GARBAGE = {
    "names not a list": ({"name": 42}, "commands_invalid", 1),
    "speeds of text": ({"velocity": ("fast",) * 4}, "commands_invalid", 1),
    "speeds none": ({"velocity": None}, "commands_invalid", 1),
    "stamp of text": ({"stamp_ns": "soon"}, "commands_invalid", 0),
    "stamp a float": ({"stamp_ns": 0.0}, "commands_invalid", 0),
}


@pytest.mark.parametrize("case", list(GARBAGE))
def test_a_command_field_of_the_wrong_type_is_refused_as_invalid(plant, case):
    change, counted, ticks = GARBAGE[case]
    tick, gamma, before = plant.tick, list(plant.gamma), plant.counts[counted]
    command = codecs.JointStateRecord(plant.time_ns(), "base_link", conversions.ROTOR_NAMES, (),
                                    (HOVER_SPEED,) * 4, ())._replace(**change)
    plant._on_command(command)  # never raises
    assert plant.counts[counted] == before + 1
    assert plant.tick == tick + ticks  # a command stamped for the tick still answers it
    assert plant.gamma == gamma


@pytest.mark.parametrize("garbage", [None, "rotor_cmd", 3.5, (1, 2, 3)])
def test_input_that_is_no_record_at_all_costs_one_count_behind_the_guard(plant, garbage):
    guarded = plant.guard("rotor_cmd", plant._on_command)
    tick, gamma, errors = plant.tick, list(plant.gamma), plant.counts["callback_errors"]
    guarded(garbage)  # never raises
    assert plant.counts["callback_errors"] == errors + 1
    assert plant.tick == tick and plant.gamma == gamma


@pytest.mark.parametrize("garbage", [None, "gps/fix", 3.5, (1, 2, 3)])
def test_input_that_is_no_record_at_all_costs_the_estimator_one_count(estimator, garbage):
    assert list(estimator.sensors) == list(sensors.NAMES)
    for sensor in estimator.sensors:
        guarded = estimator.guard(f"{sensor}/data", lambda m, s=sensor: estimator._on_input(s, m))
        errors, tick, x = estimator.counts["callback_errors"], estimator.tick, estimator.filter.x
        guarded(garbage)  # never raises
        assert estimator.counts["callback_errors"] == errors + 1
        assert estimator.tick == tick
        np.testing.assert_array_equal(estimator.filter.x, x)
