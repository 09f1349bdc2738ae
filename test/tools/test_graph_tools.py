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

"""Tests of the topic tools and the recorder node: list, echo, record, YAML text, Ctrl-C."""

from __future__ import annotations

import io
import signal
import subprocess
import sys
import threading
import time
from types import SimpleNamespace

import pytest
import rclpy
import yaml
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped, Vector3Stamped
from nav_msgs.msg import Path as PathMsg
from rclpy.duration import Duration
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu, NavSatFix
from std_msgs.msg import Empty, Float64MultiArray, String, UInt32

from quad_ros.bag.reader import read_bag
from quad_ros.ros.qos import compatible_qos, echo_qos
from quad_ros.tools.topics import echo, list_topics, record, wait_until_settled
from quad_ros.ros.message_types import import_message_type, message_to_yaml
from quad_ros.ros.executor import make_executor, spin_until
from quad_ros.nodes.recorder import Recorder

from helpers import INTERFACE_TOPICS, subprocess_env, wait_for

LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: A deep, reliable stream without history for late subscribers, and one with it.
VOLATILE_STREAM = QoSProfile(depth=1000, durability=DurabilityPolicy.VOLATILE)
HISTORY_STREAM = QoSProfile(depth=1000, durability=DurabilityPolicy.TRANSIENT_LOCAL)


@pytest.fixture
def node(context):
    """A publishing node; its topics carry the test's name, so tests do not mix."""
    pub = Node("publisher", context=context)
    yield pub
    pub.destroy_node()


class Repeater:
    """Publish ``make(i)`` every ``period_s`` from a thread (publishing needs no spin).

    ``count`` is the number of messages whose ``publish`` has returned.
    """

    def __init__(self, publisher, make, period_s: float = 0.01) -> None:
        self.count = 0
        self._stop = threading.Event()
        self._published = threading.Condition()

        def run() -> None:
            while not self._stop.is_set():
                publisher.publish(make(self.count))
                with self._published:
                    self.count += 1
                    self._published.notify_all()
                time.sleep(period_s)

        self._thread = threading.Thread(target=run, daemon=True)
        self._thread.start()

    def wait_for_count(self, n: int, timeout_s: float = 20.0) -> None:
        """Return once ``n`` messages are published."""
        with self._published:
            assert self._published.wait_for(lambda: self.count >= n, timeout_s), \
                f"published {self.count} of {n} messages in {timeout_s} s"

    def stop(self) -> None:
        self._stop.set()
        self._thread.join()


def wait_for_matches(publisher, minimum: int = 1, timeout_s: float = 20.0) -> None:
    """Return once ``publisher`` is matched with ``minimum`` subscriptions."""
    wait_for(lambda: publisher.get_subscription_count() >= minimum,
             f"{minimum} subscriptions matched on {publisher.topic_name}", timeout_s)


def test_import_message_type():
    assert import_message_type("sensor_msgs/msg/Imu") is Imu
    assert import_message_type("nav_msgs/Path") is PathMsg
    for bad in ("sensor_msgs/msg/NoSuch", "no_such_msgs/msg/Imu", "Imu", "a/srv/B"):
        with pytest.raises(ImportError):
            import_message_type(bad)


def test_message_to_yaml_writes_what_ros2_topic_echo_prints():
    wind = Vector3Stamped()
    wind.header.stamp = Time(sec=12, nanosec=500)
    wind.header.frame_id = "map"
    wind.vector.x = 1.25
    wind.vector.z = -0.5
    assert message_to_yaml(wind) == (
        "header:\n  stamp:\n    sec: 12\n    nanosec: 500\n  frame_id: map\n"
        "vector:\n  x: 1.25\n  y: 0.0\n  z: -0.5\n")
    cmd = Float64MultiArray(data=[0.735, 0.0, 1.5, 0.7])
    assert message_to_yaml(cmd) == (
        "layout:\n  dim: []\n  data_offset: 0\ndata: [0.735, 0.0, 1.5, 0.7]\n")
    assert message_to_yaml(Empty()) == "{}\n"
    assert message_to_yaml(String(data="")) == "data: ''\n"
    assert message_to_yaml(String(data="yes")) == "data: 'yes'\n"


def test_message_to_yaml_is_yaml_with_the_field_values():
    path = PathMsg()
    path.header.frame_id = "map"
    for z in (2.5, 5.0):
        pose = PoseStamped()
        pose.pose.position.z = z
        path.poses.append(pose)
    text = message_to_yaml(path)
    assert "poses:\n- header:\n    stamp:\n" in text
    loaded = yaml.safe_load(text)
    assert [p["pose"]["position"]["z"] for p in loaded["poses"]] == [2.5, 5.0]
    assert loaded["poses"][1]["pose"]["orientation"]["w"] == 1.0
    fix = NavSatFix()
    fix.status.status = -1
    fix.latitude = 47.3977
    fix.position_covariance[8] = 0.25
    loaded = yaml.safe_load(message_to_yaml(fix))
    assert loaded["status"] == {"status": -1, "service": 0}
    assert loaded["latitude"] == 47.3977
    assert loaded["position_covariance"] == [0.0] * 8 + [0.25]


def endpoint(reliability, durability):
    return SimpleNamespace(qos_profile=QoSProfile(depth=10, reliability=reliability,
                                                  durability=durability))


def test_compatible_qos_follows_the_publishers():
    reliable, best_effort = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
    volatile, latched = DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL
    qos = compatible_qos([endpoint(reliable, latched)])
    assert (qos.reliability, qos.durability) == (reliable, latched)
    qos = compatible_qos([endpoint(reliable, latched), endpoint(reliable, volatile)])
    assert (qos.reliability, qos.durability) == (reliable, volatile)
    qos = compatible_qos([endpoint(best_effort, volatile), endpoint(reliable, volatile)])
    assert qos.reliability == best_effort
    qos = compatible_qos([], depth=7)
    assert (qos.reliability, qos.durability, qos.depth) == (reliable, volatile, 7)


def test_echo_qos_is_what_ros2_topic_echo_chooses():
    reliable, best_effort = ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT
    volatile, latched = DurabilityPolicy.VOLATILE, DurabilityPolicy.TRANSIENT_LOCAL
    preset = (qos_profile_sensor_data.reliability, qos_profile_sensor_data.durability,
              qos_profile_sensor_data.depth)
    assert preset == (best_effort, volatile, 5)
    warnings = []
    cases = [
        ([], (best_effort, volatile)),
        ([endpoint(reliable, volatile)], (reliable, volatile)),
        ([endpoint(reliable, latched)], (reliable, latched)),
        ([endpoint(best_effort, latched)], (best_effort, latched)),
        ([endpoint(reliable, latched), endpoint(reliable, volatile)], (reliable, volatile)),
        ([endpoint(best_effort, volatile), endpoint(reliable, latched)],
         (best_effort, volatile)),
    ]
    for publishers, expected in cases:
        qos = echo_qos(publishers, warnings.append)
        assert (qos.reliability, qos.durability) == expected, publishers
        assert (qos.history, qos.depth) == (HistoryPolicy.KEEP_LAST, 5)
    # Only the mixed cases are reported: durability once, then both policies.
    assert len(warnings) == 3
    assert "durability" in warnings[0] and "VOLATILE" in warnings[0]
    assert (qos_profile_sensor_data.reliability, qos_profile_sensor_data.durability,
            qos_profile_sensor_data.depth) == preset


class Looks:
    """A ``look`` for wait_until_settled that answers from a list, then its last item."""

    def __init__(self, answers) -> None:
        self.answers = list(answers)
        self.calls = 0

    def __call__(self):
        self.calls += 1
        return self.answers[min(self.calls, len(self.answers)) - 1]


def test_wait_until_settled_returns_once_the_answer_stops_changing():
    look = Looks([frozenset(), {"a"}, {"a"}, {"a", "b"}, {"a", "b", "c"}])
    started = time.monotonic()
    assert wait_until_settled(look, bool, max_wait_s=60, settle_s=0.2) == {"a", "b", "c"}
    elapsed = time.monotonic() - started
    assert 0.2 <= elapsed < 30
    assert look.calls >= 5


def test_wait_until_settled_waits_the_maximum_while_nothing_is_found():
    look = Looks([frozenset()])
    started = time.monotonic()
    assert wait_until_settled(look, bool, max_wait_s=0.5, settle_s=0.1) == frozenset()
    assert time.monotonic() - started >= 0.5
    # A graph that keeps changing is cut off at the maximum too.
    ticks = iter(range(10**9))
    started = time.monotonic()
    assert wait_until_settled(lambda: next(ticks), lambda _: True, max_wait_s=0.5,
                              settle_s=0.2) > 0
    assert time.monotonic() - started >= 0.5


def test_list_topics_finds_a_published_topic_with_its_type(node, context):
    node.create_publisher(Imu, "/list_test/imu/data", 10)
    node.create_publisher(Clock, "/list_test/clock", 10)
    # Its own topics alone are no sign that discovery has begun: the full wait.
    started = time.monotonic()
    topics = dict(list_topics(node, wait_s=0.3))
    assert time.monotonic() - started >= 0.3
    assert topics["/list_test/imu/data"] == ["sensor_msgs/msg/Imu"]
    assert topics["/list_test/clock"] == ["rosgraph_msgs/msg/Clock"]
    # Another node of the same context is known at once: done after the settle time.
    lister = Node("lister", context=context)
    try:
        started = time.monotonic()
        topics = dict(list_topics(lister, wait_s=60, settle_s=0.2))
        assert time.monotonic() - started < 30
    finally:
        lister.destroy_node()
    assert topics["/list_test/imu/data"] == ["sensor_msgs/msg/Imu"]


def test_list_topics_waits_for_another_participant_then_settles():
    """A context of its own is a participant of its own: discovery starts from nothing."""
    contexts = [rclpy.Context(), rclpy.Context()]
    for ctx in contexts:
        rclpy.init(context=ctx)
    try:
        talker = Node("talker", context=contexts[0])
        talker.create_publisher(NavSatFix, "/settle_test/gps/fix", 10)
        lister = Node("lister", context=contexts[1], start_parameter_services=False,
                      enable_rosout=False)
        started = time.monotonic()
        topics = dict(list_topics(lister, wait_s=60))
        elapsed = time.monotonic() - started
    finally:
        for ctx in contexts:
            rclpy.try_shutdown(context=ctx)
    assert topics["/settle_test/gps/fix"] == ["sensor_msgs/msg/NavSatFix"]
    assert elapsed < 30  # settled long before the bound


def test_echo_once_prints_one_message_from_another_thread(node, context):
    publisher = node.create_publisher(Imu, "/echo_test/imu/data", 10)

    def make(i: int) -> Imu:
        msg = Imu()
        msg.header.frame_id = "base_link"
        msg.angular_velocity.z = 0.5
        msg.orientation_covariance[0] = -1.0
        return msg

    repeater = Repeater(publisher, make)
    out = io.StringIO()
    try:
        assert echo("/echo_test/imu/data", once=True, timeout_s=10, out=out,
                    context=context) == 1
    finally:
        repeater.stop()
    text = out.getvalue()
    assert text.endswith("\n---\n")
    assert text.count("---") == 1
    loaded = yaml.safe_load(text.removesuffix("---\n"))
    assert loaded["header"]["frame_id"] == "base_link"
    assert loaded["angular_velocity"]["z"] == 0.5
    assert loaded["orientation_covariance"][0] == -1.0


def test_echo_gets_a_latched_path_published_before_it_started(node, context):
    publisher = node.create_publisher(PathMsg, "/echo_test/path", LATCHED)
    path = PathMsg()
    path.header.frame_id = "map"
    path.poses.append(PoseStamped())
    publisher.publish(path)
    out = io.StringIO()
    assert echo("/echo_test/path", once=True, timeout_s=10, out=out, context=context) == 1
    assert yaml.safe_load(out.getvalue().removesuffix("---\n"))["header"]["frame_id"] == "map"


def test_echo_counts_messages_until_the_timeout(node, context):
    publisher = node.create_publisher(UInt32, "/echo_test/count", 10)
    repeater = Repeater(publisher, lambda i: UInt32(data=i), period_s=0.02)
    out = io.StringIO()
    started = time.monotonic()
    try:
        printed = echo("/echo_test/count", timeout_s=2.0, out=out, context=context)
    finally:
        repeater.stop()
    assert 2.0 <= time.monotonic() - started < 10
    assert printed >= 5
    assert out.getvalue().count("---\n") == printed
    values = [int(line.split()[1]) for line in out.getvalue().splitlines() if "data" in line]
    # In order and each once; keep-last-5 (as ros2 topic echo) may skip some under load.
    assert len(values) == printed
    assert values == sorted(set(values))


def stamped_imu(i: int) -> Imu:
    msg = Imu()
    msg.header.stamp = Time(sec=0, nanosec=i * 1000)
    msg.angular_velocity.x = float(i)
    return msg


def header_stamp_ns(text: str) -> int:
    """The header stamp of the one message ``echo`` printed, in nanoseconds."""
    stamp = yaml.safe_load(text.removesuffix("---\n"))["header"]["stamp"]
    return stamp["sec"] * 10**9 + stamp["nanosec"]


def echo_one_after_joining(topic: str, context, now_ns) -> tuple[int, int]:
    """Echo one message of ``topic``; return its stamp and ``now_ns()`` as echo joined."""
    joined = []
    out = io.StringIO()
    assert echo(topic, once=True, timeout_s=30, out=out, context=context,
                on_joining=lambda: joined.append(now_ns())) == 1
    return header_stamp_ns(out.getvalue()), joined[0]


def test_echo_of_a_volatile_stream_prints_only_what_came_after_it_joined(node, context):
    # Message i is stamped i µs: "now" is the stamp of the next one to be published.
    publisher = node.create_publisher(Imu, "/fresh_test/imu/data", VOLATILE_STREAM)
    repeater = Repeater(publisher, stamped_imu, period_s=0.002)
    try:
        repeater.wait_for_count(50)  # a history that must not be replayed
        stamp, joined = echo_one_after_joining("/fresh_test/imu/data", context,
                                               lambda: repeater.count * 1000)
    finally:
        repeater.stop()
    assert joined >= 50 * 1000
    assert stamp >= joined


def test_echo_of_a_stream_with_history_prints_what_came_before_it_joined(node, context):
    """What the freshness check above tells apart: a replayed history is older."""
    publisher = node.create_publisher(Imu, "/fresh_test/history", HISTORY_STREAM)
    for i in range(50):
        publisher.publish(stamped_imu(i))
    stamp, joined = echo_one_after_joining("/fresh_test/history", context, lambda: 50 * 1000)
    assert stamp < joined


def test_echo_without_a_publisher_times_out(context):
    with pytest.raises(TimeoutError, match="no publisher on /echo_test/nothing"):
        echo("/echo_test/nothing", timeout_s=0.3, context=context)


def test_recorder_records_every_topic_of_a_publisher_in_the_same_process(node, context,
                                                                          tmp_path):
    path_pub = node.create_publisher(PathMsg, "/rec_test/path", LATCHED)
    imu_pub = node.create_publisher(Imu, "/rec_test/imu/data", 10)
    clock_pub = node.create_publisher(Clock, "/clock", 10)
    planned = PathMsg()
    planned.header.frame_id = "map"
    path_pub.publish(planned)  # before the recorder exists: only transient local gets it
    recorder = Recorder(tmp_path / "bag", context=context, discovery_period_s=0.05)
    executor = make_executor(context)
    executor.add_node(recorder)
    wanted = {"/rec_test/path", "/rec_test/imu/data", "/clock"}
    spin_until(executor, lambda: wanted <= set(recorder.recorded_topics),
               time.monotonic() + 10)
    assert wanted <= set(recorder.recorded_topics)
    wait_for_matches(path_pub)
    wait_for_matches(imu_pub)
    wait_for_matches(clock_pub, 2)  # the recorder's and its time source's
    spin_until(executor, lambda: recorder.received_counts["/rec_test/path"] == 1,
               time.monotonic() + 10)  # the latched path, published before
    n = 200
    streams = ("/rec_test/imu/data", "/clock")
    for i in range(1, n + 1):
        clock_pub.publish(Clock(clock=Time(sec=0, nanosec=i * 1000)))
        imu_pub.publish(stamped_imu(i))
        spin_until(executor, lambda: min(recorder.received_counts[t] for t in streams) >= i,
                   time.monotonic() + 5)
    recorder.close()
    recorder.close()
    executor.shutdown(timeout_sec=0)
    hashes = {t: node.get_publishers_info_by_topic(t)[0].topic_type_hash for t in wanted}
    recorder.destroy_node()

    counts = recorder.message_counts
    assert (counts["/rec_test/path"], counts["/rec_test/imu/data"], counts["/clock"]) == (1, n, n)
    imus = read_bag(tmp_path / "bag", ["/rec_test/imu/data"])
    assert [m.message.angular_velocity.x for m in imus] == [float(i) for i in range(1, n + 1)]
    assert [m.message.header.stamp.nanosec for m in imus] == [i * 1000 for i in range(1, n + 1)]
    # Stamps are receive times on the sim clock: at most the last /clock published.
    stamps = [m.timestamp_ns for m in read_bag(tmp_path / "bag")]
    assert max(stamps) <= n * 1000
    assert stamps[-1] >= (n - 1) * 1000
    info = yaml.safe_load((tmp_path / "bag" / "metadata.yaml").read_text())
    topics = {t["topic_metadata"]["name"]: t["topic_metadata"]
              for t in info["rosbag2_bagfile_information"]["topics_with_message_count"]}
    assert topics["/rec_test/path"]["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert topics["/rec_test/imu/data"]["offered_qos_profiles"][0]["durability"] == "volatile"
    for topic in wanted:
        assert topics[topic]["type_description_hash"] == str(hashes[topic])
    assert "/rosout" not in topics


def test_recorder_parameters_choose_the_output_and_the_topics(node, context, tmp_path):
    wanted = node.create_publisher(UInt32, "/param_test/wanted", 10)
    node.create_publisher(UInt32, "/param_test/other", 10)
    output = tmp_path / "chosen"
    recorder = Recorder(context=context, use_sim_time=False, parameter_overrides=[
        Parameter("output", Parameter.Type.STRING, str(output)),
        Parameter("topics", Parameter.Type.STRING_ARRAY, ["/param_test/wanted"])])
    executor = make_executor(context)
    executor.add_node(recorder)
    assert set(recorder.recorded_topics) == {"/param_test/wanted"}
    wait_for_matches(wanted)
    for i in range(20):
        wanted.publish(UInt32(data=i))
        spin_until(executor, lambda: recorder.received_counts["/param_test/wanted"] > i,
                   time.monotonic() + 5)
    recorder.close()
    executor.shutdown(timeout_sec=0)
    recorder.destroy_node()
    messages = read_bag(output)
    assert [m.message.data for m in messages] == list(range(20))
    assert {m.topic for m in messages} == {"/param_test/wanted"}
    wall = time.time_ns()
    assert all(abs(m.timestamp_ns - wall) < 60 * 10**9 for m in messages)


def test_record_runs_for_its_duration(node, context, tmp_path):
    publisher = node.create_publisher(UInt32, "/record_test/count", 10)
    repeater = Repeater(publisher, lambda i: UInt32(data=i), period_s=0.01)
    started = time.monotonic()
    try:
        counts = record(tmp_path / "bag", ["/record_test/count"], duration_s=1.0,
                        use_sim_time=False, context=context)
    finally:
        repeater.stop()
    assert 0.9 < time.monotonic() - started < 5
    assert counts["/record_test/count"] >= 20
    values = [m.message.data for m in read_bag(tmp_path / "bag")]
    assert len(values) == counts["/record_test/count"]
    assert values == list(range(values[0], values[0] + len(values)))


def test_quad_ros_echo_once_in_another_process(node):
    publisher = node.create_publisher(String, "/cli_test/chatter", 10)
    repeater = Repeater(publisher, lambda i: String(data=f"hello {i}"), period_s=0.02)
    code = "import sys; from quad_ros.cli import main; sys.exit(main(['echo', *sys.argv[1:]]))"
    try:
        done = subprocess.run(
            [sys.executable, "-c", code, "/cli_test/chatter", "--once", "--timeout", "20"],
            capture_output=True, text=True, env=subprocess_env(), timeout=30)
        missing = subprocess.run(
            [sys.executable, "-c", code, "/cli_test/nothing", "--timeout", "0.5"],
            capture_output=True, text=True, env=subprocess_env(), timeout=30)
    finally:
        repeater.stop()
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith("data: hello ")
    assert done.stdout.endswith("\n---\n")
    assert done.stdout.count("---") == 1
    assert missing.returncode == 1
    assert missing.stderr.strip().splitlines() == [
        "quad-ros echo: error: no publisher on /cli_test/nothing after 0.5 s"]


def test_recorder_executable_leaves_a_readable_bag_on_ctrl_c(node, context, tmp_path):
    topic = "/sigint_test/count"
    # Room for every message until it is acknowledged: none is lost to a fast publisher.
    publisher = node.create_publisher(UInt32, topic, QoSProfile(depth=1000))
    bag = tmp_path / "bag"
    child = subprocess.Popen(
        [sys.executable, "-m", "quad_ros.nodes.recorder", "--ros-args",
         "-p", f"output:={bag}", "-p", f"topics:=[{topic}]", "-p", "use_sim_time:=false"],
        env=subprocess_env(), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    executor = make_executor(context)
    executor.add_node(node)
    try:
        wait_for_matches(publisher)
        sent = 300
        for i in range(sent):
            publisher.publish(UInt32(data=i))
        assert publisher.wait_for_all_acked(Duration(seconds=10))
        # The recorder's events executor runs callbacks in the order their events
        # came: once it has answered a request sent after every message was
        # acknowledged, it has handed all of them to its bag.
        parameters = AsyncParameterClient(node, "recorder")
        assert parameters.wait_for_services(timeout_sec=20)
        answer = parameters.get_parameters(["output"])
        spin_until(executor, answer.done, time.monotonic() + 20)
        assert answer.done()
        assert answer.result().values[0].string_value == str(bag)
        # The next ones are still coming when the signal arrives.
        repeater = Repeater(publisher, lambda i: UInt32(data=sent + i), period_s=0.0005)
        repeater.wait_for_count(100)
        child.send_signal(signal.SIGINT)
        log, _ = child.communicate(timeout=20)
        repeater.stop()
    finally:
        child.kill()
        executor.shutdown(timeout_sec=0)
    assert child.returncode == 0, log
    values = [m.message.data for m in read_bag(bag)]
    assert values[:sent] == list(range(sent))
    assert values == list(range(len(values)))
    assert f"wrote {len(values)} messages on 1 topics" in log


# Against a running quad_ros graph ---------------------------------------------------

#: The types every run publishes (docs/interface.md); /quad/rotor_cmd is checked on its own.
RUN_TOPICS = {name: msgtype for name, msgtype in INTERFACE_TOPICS.items()
              if name != "/quad/rotor_cmd"}
#: Either type of the rotor commands (the topic is moving to JointState).
ROTOR_CMD_TYPES = ({"std_msgs/msg/Float64MultiArray"}, {"sensor_msgs/msg/JointState"})


def stop_run(child: subprocess.Popen) -> None:
    """Ctrl-C the run and wait for it; kill it if it does not stop."""
    if child.poll() is None:
        child.send_signal(signal.SIGINT)
        try:
            child.wait(timeout=20)
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()


@pytest.fixture(scope="class")
def quad_run(ros_domain, tmp_path_factory):
    """A real-time ``mission_noisy`` run in a process of its own, once its /clock flows.

    Nothing of this process's takes part in the graph while it waits (the
    probe's context is shut down again), so each test starts from the run alone.
    """
    folder = tmp_path_factory.mktemp("quad_run")
    with open(folder / "run.log", "w") as log:
        child = subprocess.Popen(
            [sys.executable, "-m", "quad_ros.cli", "run", "mission_noisy", "--realtime",
             "--duration", "60", "--quiet", "--no-plots", "--out", str(folder / "out")],
            env=subprocess_env(), stdin=subprocess.DEVNULL, stdout=log, stderr=subprocess.STDOUT)
    try:
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        try:
            probe = Node("probe", context=ctx)
            ticks = []
            probe.create_subscription(Clock, "/clock", ticks.append, 10)
            executor = make_executor(ctx)
            executor.add_node(probe)
            spin_until(executor, lambda: len(ticks) >= 10 or child.poll() is not None,
                       time.monotonic() + 60)
            executor.shutdown(timeout_sec=0)
            probe.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
        assert child.poll() is None, (folder / "run.log").read_text()
        assert len(ticks) >= 10, "the run published no /clock within 60 s"
        yield child
    finally:
        stop_run(child)


@pytest.mark.timeout(60)
class TestAgainstARun:
    """topics, echo and record against a quad_ros graph (one run serves them all)."""

    def test_list_topics_finds_every_topic_of_the_run(self, quad_run):
        ctx = rclpy.Context()
        rclpy.init(context=ctx)
        try:
            lister = Node("lister", context=ctx, start_parameter_services=False,
                          enable_rosout=False)
            started = time.monotonic()
            topics = dict(list_topics(lister, wait_s=40))
            elapsed = time.monotonic() - started
        finally:
            rclpy.try_shutdown(context=ctx)
        for name, msgtype in RUN_TOPICS.items():
            assert topics.get(name) == [msgtype], name
        assert set(topics.get("/quad/rotor_cmd", [])) in ROTOR_CMD_TYPES
        assert elapsed < 30  # settled, not the bound

    def test_quad_ros_topics_prints_every_topic_of_the_run(self, quad_run):
        done = subprocess.run([sys.executable, "-m", "quad_ros.cli", "topics", "--wait", "40"],
                              capture_output=True, text=True, env=subprocess_env(),
                              stdin=subprocess.DEVNULL, timeout=55)
        assert done.returncode == 0, done.stderr
        printed = dict(line.split(" ", 1) for line in done.stdout.splitlines())
        for name, msgtype in RUN_TOPICS.items():
            assert printed.get(name) == f"[{msgtype}]", name
        assert "/quad/rotor_cmd" in printed

    def test_echo_of_the_gps_prints_a_fix_taken_after_it_joined(self, quad_run, context):
        # The probe follows /clock, and listens to the fixes so that they flow (and
        # pile up in a history, if the stream keeps one) before echo comes late.
        probe = Node("probe", context=context)
        ticks, fixes = [], []
        probe.create_subscription(
            Clock, "/clock", lambda m: ticks.append(m.clock.sec * 10**9 + m.clock.nanosec), 10)
        probe.create_subscription(NavSatFix, "/quad/gps/fix", fixes.append, 10)
        executor = make_executor(context)
        executor.add_node(probe)
        stop = threading.Event()
        spinner = threading.Thread(target=spin_until, args=(executor, stop.is_set), daemon=True)
        try:
            spin_until(executor, lambda: len(fixes) >= 5, time.monotonic() + 30)
            assert len(fixes) >= 5 and ticks, "no fixes or no /clock from the run"
            spinner.start()
            stamp, joined = echo_one_after_joining("/quad/gps/fix", context, lambda: ticks[-1])
        finally:
            stop.set()
            if spinner.is_alive():
                spinner.join()
            executor.shutdown(timeout_sec=0)
            probe.destroy_node()
        # A fix is stamped with the tick it measured, published within that tick:
        # one taken after echo joined is stamped at the last /clock seen or later.
        # A replayed history (a transient-local stream) is older than that.
        assert stamp >= joined, f"fix of {stamp * 1e-9:.3f} s, joined at {joined * 1e-9:.3f} s"

    def test_echo_of_the_latched_path_gets_the_path(self, quad_run, context):
        out = io.StringIO()
        assert echo("/quad/path", once=True, timeout_s=30, out=out, context=context) == 1
        path = yaml.safe_load(out.getvalue().removesuffix("---\n"))
        assert path["header"]["frame_id"] == "map"
        assert len(path["poses"]) >= 2

    def test_record_of_a_few_topics_gives_a_readable_bag(self, quad_run, context, tmp_path):
        wanted = ["/clock", "/quad/gps/fix", "/quad/imu/data", "/quad/path"]
        # Discovery goes both ways, each at its own pace: the recorder subscribes
        # once this process sees the run's publishers, and receives once the run
        # has discovered this process (a /clock delivered says so). The probe
        # stays until the end: a context's participant goes with its last node.
        probe = Node("probe", context=context)
        ticks = []
        probe.create_subscription(Clock, "/clock", ticks.append, 10)
        executor = make_executor(context)
        executor.add_node(probe)

        def connected() -> bool:
            return bool(ticks) and all(probe.count_publishers(t) for t in wanted)

        try:
            spin_until(executor, connected, time.monotonic() + 30)
            assert connected(), f"{len(ticks)} /clock messages, publishers of " + ", ".join(
                f"{t}: {probe.count_publishers(t)}" for t in wanted)
            counts = record(tmp_path / "bag", wanted, duration_s=2.0, context=context)
        finally:
            executor.shutdown(timeout_sec=0)
            probe.destroy_node()
        messages = read_bag(tmp_path / "bag")
        received = {t: sum(m.topic == t for m in messages) for t in wanted}
        assert received == counts
        assert all(received[t] >= 1 for t in wanted), received
        fixes = [m for m in messages if m.topic == "/quad/gps/fix"]
        assert fixes[0].msgtype == "sensor_msgs/msg/NavSatFix"
        assert all(abs(f.message.latitude - 47.4) < 0.1 for f in fixes)
        # Stamped on the run's clock: sim time, far from the wall clock.
        assert 0 < max(m.timestamp_ns for m in messages) <= 120 * 10**9
