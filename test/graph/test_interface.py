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

"""The graph as the ROS tools and users' own nodes meet it, with rclpy (docs/interface.md:
"Nodes and topics", "QoS", "Time and lockstep").

Each check here does what a tool does with its default settings: a subscriber
that picks its QoS the way Jazzy's ``ros2 topic echo`` does, a publisher with
``ros2 topic pub``'s QoS, the graph queries of ``ros2 node info``, and a
user's node in place of a built-in one.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState, NavSatFix

from quad_ros.run.plan import plan_run, write_parameter_file
from quad_ros.ros import registry
from quad_ros.bag.reader import bag_info
from quad_ros.ros.bus import LocalBus

from helpers import NS, ROOT, clock_ns, subprocess_env
#: Endpoints every rclpy node has besides its own.
STANDARD_PUBLICATIONS = {"/parameter_events", "/rosout", "/diagnostics"}


def echo_qos(publishers) -> QoSProfile:
    """The QoS Jazzy's ``ros2 topic echo`` asks for: ``sensor_data``, raised to
    reliable and to transient local when every publisher offers them."""
    qos = QoSProfile(depth=qos_profile_sensor_data.depth,
                     reliability=qos_profile_sensor_data.reliability,
                     durability=qos_profile_sensor_data.durability)
    offered = [p.qos_profile for p in publishers]
    if offered and all(q.reliability == ReliabilityPolicy.RELIABLE for q in offered):
        qos.reliability = ReliabilityPolicy.RELIABLE
    if offered and all(q.durability == DurabilityPolicy.TRANSIENT_LOCAL for q in offered):
        qos.durability = DurabilityPolicy.TRANSIENT_LOCAL
    return qos


class Tool:
    """An outside process's view of the graph: its own context and node."""

    def __init__(self, name: str = "tool", context=None) -> None:
        self.owned = context is None
        if self.owned:
            context = rclpy.Context()
            rclpy.init(context=context)
        self.context = context
        self.node = Node(name, context=self.context)
        # The plain executor, as the ros2 commands spin: it takes up clients made
        # after the node was added (the parameter clients below).
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin_until(self, condition, timeout_s: float = 60.0, what: str = "") -> None:
        deadline = time.perf_counter() + timeout_s
        while not condition():
            assert time.perf_counter() < deadline, f"timed out waiting for {what}"
            self.executor.spin_once(timeout_sec=0.02)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=0)
        self.node.destroy_node()
        if self.owned:
            rclpy.try_shutdown(context=self.context)


@pytest.fixture
def tool():
    t = Tool()
    yield t
    t.close()


def start_run(out: Path, *options: str) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "quad_ros.cli", "run", "mission_noisy", "--out", str(out),
         "--quiet", "--no-plots", *options],
        cwd=ROOT, env=subprocess_env(), stdin=subprocess.DEVNULL,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def finish(child: subprocess.Popen) -> tuple[int, str, str]:
    try:
        stdout, stderr = child.communicate(timeout=120)
    finally:
        if child.poll() is None:
            child.kill()
    return child.returncode, stdout, stderr


def sim_time_follower(tool: Tool) -> list[float]:
    latest = [-1.0]

    def on_clock(msg: Clock) -> None:
        latest[0] = clock_ns(msg) * 1e-9

    # As rclpy's time source listens: best effort, depth 1.
    tool.node.create_subscription(Clock, "/clock", on_clock, QoSProfile(
        depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    return latest


# --- ros2 node info: the wiring in one process ------------------------------------------


def test_in_one_process_every_node_shows_the_wiring_of_its_registry_entry(tool, tmp_path):
    """``ros2 node info`` of each node of an in-process graph (local bus) lists the
    publishers and subscriptions its registry entry has."""
    plan = plan_run("mission_noisy")
    params = write_parameter_file(plan, tmp_path / "params.yaml")
    context = rclpy.Context()
    rclpy.init(args=["t", "--ros-args", "--params-file", str(params)], context=context)
    bus = LocalBus()
    nodes = []
    try:
        for role in plan.roles:
            make = registry.NODES[role].node_factory()
            nodes.append(make(context=context, namespace=NS, bus=bus))
        for node, role in zip(nodes, plan.roles):
            values = plan.values(role)
            entry = registry.NODES[role]
            pubs = {e.resolve(NS) for e in entry.publications(values)}
            subs = {e.resolve(NS) for e in entry.subscriptions(values)}

            def seen(name=role, pubs=pubs, subs=subs):
                try:
                    got_pubs = {n for n, _ in tool.node.get_publisher_names_and_types_by_node(
                        name, NS)}
                    got_subs = {n for n, _ in tool.node.get_subscriber_names_and_types_by_node(
                        name, NS)}
                except Exception:  # noqa: BLE001 - not discovered yet
                    return False
                return got_pubs == pubs | STANDARD_PUBLICATIONS and got_subs == subs

            tool.spin_until(seen, what=f"the wiring of {role}")
    finally:
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown(context=context)


# --- ros2 topic echo, ros2 topic pub: real time, one process -----------------------------


def test_a_late_echo_gets_fresh_messages_and_a_default_publisher_commands_the_plant(
        tool, tmp_path):
    child = start_run(tmp_path / "out", "--realtime", "--duration", "8")
    try:
        now = sim_time_follower(tool)
        tool.spin_until(lambda: now[0] >= 2.0, what="the run to reach 2 s")
        # ros2 topic echo: QoS from what the publishers offer; streams are volatile.
        publishers = tool.node.get_publishers_info_by_topic(f"{NS}/gps/fix")
        assert publishers and all(p.qos_profile.durability == DurabilityPolicy.VOLATILE
                                  for p in publishers)
        joined = now[0]
        fixes: list[NavSatFix] = []
        tool.node.create_subscription(NavSatFix, f"{NS}/gps/fix", fixes.append,
                                      echo_qos(publishers))
        tool.spin_until(lambda: len(fixes) >= 3, what="three fixes")
        first = fixes[0].header.stamp.sec + fixes[0].header.stamp.nanosec * 1e-9
        assert first >= joined - 0.1, (first, joined)  # no history replayed
        # ros2 topic pub: default QoS (reliable, volatile, depth 10); in real time the
        # plant takes the latest valid command whatever its stamp, and refuses NaN.
        pub = tool.node.create_publisher(JointState, f"{NS}/rotor_cmd", 10)
        tool.spin_until(lambda: pub.get_subscription_count() >= 2, what="the command readers")
        for speeds in ([0.9] * 4, [math.nan, 0.9, 0.9, 0.9]):
            pub.publish(JointState(name=["rotor_1", "rotor_2", "rotor_3", "rotor_4"],
                                   velocity=speeds))
        code, _, stderr = finish(child)
    finally:
        if child.poll() is None:
            child.kill()
    assert code == 0, stderr[-2000:]
    assert "rotor_cmd rotor_1 speed is nan" in stderr
    figures = json.loads((tmp_path / "out" / "metrics.json").read_text())
    plant = figures["node_counts"][f"{NS}/plant"]
    assert plant["commands_invalid"] == 1
    # Every tick's command of the controller, and the valid outside one.
    assert plant["commands_accepted"] >= 2


# --- lockstep: a second commander, a user's own node --------------------------------------


def test_a_second_command_publisher_in_lockstep_is_dropped_and_counted(tool, tmp_path):
    plan = plan_run("mission_noisy", duration_s=20.0)
    child = start_run(tmp_path / "out", "--duration", str(plan.duration_s))
    try:
        now = sim_time_follower(tool)
        tool.spin_until(lambda: now[0] >= 0.5, what="the run to start")
        pub = tool.node.create_publisher(JointState, f"{NS}/rotor_cmd", 10)
        tool.spin_until(lambda: pub.get_subscription_count() >= 2, what="the command readers")
        sent = 0
        while child.poll() is None and sent < 20:
            stamp = now[0]
            msg = JointState(name=["rotor_1", "rotor_2", "rotor_3", "rotor_4"], velocity=[0.0] * 4)
            msg.header.stamp.sec, nanosec = int(stamp), round((stamp % 1) * 1e9)
            msg.header.stamp.nanosec = min(nanosec, 999_999_999)
            pub.publish(msg)
            sent += 1
            tool.spin_until(lambda: now[0] > stamp or child.poll() is not None, what="a tick")
        code, _, stderr = finish(child)
    finally:
        if child.poll() is None:
            child.kill()
    assert code == 0, stderr[-2000:]
    figures = json.loads((tmp_path / "out" / "metrics.json").read_text())
    plant = figures["node_counts"][f"{NS}/plant"]
    dropped = plant["commands_stale"] + plant["commands_duplicate"]
    # One command stepped each tick but the last (whose command moves nothing), no tick
    # twice: the second commander's (or, where it came first, the controller's) went
    # to the drop count.
    assert plant["commands_accepted"] == plan.ticks - 1
    assert figures["sim_time_s"] == pytest.approx(plan.duration_s)
    assert sent == 20 and dropped >= sent // 2, plant
    assert figures["rejected_commands"] == dropped
    # Rotors off for a tick would have shown: the mission flew as usual.
    assert figures["tracking_rmse_m"] < 0.1


def test_the_example_pd_controller_flies_the_mission_in_place_of_the_built_in_one(tmp_path):
    """``--without controller`` and the shipped plain-rclpy PD node in its place."""
    plan = plan_run("mission_noisy", duration_s=40.0)
    child = start_run(tmp_path / "out", "--without", "controller", "--duration",
                      str(plan.duration_s))
    example = subprocess.Popen(
        [sys.executable, str(ROOT / "examples" / "pd_controller.py"), "--ros-args",
         "-r", "__ns:=/quad", "-p", "use_sim_time:=true"],
        cwd=ROOT, env=subprocess_env(), stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        code, _, stderr = finish(child)
    finally:
        example.terminate()
        example.wait(timeout=30)
    assert code == 0, stderr[-2000:]
    figures = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert figures["without"] == ["controller"]
    assert figures["ended"] is None
    assert figures["tracking_rmse_m"] < 0.15 and figures["tracking_max_error_m"] < 0.4
    info = bag_info(tmp_path / "out" / "bag")
    assert info["topics"][f"{NS}/rotor_cmd"][1] >= plan.ticks  # one command per tick


# --- ros2 param set: every writable parameter during a lockstep run -----------------------


def nudged(value):
    """A valid neighbour of a parameter value: numbers 1 % up, the rest unchanged."""
    if isinstance(value, float):
        return value * 1.01 if value else value
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, float) for v in value):
        return [v * 1.01 for v in value]
    return value


def test_every_writable_parameter_set_while_flying_and_the_rates_refused(tool, tmp_path):
    """``ros2 param set`` on every node during a lockstep run: each writable parameter
    takes a new value and the run completes; a rate is read-only and refused."""
    from rclpy.parameter import Parameter, parameter_value_to_python
    from rclpy.parameter_client import AsyncParameterClient

    child = start_run(tmp_path / "out", "--duration", "300")
    results: dict[str, list] = {}
    try:
        now = sim_time_follower(tool)
        tool.spin_until(lambda: now[0] >= 0.5, what="the run to start")
        # A node and executor of their own for the parameter clients, as `ros2 param`
        # makes: the /clock above, hundreds of messages a second, would keep the
        # tool's executor busy. (One context: a second participant in this process
        # got no service answers here.)
        asker = Tool("param_tool", tool.context)

        asking = [""]

        def done(future):
            asker.spin_until(future.done, what=f"an answer of {asking[0]}")
            return future.result()

        for role in registry.VEHICLE_ROLES:
            asking[0] = role
            client = AsyncParameterClient(asker.node, f"{NS}/{role}")
            asker.spin_until(client.services_are_ready, what=f"{role}'s parameter services")

            asking[0] = f"{role} (list)"
            names = list(done(client.list_parameters()).result.names)
            asking[0] = f"{role} (describe, get, set)"
            descriptors = done(client.describe_parameters(names)).descriptors
            values = done(client.get_parameters(names)).values
            writable = [Parameter(d.name, value=nudged(parameter_value_to_python(v)))
                        for d, v in zip(descriptors, values)
                        if not d.read_only and d.name != "use_sim_time"]
            results[role] = [r.successful for r in done(client.set_parameters(writable)).results]
            assert all(results[role]), (role, [p.name for p, ok in
                                               zip(writable, results[role]) if not ok])
            if role == "gps":
                refused = done(client.set_parameters([Parameter("gps_rate_hz", value=5.0)]))
                assert not refused.results[0].successful
                assert "read-only" in refused.results[0].reason.lower()
        asker.close()
        code, _, stderr = finish(child)
    finally:
        if child.poll() is None:
            child.kill()
    assert code == 0, stderr[-2000:]
    figures = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert figures["ended"] is None and figures["sim_time_s"] == pytest.approx(300.0)
    assert sum(len(r) for r in results.values()) > 50  # most parameters are tunable
