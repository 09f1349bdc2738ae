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

"""Bad input (docs/faults.md): one clear line naming what is wrong, never a traceback, and the
running graph keeps its last valid state.

Covered: rotor commands with NaN, infinities or the wrong length sent to a running
plant; parameters set out of range at run time; node executables started with a
bad parameter file; ``quad-ros run`` with an unknown scenario or a bad option.
"""

from __future__ import annotations

import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from nav_msgs.msg import Odometry
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from quad_ros import cli
from quad_ros.core import sensors
from quad_ros.run.plan import plan_run, write_parameter_file
from quad_ros.ros import conversions, registry, codecs
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.nodes.controller import ControllerNode
from quad_ros.nodes.plant import PlantNode
from quad_ros.nodes.sensor import sensor_node

from helpers import ROOT, check_rate_limited, log_records, stamp_ns, subprocess_env

GpsNode = sensor_node("gps")
BaroNode = sensor_node("baro")

HOVER = VehicleParams().hover_gamma
QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
#: The plant's lines about bad input repeat at most once a second (wall time).
RATE_LIMIT_S = 1.0


@pytest.fixture(scope="module")
def params_file(tmp_path_factory) -> Path:
    """The run parameters of ``hover`` (at rest at 5 m; the plant waits to be started)."""
    plan = plan_run("hover")
    return write_parameter_file(plan, tmp_path_factory.mktemp("bad_input") / "params.yaml")


@pytest.fixture(scope="module")
def ros_args(params_file) -> list[str]:
    """The module's context starts its nodes from ``hover``'s parameters."""
    return ["test_bad_input", "--ros-args", "--params-file", str(params_file)]


class Rig:
    """A plant, and a node that commands it as ``ros2 topic pub`` would (default QoS:
    reliable, volatile, depth 10) and keeps the ground truth it publishes."""

    def __init__(self, context) -> None:
        self.plant = PlantNode(context=context)
        self.node = Node("commander", namespace="quad", context=context)
        self.publisher = self.node.create_publisher(JointState, "rotor_cmd", 10)
        self.truth: list[Odometry] = []
        self.node.create_subscription(Odometry, "ground_truth/odom", self.truth.append, QOS)
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.plant)
        self.executor.add_node(self.node)
        self.spin_until(lambda: self.publisher.get_subscription_count() >= 1
                        and self.plant.odom_pub.get_subscription_count() >= 1)

    def spin_until(self, condition, timeout_s: float = 10.0) -> None:
        deadline = time.perf_counter() + timeout_s
        while not condition():
            assert time.perf_counter() < deadline, "timed out"
            self.executor.spin_once(timeout_sec=0.01)

    def send(self, speeds, names=conversions.ROTOR_NAMES, stamp: int | None = None) -> None:
        """Publish one command, stamped with the newest tick unless told otherwise."""
        msg = JointState(name=list(names), velocity=[float(v) for v in speeds])
        stamp = stamp_ns(self.truth[-1]) if stamp is None else stamp
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
        self.publisher.publish(msg)

    def command(self, speeds, names=conversions.ROTOR_NAMES) -> None:
        """Send one command for the newest tick and wait for the tick it lets out."""
        ticks = len(self.truth)
        self.send(speeds, names)
        self.spin_until(lambda: len(self.truth) == ticks + 1)

    def counts_reach(self, name: str, value: int) -> None:
        self.spin_until(lambda: self.plant.counts[name] >= value)

    def close(self) -> None:
        self.executor.shutdown()
        self.node.destroy_node()
        self.plant.destroy_node()


@pytest.fixture
def rig(context):
    r = Rig(context)
    yield r
    r.close()


HOVER_SPEED = math.sqrt(HOVER)
BAD_COMMANDS = {
    "nan": ([math.nan, HOVER_SPEED, HOVER_SPEED, HOVER_SPEED], None, "rotor_1 speed is nan"),
    "inf": ([HOVER_SPEED, HOVER_SPEED, math.inf, HOVER_SPEED], None, "rotor_3 speed is inf"),
    "negative": ([HOVER_SPEED, -1.0, HOVER_SPEED, HOVER_SPEED], None, "rotor_2 speed is -1.0"),
    "three values": ([HOVER_SPEED] * 3, ("rotor_1", "rotor_2", "rotor_3"), "must name"),
    "five speeds": ([HOVER_SPEED] * 5, None, "got 5"),
    "empty": ([], None, "got 0"),
    "wrong names": ([HOVER_SPEED] * 4, ("a", "b", "c", "d"), "must name rotor_1"),
}


@pytest.mark.parametrize("case", list(BAD_COMMANDS))
def test_a_bad_rotor_command_is_refused_and_the_last_valid_one_kept(rig, capfd, case):
    speeds, names, reason = BAD_COMMANDS[case]
    rig.plant.start()
    rig.spin_until(lambda: len(rig.truth) == 1)  # tick 0
    rig.command([HOVER_SPEED] * 4)               # tick 1: a valid hover command
    capfd.readouterr()
    rig.command(speeds, names or conversions.ROTOR_NAMES)  # the bad one still answers its tick
    rig.command([HOVER_SPEED] * 4)               # and the graph goes on
    err = capfd.readouterr().err
    errors = [line for line in err.splitlines() if "[ERROR]" in line]
    assert len(errors) == 1, err
    assert "[quad.plant]" in errors[0] and "rotor_cmd" in errors[0]
    assert reason in errors[0] and "keeping the last valid command" in errors[0]
    assert "Traceback" not in err
    assert rig.plant.counts["commands_invalid"] == 1
    assert rig.plant.counts["commands_accepted"] == 2
    assert rig.plant.tick == 3 and len(rig.truth) == 4
    assert rig.plant.gamma == pytest.approx([HOVER] * 4, abs=1e-15)
    # The plant flew the hover command through the bad tick: still at rest at 5 m.
    for msg in rig.truth:
        p = msg.pose.pose.position
        assert abs(p.x) < 1e-9 and abs(p.y) < 1e-9 and abs(p.z - 5.0) < 1e-9
    assert rig.plant.plant.time_s == pytest.approx(0.03, abs=1e-12)


def test_bad_commands_in_a_row_keep_the_command_before_them(rig, capfd):
    rig.plant.start()
    rig.spin_until(lambda: len(rig.truth) == 1)
    climb = [math.sqrt(HOVER + 0.1)] * 4
    rig.command(climb)
    for speeds, names, _ in BAD_COMMANDS.values():
        rig.command(speeds, names or conversions.ROTOR_NAMES)
    assert rig.plant.counts["commands_invalid"] == len(BAD_COMMANDS)
    assert rig.plant.gamma == pytest.approx([HOVER + 0.1] * 4, abs=1e-15)
    # Every tick applied the climb command: z(t) rises as with constant thrust (> 5 m).
    heights = [m.pose.pose.position.z for m in rig.truth]
    assert heights == sorted(heights) and heights[-1] > 5.0 + 1e-4
    # Rate-limited: a line at the first bad command, then at most one a second.
    errors = log_records(capfd.readouterr().err, "ERROR", "keeping the last valid command")
    check_rate_limited(errors, RATE_LIMIT_S, "for the bad commands")
    assert BAD_COMMANDS[next(iter(BAD_COMMANDS))][2] in errors[0][1]


def test_a_command_for_another_tick_or_a_second_one_is_dropped_and_counted(rig, capfd):
    rig.plant.start()
    rig.spin_until(lambda: len(rig.truth) == 1)
    rig.command([HOVER_SPEED] * 4)  # answers tick 0: the plant is at tick 1
    capfd.readouterr()
    rig.send([2.0] * 4, stamp=0)  # tick 0 again: a second command for it
    rig.counts_reach("commands_duplicate", 1)
    rig.send([2.0] * 4, stamp=123)  # not a tick of this graph
    rig.send([2.0] * 4, stamp=stamp_ns(rig.truth[-1]) + 10_000_000)  # a tick not yet there
    rig.counts_reach("commands_stale", 2)
    assert rig.plant.tick == 1 and len(rig.truth) == 2  # nothing stepped the plant
    rig.command([HOVER_SPEED] * 4)
    assert rig.plant.tick == 2 and rig.plant.gamma == pytest.approx([HOVER] * 4, abs=1e-15)
    err = capfd.readouterr().err
    warnings = log_records(err, "WARN", "dropped")
    check_rate_limited(warnings, RATE_LIMIT_S, f"for the dropped commands in {err}")
    assert "a second command for that tick" in warnings[0][1]


def test_bytes_that_are_no_joint_state_are_dropped_with_one_line(rig, capfd):
    # The plant decodes the CDR itself (quad_ros.ros.codecs): a truncated message, or
    # one that is not little-endian CDR, is not a command and answers no tick.
    rig.plant.start()
    rig.spin_until(lambda: len(rig.truth) == 1)
    rig.command([HOVER_SPEED] * 4)
    capfd.readouterr()
    raw = rig.node.create_publisher(JointState, "rotor_cmd", 10)
    rig.spin_until(lambda: raw.get_subscription_count() >= 1)
    good = codecs.JOINT_STATE.encode(
        conversions.rotor_command([HOVER] * 4, stamp_ns(rig.truth[-1])))
    for data in (good[:-9], good[:6], b"\x00\x00\x00\x00" + good[4:]):
        raw.publish(data)
    rig.spin_until(lambda: rig.plant.counts.get("malformed_messages", 0) == 3)
    rig.command([HOVER_SPEED] * 4)  # the graph goes on
    err = capfd.readouterr().err
    errors = log_records(err, "ERROR")
    check_rate_limited(errors, RATE_LIMIT_S, f"for the malformed messages in {err}")
    assert "dropped a malformed sensor_msgs/msg/JointState" in errors[0][1]
    assert "Traceback" not in err
    assert rig.plant.counts["commands_accepted"] == 2 and rig.plant.tick == 2
    assert rig.plant.gamma == pytest.approx([HOVER] * 4, abs=1e-15)


def test_a_tick_whose_command_does_not_come_is_offered_again(rig):
    rig.plant.start()
    rig.spin_until(lambda: len(rig.truth) == 1)
    # No command: after tick_timeout_s the same tick goes out again, unchanged.
    rig.spin_until(lambda: len(rig.truth) == 2, timeout_s=30.0)
    assert stamp_ns(rig.truth[1]) == stamp_ns(rig.truth[0]) == 0
    assert rig.truth[1].pose == rig.truth[0].pose
    assert rig.plant.counts["ticks_offered_again"] >= 1 and rig.plant.tick == 0
    rig.command([HOVER_SPEED] * 4)
    assert rig.plant.tick == 1


def test_the_start_service_starts_the_plant_for_a_default_client(rig):
    client = rig.node.create_client(Trigger, "plant/start")
    rig.spin_until(client.service_is_ready)
    future = client.call_async(Trigger.Request())
    rig.spin_until(future.done)
    assert future.result().success and rig.plant.started
    rig.spin_until(lambda: len(rig.truth) == 1)
    again = client.call_async(Trigger.Request())
    rig.spin_until(again.done)
    assert not again.result().success and again.result().message == "already started"


# --- run-time parameter changes ------------------------------------------------------------

BAD_PARAMETERS = {
    "gps sigma_m negative": (GpsNode, "sigma_m", [-0.5, 0.5, 0.5], "sigma_m[0]"),
    "gps sigma_m too short": (GpsNode, "sigma_m", [0.5, 0.5], "sigma_m"),
    # FluidPressure reads a variance of 0 as unknown: a barometer has noise.
    "baro sigma_pa 0": (BaroNode, "sigma_pa", 0.0, "sigma_pa"),
    "plant realtime_factor 0": (PlantNode, "realtime_factor", 0.0, "realtime_factor"),
    "plant model unknown": (PlantNode, "model", "quadratic", "model"),
    "plant mass negative": (PlantNode, "vehicle.mass_kg", -0.3, "vehicle.mass_kg"),
    "controller q_diag length 11": (ControllerNode, "q_diag", [1.0] * 11, "q_diag"),
    "controller feedback unknown": (ControllerNode, "feedback", "telepathy", "feedback"),
}


@pytest.mark.parametrize("case", list(BAD_PARAMETERS))
def test_a_run_time_parameter_out_of_range_is_rejected_with_its_reason(context, case):
    cls, key, value, named = BAD_PARAMETERS[case]
    node = cls(context=context)
    try:
        before = node.get_parameter(key).value
        config = node.config
        result = node.set_parameters([Parameter(key, value=value)])[0]
        assert result.successful is False
        assert named in result.reason and "\n" not in result.reason
        print(f"{case}: {result.reason}")
        assert node.get_parameter(key).value == before
        assert node.values[key] == before
        assert node.config is config
    finally:
        node.destroy_node()


def test_a_valid_run_time_parameter_is_applied(context):
    node = GpsNode(context=context)
    try:
        result = node.set_parameters([Parameter("sigma_m", value=[1.0, 2.0, 3.0])])[0]
        assert result.successful, result.reason
        assert list(node.get_parameter("sigma_m").value) == [1.0, 2.0, 3.0]
        assert node.config.params.sigma_m == (1.0, 2.0, 3.0)
    finally:
        node.destroy_node()


# --- bad parameter files and bad command lines ---------------------------------------------

NODE_CODE = ("import sys; from quad_ros.nodes.{module} import {name}; "
             "sys.exit({function}())")

#: case -> (node module, entry, parameter file text, what the one line must name)
BAD_FILES = {
    "negative mass": ("plant", "main", "/**:\n  ros__parameters:\n    vehicle:\n"
                      "      mass_kg: -1.0\n", "vehicle.mass_kg"),
    "unknown model": ("plant", "main", "/**/plant:\n  ros__parameters:\n"
                      "    model: quadratic\n", "model"),
    "short initial state": ("plant", "main", "/**:\n  ros__parameters:\n"
                            "    initial_state: [1.0, 2.0]\n", "initial_state"),
    "nan realtime factor": ("plant", "main", "/**/plant:\n  ros__parameters:\n"
                            "    realtime_factor: .nan\n", "realtime_factor"),
    "text for a number": ("plant", "main", "/**:\n  ros__parameters:\n"
                          "    physics_rate_hz: fast\n", "physics_rate_hz"),
    "negative gps sigma": ("sensor", "mains.gps", "/**/gps:\n  ros__parameters:\n"
                           "    sigma_m: [0.5, -0.5, 0.5]\n", "sigma_m"),
    "q_diag of 11": ("controller", "main", "/**/controller:\n  ros__parameters:\n"
                     "    q_diag: [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\n",
                     "q_diag"),
    "missing value": ("plant", "main", "/**:\n  ros__parameters:\n    vehicle:\n"
                      "      mass_kg:\n", "mass_kg"),
    "not YAML": ("plant", "main", "/**:\n  ros__parameters:\n    vehicle: [\n", "not valid YAML"),
}

#: case -> (quad-ros arguments, what the one line must name); run as a user would.
BAD_COMMAND_LINES = {
    "unknown scenario": (["run", "no_such_scenario"], "unknown scenario 'no_such_scenario'"),
}
#: The same, run in this process (cheaper).
BAD_OPTIONS = {
    "negative duration": (["run", "hover", "--duration", "-1"], "--duration"),
    "negative seed": (["run", "hover", "--seed", "-3"], "run_seed"),
    "unknown profile": (["run", "hover", "--profile", "no_such_profile"], "no_such_profile"),
    "unknown scenario": (["run", "no_such_scenario"], "unknown scenario 'no_such_scenario'"),
}


@pytest.fixture(scope="module")
def refused(tmp_path_factory):
    """Every bad start at once (each is its own process): case -> (exit code, stdout, stderr)."""
    folder = tmp_path_factory.mktemp("bad_files")
    children = {}
    for case, (module, function, text, _) in BAD_FILES.items():
        path = folder / f"{case.replace(' ', '_')}.yaml"
        path.write_text(text)
        children[case] = subprocess.Popen(
            [sys.executable, "-c", NODE_CODE.format(module=module, function=function,
                                                    name=function.split(".")[0]),
             "--ros-args", "--params-file", str(path)],
            cwd=ROOT, env=subprocess_env(), stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    for case, (args, _) in BAD_COMMAND_LINES.items():
        out = folder / f"out_{case.replace(' ', '_')}"
        children[case] = subprocess.Popen(
            [sys.executable, "-m", "quad_ros.cli", *args, "--out", str(out), "--quiet",
             "--no-plots"],
            cwd=ROOT, env=subprocess_env(), stdin=subprocess.DEVNULL,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    results = {}
    for case, child in children.items():
        try:
            stdout, stderr = child.communicate(timeout=90)
        except subprocess.TimeoutExpired:
            child.kill()
            stdout, stderr = child.communicate()
        results[case] = (child.returncode, stdout, stderr)
    return results


def one_line_error(result, prefix: str, named: str) -> None:
    code, stdout, stderr = result
    assert "Traceback" not in stderr, stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith(prefix) and named in lines[0], lines[0]
    assert code != 0


@pytest.mark.parametrize("case", list(BAD_FILES))
def test_a_node_started_with_a_bad_parameter_file_says_why_in_one_line(refused, case):
    module, function, _, named = BAD_FILES[case]
    role = function.split(".")[-1] if module == "sensor" else module
    one_line_error(refused[case], f"{role}: error: ", named)
    assert refused[case][0] == 2
    assert refused[case][1] == ""


@pytest.mark.parametrize("case", list(BAD_COMMAND_LINES))
def test_quad_ros_run_with_bad_input_says_why_in_one_line(refused, case):
    _, named = BAD_COMMAND_LINES[case]
    one_line_error(refused[case], "quad-ros: error: ", named)
    assert refused[case][0] == 2


@pytest.mark.parametrize("case", list(BAD_OPTIONS))
def test_quad_ros_run_with_a_bad_option_says_why_in_one_line(tmp_path, capfd, case):
    args, named = BAD_OPTIONS[case]
    code = cli.main([*args, "--out", str(tmp_path / "out"), "--quiet", "--no-plots"])
    captured = capfd.readouterr()
    one_line_error((code, captured.out, captured.err), "quad-ros: error: ", named)
    assert code == 2
    assert not (tmp_path / "out" / "bag").exists()


# --- readiness -------------------------------------------------------------------------------


def test_a_node_says_its_publishers_are_matched_only_once_its_readers_are_there(tmp_path):
    # mission_noisy: the sensors read the plant's ground truth. Nobody reads
    # it yet, nor commands the plant: it names what it waits for, and says on
    # /diagnostics that it is not matched; once they come, it says it is.
    params = write_parameter_file(plan_run("mission_noisy"), tmp_path / "p.yaml")
    context = rclpy.Context()
    rclpy.init(args=["matched", "--ros-args", "--params-file", str(params)], context=context)
    plant = PlantNode(context=context)
    reports = []
    probe = Node("diagnostics_probe", context=context)
    probe.create_subscription(DiagnosticArray, "/diagnostics", reports.append, 100)
    executor = SingleThreadedExecutor(context=context)
    for node in (plant, probe):
        executor.add_node(node)
    try:
        missing = plant.unmatched()
        readers = sum("odom" in spec.inputs for spec in sensors.specs())
        assert f"/quad/ground_truth/odom (0 of {readers})" in missing
        assert "/quad/rotor_cmd (no publisher)" in missing
        for _ in range(20):
            executor.spin_once(timeout_sec=0.01)
        assert not plant.publishers_matched
        reader = Node("readers", namespace="quad", context=context)
        executor.add_node(reader)
        for publisher in plant._bus_publishers:
            for _ in range(plant.expected_readers(publisher)):
                reader.create_subscription(publisher.codec.msg_class(), publisher.topic_name,
                                           lambda _message: None, QOS)
        reader.create_publisher(JointState, "rotor_cmd", 10)
        deadline = time.perf_counter() + 30.0
        while not any(item.key == registry.MATCHED_KEY and item.value == "yes"
                      for report in reports for status in report.status
                      if status.name == "/quad/plant" for item in status.values):
            assert time.perf_counter() < deadline, plant.unmatched()
            executor.spin_once(timeout_sec=0.01)
        assert plant.publishers_matched and plant.unmatched() == []
    finally:
        executor.shutdown(timeout_sec=0)
        rclpy.try_shutdown(context=context)
