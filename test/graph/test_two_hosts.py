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

"""The graph across two hosts, and a link that fails for two seconds.

Two network namespaces joined by a veth pair stand for two machines on one
ROS domain. The bringup runs on the first with the plant and the recorder;
the sensors, the estimator and the controller run on the second, started by
hand (``--without``), as a user would put them on a companion computer. DDS
discovers across the link (multicast, UDP only: shared memory would go
round it). The run must give the same messages as one process, even with
the link cut for 2 s in mid-flight: lockstep waits, the plant offers the
tick again, and the run goes on once the link is back.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quad_ros.bag.format import typestore
from quad_ros.core import sensors
from quad_ros.ros.codecs import header_stamp_ns
from quad_ros.run import graph
from quad_ros.run.plan import plan_run
from quad_ros.run.processes import node_command

from helpers import ROOT, subprocess_env, wait_for
#: The nodes on the second host: every sensor, the estimator and the controller.
REMOTE = (*sensors.NAMES, "estimator", "controller")
SCENARIO, SEED, DURATION_S = "mission_noisy", 5, 12.0
#: How long the link is down, s: the fault itself, not a wait for an event.
CUT_S = 2.0
#: Sim time at which it is cut, s.
CUT_AT_S = 4.0
#: A /clock subscriber that returns once sim time has reached argv[1] seconds.
CLOCK_PROBE = """
import sys, rclpy
from rclpy.node import Node
from rosgraph_msgs.msg import Clock
rclpy.init()
node, until, seen = Node("link_probe"), float(sys.argv[1]), [False]
def on_clock(msg):
    seen[0] = seen[0] or msg.clock.sec + msg.clock.nanosec * 1e-9 >= until
node.create_subscription(Clock, "/clock", on_clock, 10)
while not seen[0]:
    rclpy.spin_once(node, timeout_sec=0.1)
"""


def ip(*args: str, netns: str | None = None) -> subprocess.CompletedProcess:
    prefix = ["ip", "netns", "exec", netns] if netns else []
    return subprocess.run([*prefix, "ip", *args], capture_output=True, text=True)


@pytest.fixture
def hosts():
    """Two network namespaces joined by a veth pair: (first, second, link name in first)."""
    if os.geteuid() != 0 or shutil.which("ip") is None:
        pytest.skip("network namespaces need root and iproute2")
    tag = f"{os.getpid() % 100000}"
    first, second = f"qr_a{tag}", f"qr_b{tag}"
    link_a, link_b = f"qra{tag}", f"qrb{tag}"
    made = []
    try:
        for name in (first, second):
            if ip("netns", "add", name).returncode != 0:
                pytest.skip("network namespaces cannot be made here")
            made.append(name)
        commands = [
            (None, "link", "add", link_a, "type", "veth", "peer", "name", link_b),
            (None, "link", "set", link_a, "netns", first),
            (None, "link", "set", link_b, "netns", second),
            (first, "addr", "add", "10.231.0.1/24", "dev", link_a),
            (second, "addr", "add", "10.231.0.2/24", "dev", link_b),
        ]
        for netns, link in ((first, link_a), (second, link_b)):
            commands += [(netns, "link", "set", "lo", "up"), (netns, "link", "set", link, "up"),
                         # DDS discovery announces on multicast: route it over the link.
                         (netns, "route", "add", "224.0.0.0/4", "dev", link)]
        for netns, *args in commands:
            done = ip(*args, netns=netns)
            if done.returncode != 0:
                pytest.skip(f"cannot build the link (ip {' '.join(args)}: {done.stderr.strip()})")
        yield first, second, link_a
    finally:
        for name in made:
            ip("netns", "delete", name)


def host_env() -> dict[str, str]:
    """One ROS domain (this module's) over the network, UDP only, this tree's code."""
    return subprocess_env(ROS_AUTOMATIC_DISCOVERY_RANGE="SUBNET",
                          FASTDDS_BUILTIN_TRANSPORTS="UDPv4")


def messages(bag: Path) -> dict[str, list[bytes]]:
    """Each topic's messages, canonical CDR, a tick offered again counted once."""
    from rosbags.rosbag2 import Reader

    store = typestore()
    found: dict[str, list[bytes]] = {}
    seen: set[tuple[str, int]] = set()
    with Reader(bag) as reader:
        for connection, _, data in reader.messages():
            key = (connection.topic, header_stamp_ns(bytes(data)))
            if key in seen:
                continue
            seen.add(key)
            message = store.deserialize_cdr(bytes(data), connection.msgtype)
            found.setdefault(connection.topic, []).append(
                bytes(store.serialize_cdr(message, connection.msgtype)))
    return found


def test_two_hosts_fly_the_same_messages_as_one_process_through_a_link_cut(hosts, tmp_path):
    first, second, link = hosts
    out = tmp_path / "two_hosts"
    without = [arg for role in REMOTE for arg in ("--without", role)]
    bringup = subprocess.Popen(
        ["ip", "netns", "exec", first, sys.executable, "-m", "quad_ros.cli", "run", SCENARIO,
         "--processes", "--seed", str(SEED), "--duration", str(DURATION_S), "--out", str(out),
         "--quiet", "--no-plots", *without],
        cwd=ROOT, env=host_env(), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True)
    remote: list[subprocess.Popen] = []
    try:
        params = out / "params.yaml"
        wait_for(params.exists, "the bringup's params.yaml", 60.0, bringup)
        for role in REMOTE:
            remote.append(subprocess.Popen(
                ["ip", "netns", "exec", second, *node_command(role, params, "/quad")],
                cwd=ROOT, env=host_env(), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE, text=True))
        # Mid-flight, as a /clock subscriber on the first host sees it.
        probe = subprocess.run(
            ["ip", "netns", "exec", first, sys.executable, "-c", CLOCK_PROBE, str(CUT_AT_S)],
            cwd=ROOT, env=host_env(), stdin=subprocess.DEVNULL, capture_output=True, text=True,
            timeout=120)
        assert probe.returncode == 0, probe.stderr[-2000:]
        assert bringup.poll() is None, "the run ended before the link was cut"
        assert ip("link", "set", link, "down", netns=first).returncode == 0
        time.sleep(CUT_S)  # the outage itself lasts this long: no event to wait for
        assert ip("link", "set", link, "up", netns=first).returncode == 0
        _, stderr = bringup.communicate(timeout=180)
    finally:
        for child in [bringup, *remote]:
            if child.poll() is None:
                child.send_signal(signal.SIGTERM)
        for child in [bringup, *remote]:
            try:
                child.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                child.kill()
                child.communicate()
    assert bringup.returncode == 0, stderr[-3000:]
    assert "Traceback" not in stderr, stderr[-3000:]
    figures = json.loads((out / "metrics.json").read_text())
    assert figures["ended"] is None and figures["sim_time_s"] == pytest.approx(DURATION_S)
    # The link was down while flying: the plant offered ticks again, and went on.
    assert figures["node_counts"]["/quad/plant"]["ticks_offered_again"] > 0

    plan = plan_run(SCENARIO, seed=SEED, duration_s=DURATION_S)
    graph.run(plan, tmp_path / "one_process", progress=False)
    across, alone = messages(out / "bag"), messages(tmp_path / "one_process" / "bag")
    assert set(across) == set(alone)
    for topic in alone:
        assert across[topic] == alone[topic], topic
