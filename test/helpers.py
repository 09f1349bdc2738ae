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

"""Plain helpers the test modules share (fixtures are in conftest.py).

Where the tree is, the environment of a child process, the stamps of
messages, waiting for a condition or for processes to end, rate-limited log
lines, the topics of the ROS interface, what the bag of a run must hold, and
a moving vehicle for the sensors' tests. Nothing here imports ROS at import
time: the core's tests use it without rclpy.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import select
import subprocess
import sys
import time
from pathlib import Path
from typing import Callable

#: The root of the tree under test (the folder holding quad_ros/ and test/).
ROOT = Path(__file__).resolve().parents[1]

#: The namespace of the vehicle of a one-vehicle run.
NS = "/quad"

#: The topics of a one-vehicle run and their types, as docs/interface.md
#: ("Nodes and topics") lists them: written out here rather than taken from the
#: code under test.
INTERFACE_TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    f"{NS}/ground_truth/odom": "nav_msgs/msg/Odometry",
    f"{NS}/wind": "geometry_msgs/msg/Vector3Stamped",
    f"{NS}/gps/fix": "sensor_msgs/msg/NavSatFix",
    f"{NS}/imu/data": "sensor_msgs/msg/Imu",
    f"{NS}/gyro/data": "sensor_msgs/msg/Imu",
    f"{NS}/baro/pressure": "sensor_msgs/msg/FluidPressure",
    f"{NS}/estimate/odom": "nav_msgs/msg/Odometry",
    f"{NS}/reference": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    f"{NS}/path": "nav_msgs/msg/Path",
    f"{NS}/rotor_cmd": "sensor_msgs/msg/JointState",
}


def ros_domain_id() -> int:
    """The ROS domain of the test module running now (conftest's ``ros_domain``)."""
    return int(os.environ["ROS_DOMAIN_ID"])


def subprocess_env(domain: int | None = None, **variables: str) -> dict[str, str]:
    """The environment of a child process: this tree's code first, on this module's
    ROS domain (``ROS_DOMAIN_ID``, reserved by conftest's ``ros_domain``) or on
    ``domain``, with ``variables`` on top."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), **variables}
    if domain is not None:
        env["ROS_DOMAIN_ID"] = str(domain)
    return env


def stamp_ns(msg) -> int:
    """The header stamp of a message, in nanoseconds."""
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def clock_ns(msg) -> int:
    """The time a ``rosgraph_msgs/Clock`` message carries, in nanoseconds."""
    return int(msg.clock.sec) * 1_000_000_000 + int(msg.clock.nanosec)


def restamped(msg, stamp: int):
    """``msg`` with its header stamp set to ``stamp`` nanoseconds."""
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
    return msg


def wait_for(condition: Callable[[], object], what: str, timeout_s: float = 20.0,
             *children: subprocess.Popen) -> None:
    """Return once ``condition()`` is true; fail after ``timeout_s`` seconds, or as soon
    as one of ``children`` ends. For what no event announces (a file that grows, a
    process table, another participant's discovery), so it looks every few ms."""
    deadline = time.monotonic() + timeout_s
    while not condition():
        for child in children:
            assert child.poll() is None, f"{what}: a process ended with {child.returncode}"
        assert time.monotonic() < deadline, f"no {what} after {timeout_s} s"
        time.sleep(0.005)  # the interval between two looks, not a wait for the event


def wait_for_exit(pids, timeout_s: float = 30.0) -> list[int]:
    """Wait until every process of ``pids`` (not necessarily children of this one) has
    ended, each on its pidfd's event; return those still running after ``timeout_s``."""
    fds = {}
    for pid in pids:
        try:
            fds[os.pidfd_open(pid)] = pid
        except ProcessLookupError:
            pass  # gone already
    poller = select.poll()
    for fd in fds:
        poller.register(fd, select.POLLIN)
    running = set(fds)
    deadline = time.monotonic() + timeout_s
    try:
        while running and (remaining := deadline - time.monotonic()) > 0:
            for fd, _ in poller.poll(remaining * 1000):
                poller.unregister(fd)
                running.discard(fd)
        return [fds[fd] for fd in running]
    finally:
        for fd in fds:
            os.close(fd)


@contextlib.contextmanager
def busy_cores(count: int | None = None):
    """Keep ``count`` cores (all this process may use, by default) busy with spinning
    processes of the same priority as the test's, while the block runs."""
    count = count or len(os.sched_getaffinity(0))
    spinners = [subprocess.Popen([sys.executable, "-c", "while True: pass"],
                                 stdin=subprocess.DEVNULL) for _ in range(count)]
    try:
        yield spinners
    finally:
        for spinner in spinners:
            spinner.kill()
        for spinner in spinners:
            spinner.wait()


#: A line of rclpy's console output in the format conftest sets:
#: ``[SEVERITY] [seconds since the epoch] [logger]: message``.
LOG_LINE = re.compile(r"^\[(?P<severity>[A-Z]+)\] \[(?P<time>\d+\.\d+)\] "
                      r"\[(?P<logger>[^\]]*)\]: (?P<message>.*)$")


def log_records(err: str, severity: str, text: str = "") -> list[tuple[float, str]]:
    """(wall time of the record, s; its message) of each ``severity`` line of
    ``err`` (``"WARN"``, ``"ERROR"``, ...) whose message holds ``text``."""
    found = []
    for line in err.splitlines():
        match = LOG_LINE.match(line)
        if match and match["severity"] == severity and text in match["message"]:
            found.append((float(match["time"]), match["message"]))
    return found


#: How much sooner than its period a rate-limited line may be stamped: the time
#: between the limit reading its clock and the logger stamping the line (the
#: process may be preempted in between on a busy machine).
STAMP_SLACK_S = 0.1


def check_rate_limited(records: list[tuple[float, str]], period_s: float, what: str) -> None:
    """Lines limited to one per ``period_s`` of wall time: at least one, and any two in
    a row at least the period apart by the stamps the logger gave them."""
    assert records, f"no line {what}"
    times = [t for t, _ in records]
    gaps = [later - earlier for earlier, later in zip(times, times[1:])]
    assert all(gap >= period_s - STAMP_SLACK_S for gap in gaps), (what, gaps)


def check_readable_bag(bag: Path) -> dict:
    """The bag was closed: its metadata.yaml is there and counts what a reader finds.
    Returns ``bag_info`` of it."""
    from quad_ros.bag.reader import bag_info, read_bag  # noqa: PLC0415  (no ROS for the core)

    assert (bag / "metadata.yaml").is_file(), f"no metadata.yaml in {bag}"
    info = bag_info(bag)
    assert info["message_count"] == len(read_bag(bag)) > 0
    return info


#: Topics with one message per tick that an interrupted run must hold up to its end.
PER_TICK_TOPICS = (f"{NS}/ground_truth/odom", f"{NS}/estimate/odom", f"{NS}/rotor_cmd")


def check_interrupted_run(out: Path, plan, flown_at_least_s: float | None = None) -> dict:
    """A run stopped mid-flight left a readable bag that holds every tick from the
    first to where the run stopped, and its metrics.json says so.

    The run's own account of its length (metrics.json's ``sim_time_s``, the last
    tick it flew or recorded) gives the ticks the bag must hold: its /clock is
    ticks 0, 1, ... with none missing, as many as that length gives and fewer than
    the whole scenario's; each per-tick stream as many again. The last tick's
    messages may still be in flight when the signal comes, hence two ticks of
    slack. With ``flown_at_least_s``, the run flew at least that long (what a probe
    saw on /clock before the signal was sent). Returns metrics.json's figures.
    """
    from quad_ros.bag.reader import read_bag  # noqa: PLC0415  (no ROS for the core)

    info = check_readable_bag(out / "bag")
    figures = json.loads((out / "metrics.json").read_text())
    assert figures["interrupted"] is True
    period_ns = round(plan.control_period_s * 1e9)
    flown = round(figures["sim_time_s"] / plan.control_period_s) + 1
    assert 0 < flown < plan.ticks, figures["sim_time_s"]  # stopped before the end
    if flown_at_least_s is not None:
        assert figures["sim_time_s"] >= flown_at_least_s - 1e-9
    # A tick offered again (its command late, on a busy machine) repeats its messages:
    # each tick is counted once, by its stamp.
    stamps: dict[str, set[int]] = {name: set() for name in ("/clock", *PER_TICK_TOPICS)}
    for record in read_bag(out / "bag", topics=list(stamps)):
        msg = record.message
        stamps[record.topic].add(clock_ns(msg) if record.topic == "/clock" else stamp_ns(msg))
    for name, found in stamps.items():
        ticks = len(found)
        assert sorted(found) == [k * period_ns for k in range(ticks)], f"{name}: a tick missing"
        assert abs(ticks - flown) <= 2, (name, ticks, flown)
        assert info["topics"][name][1] >= ticks, name
    return figures


# --- a moving vehicle, for the sensors' tests ---------------------------------------------


def moving_truth(t: float) -> list[float]:
    """A 12-state at ``t`` s that moves, turns and spins, so no two samples are alike."""
    return [math.sin(t), math.cos(t), 1.0 + 0.1 * t, math.cos(t), -math.sin(t), 0.1,
            0.1 * math.sin(t), 0.05 * math.cos(t), 0.2 * t,
            0.1 * math.cos(t), -0.2 * math.cos(t), 0.3 * math.sin(t)]


def moving_acceleration(t: float) -> tuple[float, float, float]:
    """The acceleration of :func:`moving_truth` at ``t`` s, m/s², world frame."""
    return (-math.sin(t), -math.cos(t), 0.0)


#: Per sensor, a bias of each field for the fault tests (units of the field's key).
FAULT_BIAS = {"gps": {"bias_m": [1.0, -2.0, 0.5]},
              "imu": {"orientation_bias_rad": [0.02, -0.03, 0.05],
                      "specific_force_bias_mps2": [0.3, -0.2, 0.1]},
              "gyro": {"bias_radps": [0.01, 0.02, -0.03]},
              "baro": {"pressure_bias_pa": [15.0]}}


def sensor_values(sensor: str, **faults) -> dict:
    """The sensor's parameters in the default profile with ``faults.<key>`` set from
    ``faults``."""
    from quad_ros.core.params.files import load_profile  # noqa: PLC0415  (helpers load fast)

    values = load_profile("default", sensor)
    values.update({f"faults.{key}": value for key, value in faults.items()})
    return values


def due_ticks(values: dict, sensor: str, ticks: int) -> list[int]:
    """The control ticks, of the first ``ticks``, at which ``sensor`` samples, from its
    rate and the control rate in ``values`` (a node's parameters): those at a whole
    number of the sensor's periods."""
    per_tick = values[f"{sensor}_rate_hz"] / values["control_rate_hz"]
    return [k for k in range(ticks) if abs(k * per_tick - round(k * per_tick)) < 1e-9]
