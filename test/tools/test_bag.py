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

"""Tests of the bag writer: round trip, metadata, QoS, errors, bags left by Ctrl-C
and by SIGKILL, and a storage that fails."""

from __future__ import annotations

import os
import signal
import struct
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml
from builtin_interfaces.msg import Time
from geometry_msgs.msg import PoseStamped
from nav_msgs.msg import Odometry, Path as PathMsg
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.highlevel import AnyReader
from rosbags.interfaces import QosDurability, QosReliability
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import Imu

from quad_ros.bag.writer import BagWriter
from quad_ros.bag.reader import bag_info, read_bag
from quad_ros.bag.format import offered_qos
from quad_ros.bag.repair import repair_bag, scan_mcap

from helpers import subprocess_env, wait_for
LATCHED = QoSProfile(depth=1, durability=DurabilityPolicy.TRANSIENT_LOCAL)


def stamp(ns: int) -> Time:
    return Time(sec=ns // 10**9, nanosec=ns % 10**9)


def imu(i: int) -> Imu:
    msg = Imu()
    msg.header.stamp = stamp(i * 10_000_000)
    msg.header.frame_id = "base_link"
    msg.orientation.w = 1.0
    msg.angular_velocity.z = 0.01 * i
    msg.linear_acceleration.z = 9.8
    msg.orientation_covariance[0] = -1.0
    return msg


def odometry(i: int) -> Odometry:
    msg = Odometry()
    msg.header.stamp = stamp(i * 1_000_000)
    msg.header.frame_id = "map"
    msg.child_frame_id = "base_link"
    msg.pose.pose.position.x = 0.5 * i
    msg.pose.pose.position.z = 5.0
    msg.twist.covariance[35] = 0.25
    return msg


def planned_path() -> PathMsg:
    msg = PathMsg()
    msg.header.frame_id = "map"
    for k in range(3):
        pose = PoseStamped()
        pose.header.frame_id = "map"
        pose.pose.position.z = 2.5 * k
        msg.poses.append(pose)
    return msg


@pytest.fixture
def mission_bag(tmp_path: Path) -> tuple[Path, dict[str, list]]:
    """A bag of four topics of four types; returns it with the raw bytes written."""
    written: dict[str, list] = {"/clock": [], "/quad/imu/data": [],
                                "/quad/ground_truth/odom": [], "/quad/path": []}
    path = tmp_path / "bag"
    with BagWriter(path) as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        bag.add_topic("/quad/imu/data", "sensor_msgs/msg/Imu")
        bag.add_topic("/quad/ground_truth/odom", "nav_msgs/Odometry")
        bag.add_topic("/quad/path", "nav_msgs/msg/Path", LATCHED)
        raw = serialize_message(planned_path())
        bag.write("/quad/path", 0, raw)
        written["/quad/path"].append((0, raw))
        for i in range(100):
            t = i * 1_000_000
            items = [("/clock", serialize_message(Clock(clock=stamp(t)))),
                     ("/quad/ground_truth/odom", serialize_message(odometry(i)))]
            if i % 10 == 0:
                items.append(("/quad/imu/data", serialize_message(imu(i // 10))))
            for topic, data in items:
                bag.write(topic, t, data)
                written[topic].append((t, data))
    return path, written


def test_round_trip_keeps_bytes_counts_and_order(mission_bag):
    path, written = mission_bag
    with AnyReader([path]) as reader:
        read: dict[str, list] = {c.topic: [] for c in reader.connections}
        for connection, timestamp, data in reader.messages():
            read[connection.topic].append((timestamp, bytes(data)))
    assert read == written
    counts = {topic: len(items) for topic, items in read.items()}
    assert counts == {"/clock": 100, "/quad/imu/data": 10, "/quad/ground_truth/odom": 100,
                      "/quad/path": 1}


def test_read_bag_deserialises_field_values(mission_bag):
    path, written = mission_bag
    messages = read_bag(path)
    assert len(messages) == sum(len(items) for items in written.values())
    assert [m.timestamp_ns for m in messages] == sorted(m.timestamp_ns for m in messages)
    odom = [m for m in messages if m.topic == "/quad/ground_truth/odom"]
    assert {m.msgtype for m in odom} == {"nav_msgs/msg/Odometry"}
    last = odom[-1].message
    assert last.pose.pose.position.x == 49.5
    assert last.header.stamp.nanosec == 99_000_000
    assert last.child_frame_id == "base_link"
    assert last.twist.covariance[35] == 0.25
    imus = read_bag(path, topics=["/quad/imu/data"])
    assert len(imus) == len(written["/quad/imu/data"])
    assert imus[3].message.angular_velocity.z == pytest.approx(0.03)
    assert imus[3].message.orientation_covariance[0] == -1.0
    assert imus[3].message.header.frame_id == "base_link"
    (path_msg,) = read_bag(path, topics=["/quad/path"])
    assert [p.pose.position.z for p in path_msg.message.poses] == [0.0, 2.5, 5.0]
    clocks = read_bag(path, topics=["/clock"])
    assert [c.message.clock.nanosec for c in clocks] == [i * 1_000_000 for i in range(100)]


def test_bytes_in_the_bag_deserialise_with_rclpy_too(mission_bag):
    path, written = mission_bag
    with AnyReader([path]) as reader:
        connection = next(c for c in reader.connections if c.topic == "/quad/imu/data")
        _, _, data = next(iter(reader.messages(connections=[connection])))
    assert deserialize_message(bytes(data), Imu) == imu(0)


def test_metadata_is_rosbag2_version_9_with_mcap_storage(mission_bag):
    path, written = mission_bag
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["version"] == 9
    assert info["storage_identifier"] == "mcap"
    assert info["message_count"] == sum(len(items) for items in written.values())
    assert info["relative_file_paths"] == ["bag.mcap"]
    # The room kept to close the bag on a full disk is given back.
    assert sorted(p.name for p in path.iterdir()) == ["bag.mcap", "metadata.yaml"]
    assert (path / "bag.mcap").read_bytes()[:8] == b"\x89MCAP0\r\n"
    topics = {t["topic_metadata"]["name"]: t for t in info["topics_with_message_count"]}
    assert topics["/quad/imu/data"]["message_count"] == len(written["/quad/imu/data"])
    imu_meta = topics["/quad/imu/data"]["topic_metadata"]
    assert imu_meta["type"] == "sensor_msgs/msg/Imu"
    assert imu_meta["serialization_format"] == "cdr"
    assert imu_meta["type_description_hash"].startswith("RIHS01_")
    (latched,) = topics["/quad/path"]["topic_metadata"]["offered_qos_profiles"]
    assert latched["durability"] == "transient_local"
    assert latched["reliability"] == "reliable"
    assert latched["depth"] == 1
    (default,) = topics["/clock"]["topic_metadata"]["offered_qos_profiles"]
    assert default["durability"] == "volatile"
    assert bag_info(path)["topics"]["/quad/ground_truth/odom"] == (
        "nav_msgs/msg/Odometry", len(written["/quad/ground_truth/odom"]))


def test_offered_qos_accepts_rclpy_profiles_and_metadata_yaml():
    (qos,) = offered_qos(QoSProfile(depth=5, reliability=ReliabilityPolicy.BEST_EFFORT))
    assert qos.reliability == QosReliability.BEST_EFFORT
    assert qos.durability == QosDurability.VOLATILE
    assert qos.depth == 5
    text = ("- history: keep_last\n  depth: 1\n  reliability: reliable\n"
            "  durability: transient_local\n  deadline: {sec: 0, nsec: 0}\n"
            "  lifespan: {sec: 0, nsec: 0}\n  liveliness: automatic\n"
            "  liveliness_lease_duration: {sec: 0, nsec: 0}\n"
            "  avoid_ros_namespace_conventions: false\n")
    (latched,) = offered_qos(text)
    assert latched.durability == QosDurability.TRANSIENT_LOCAL


def test_zstd_chunks_round_trip(tmp_path):
    path, count = tmp_path / "zstd", 2000
    with BagWriter(path, compression="zstd") as bag:
        bag.add_topic("/quad/ground_truth/odom", "nav_msgs/msg/Odometry")
        for i in range(count):
            bag.write("/quad/ground_truth/odom", i, serialize_message(odometry(i)))
    messages = read_bag(path)
    assert len(messages) == count
    assert messages[1234].message.pose.pose.position.x == 0.5 * 1234
    plain = count * len(serialize_message(odometry(0)))
    assert (path / "zstd.mcap").stat().st_size < plain / 4


def test_bad_use_is_refused_clearly(tmp_path):
    path = tmp_path / "bag"
    with BagWriter(path) as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        with pytest.raises(ValueError, match="already"):
            bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        with pytest.raises(ValueError, match="not a ROS 2 Jazzy message type"):
            bag.add_topic("/x", "no_such_msgs/msg/Thing")
        with pytest.raises(ValueError, match="was not added"):
            bag.write("/unknown", 0, b"")
        with pytest.raises(ValueError, match="negative timestamp"):
            bag.write("/clock", -1, serialize_message(Clock()))
    with pytest.raises(ValueError, match="closed"):
        bag.write("/clock", 0, serialize_message(Clock()))
    with pytest.raises(FileExistsError, match="exists already"):
        BagWriter(path)
    with pytest.raises(ValueError, match="compression"):
        BagWriter(tmp_path / "other", compression="lz77")


def test_an_exception_still_leaves_a_readable_bag(tmp_path):
    path = tmp_path / "bag"
    with pytest.raises(RuntimeError, match="boom"):
        with BagWriter(path) as bag:
            bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
            for i in range(50):
                bag.write("/clock", i, serialize_message(Clock(clock=stamp(i))))
            raise RuntimeError("boom")
    assert [m.timestamp_ns for m in read_bag(path)] == list(range(50))
    assert bag.message_counts == {"/clock": 50}
    bag.close()  # a second close is harmless


#: A script that writes /clock messages as fast as it can until a signal.
WRITE_UNTIL_SIGNAL = textwrap.dedent("""
    import sys
    from quad_ros import signals
    from quad_ros.bag.format import typestore
    from quad_ros.bag.writer import BagWriter

    store = typestore()
    Clock = store.types["rosgraph_msgs/msg/Clock"]
    Time = store.types["builtin_interfaces/msg/Time"]
    signals.install()  # SIGINT and SIGTERM raise: the bag's context closes it
    written = 0
    try:
        with BagWriter(sys.argv[1]) as bag:
            bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
            try:
                while True:
                    data = store.serialize_cdr(Clock(Time(sec=0, nanosec=written)),
                                               "rosgraph_msgs/msg/Clock")
                    bag.write("/clock", written, data)
                    written += 1
                    if written % 2000 == 0:
                        print("progress", written, flush=True)
            finally:
                print("written", written, flush=True)
    except KeyboardInterrupt:
        sys.exit(0)
""")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_leaves_every_message_written_before_it_readable(tmp_path, signum):
    path = tmp_path / "bag"
    env = subprocess_env()
    child = subprocess.Popen([sys.executable, "-c", WRITE_UNTIL_SIGNAL, str(path)],
                             stdout=subprocess.PIPE, text=True, env=env)
    try:
        for line in child.stdout:
            if line.startswith("progress") and int(line.split()[1]) >= 6000:
                break
        child.send_signal(signum)
        rest, _ = child.communicate(timeout=20)
    finally:
        child.kill()
    assert child.returncode == 0
    written = int(next(x for x in rest.splitlines() if x.startswith("written")).split()[1])
    assert written >= 6000
    messages = read_bag(path)
    # A signal between write() and the count above leaves one more message.
    assert len(messages) in (written, written + 1)
    assert [m.timestamp_ns for m in messages] == list(range(len(messages)))
    assert [m.message.clock.nanosec for m in messages[-3:]] == [
        len(messages) - 3, len(messages) - 2, len(messages) - 1]
    assert bag_info(path)["message_count"] == len(messages)


# Forty bags, each ended by a KeyboardInterrupt from a timer at a random
# moment of the write loop. A signal handler that raises just after the main
# thread took a lock leaves that lock held; if waking the storage thread took
# one, close() would wait on it forever and the child would time out.
INTERRUPT_AT_RANDOM = textwrap.dedent("""
    import random, signal, sys
    from pathlib import Path
    from quad_ros.bag.reader import bag_info
    from quad_ros.bag.writer import BagWriter

    def interrupt(signum, frame):
        raise KeyboardInterrupt

    signal.signal(signal.SIGALRM, interrupt)
    rng = random.Random(0)
    for round_ in range(40):
        path = Path(sys.argv[1]) / f"bag{round_}"
        written = 0
        with BagWriter(path) as bag:
            bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
            signal.setitimer(signal.ITIMER_REAL, rng.uniform(0.002, 0.02))
            try:
                while True:
                    bag.write("/clock", written, bytes(8))
                    written += 1
            except KeyboardInterrupt:
                pass
        stored = bag_info(path)["message_count"]
        assert stored in (written, written + 1), (round_, stored, written)
    print("rounds", round_ + 1)
""")


def test_bags_interrupted_at_random_moments_all_close(tmp_path):
    env = subprocess_env()
    done = subprocess.run([sys.executable, "-c", INTERRUPT_AT_RANDOM, str(tmp_path)],
                          capture_output=True, text=True, env=env, timeout=60)
    assert done.returncode == 0, done.stderr[-2000:]
    assert done.stdout.split() == ["rounds", "40"]


#: MCAP: the file's magic, a record's header (opcode u8, body length u64), a chunk's opcode.
MCAP_MAGIC = b"\x89MCAP0\r\n"
RECORD_HEADER = struct.Struct("<BQ")
CHUNK_OPCODE = 0x06


def whole_chunks(path: Path) -> int:
    """How many chunk records ``path`` holds whole so far, by walking the MCAP records'
    headers from the start (the format's layout, not the package's reader)."""
    if not path.exists():
        return 0
    count = 0
    with path.open("rb") as stream:
        size = os.fstat(stream.fileno()).st_size
        if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            return 0
        offset = len(MCAP_MAGIC)
        while offset + RECORD_HEADER.size <= size:
            stream.seek(offset)
            opcode, length = RECORD_HEADER.unpack(stream.read(RECORD_HEADER.size))
            end = offset + RECORD_HEADER.size + length
            if end > size:
                break  # the record being written
            count += opcode == CHUNK_OPCODE
            offset = end
    return count


def test_sigkill_leaves_every_whole_chunk_for_repair(tmp_path):
    path = tmp_path / "bag"
    env = subprocess_env()
    child = subprocess.Popen([sys.executable, "-c", WRITE_UNTIL_SIGNAL, str(path)],
                             stdout=subprocess.DEVNULL, env=env)
    try:
        # Two whole chunks on disk, however fast the writer goes.
        wait_for(lambda: whole_chunks(path / "bag.mcap") >= 2, "two whole chunks", 60, child)
        size = (path / "bag.mcap").stat().st_size
        child.send_signal(signal.SIGKILL)
        child.wait(timeout=20)
    finally:
        child.kill()
    assert not (path / "metadata.yaml").exists()
    report = repair_bag(path)
    messages = read_bag(path)
    assert report.messages == len(messages) == bag_info(path)["message_count"]
    # Every message of every chunk on disk when the kill came, in order, as written.
    assert [m.timestamp_ns for m in messages] == list(range(len(messages)))
    assert [m.message.clock.nanosec for m in messages] == list(range(len(messages)))
    kept = scan_mcap(path / "bag.mcap.broken")
    assert kept.good_end > size - 2**20 - 2**14 and len(kept.chunks) >= 2
    assert len(messages) >= 2 * 20_000


#: A script that writes /clock until its bag stops: the file may not grow past a limit.
WRITE_UNTIL_STOPPED = textwrap.dedent("""
    import resource, signal, sys
    from quad_ros.bag.format import typestore
    from quad_ros.bag.writer import BagStopped, BagWriter

    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # a write past the limit fails instead
    limit = int(sys.argv[2])
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
    store = typestore()
    Clock = store.types["rosgraph_msgs/msg/Clock"]
    Time = store.types["builtin_interfaces/msg/Time"]
    bag = BagWriter(sys.argv[1])
    bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    written = 0
    try:
        while True:
            bag.write("/clock", written, store.serialize_cdr(
                Clock(Time(sec=0, nanosec=written)), "rosgraph_msgs/msg/Clock"))
            written += 1
    except BagStopped as error:
        print("raised", error)
    try:
        bag.add_topic("/later", "rosgraph_msgs/msg/Clock")
    except ValueError as error:
        print("add_topic", error)
    bag.close()
    bag.close()
    print("stopped", bag.stopped)
    print("counts", bag.message_counts["/clock"], written)
""")


#: A chunk of 1 MiB holds 24,400 of these /clock messages, and its message
#: indexes 390 kB (16 bytes a message) after it: a limit within the third
#: chunk leaves two whole chunks and room for the summary; one within the
#: second chunk's indexes leaves too little room to write them again, and the
#: bag is closed with its first chunk.
LIMITS = {"within the third chunk": (3_500_000, 2), "within the second's indexes": (2_500_000, 1)}


@pytest.mark.parametrize("where", LIMITS)
def test_a_storage_error_stops_the_bag_closed_with_what_was_written(tmp_path, where):
    path = tmp_path / "bag"
    limit, chunks = LIMITS[where]  # bytes the bag file may hold
    env = subprocess_env()
    done = subprocess.run([sys.executable, "-c", WRITE_UNTIL_STOPPED, str(path), str(limit)],
                          capture_output=True, text=True, env=env, timeout=120)
    assert done.returncode == 0 and done.stderr == "", done.stderr[-3000:]
    lines = dict(line.split(" ", 1) for line in done.stdout.splitlines())
    assert lines["raised"] == f"[Errno 27] bag {path} stopped recording: file too large"
    assert lines["add_topic"] == f"bag {path} stopped: file too large"
    assert lines["stopped"] == "file too large"
    counted, written = map(int, lines["counts"].split())
    # Closed with the two whole chunks, readable as it is; the rest never fit.
    messages = read_bag(path)
    assert counted == len(messages) == bag_info(path)["message_count"]
    assert [m.message.clock.nanosec for m in messages] == list(range(counted))
    assert chunks * 24_000 < counted < (chunks + 1) * 24_000 < written
    assert sorted(p.name for p in path.iterdir()) == ["bag.mcap", "metadata.yaml"]
    assert (path / "bag.mcap").stat().st_size <= limit
    kept = scan_mcap(path / "bag.mcap")
    assert kept.finalised and len(kept.chunks) == chunks
