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

"""The nodes started one by one, as ``ros2 run`` does, and a ``--processes`` run
stopped by Ctrl-C: what a user sees from the outside."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rosgraph_msgs.msg import Clock

from quad_ros.ros import registry
from quad_ros.core.params.files import config_path
from quad_ros.run.plan import plan_run

from helpers import ROOT, check_interrupted_run, clock_ns, subprocess_env


class Probe:
    """The sim time on /clock and the nodes of the graph, seen from outside."""

    def __init__(self) -> None:
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("hand_probe", context=self.context)
        self.t = -1.0
        self.node.create_subscription(Clock, "/clock", self._on_clock, 10)
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def _on_clock(self, msg: Clock) -> None:
        self.t = clock_ns(msg) * 1e-9

    def nodes(self) -> set[str]:
        return {f"{ns.rstrip('/')}/{name}"
                for name, ns in self.node.get_node_names_and_namespaces()}

    def spin_until(self, condition, timeout_s: float, what: str) -> None:
        deadline = time.perf_counter() + timeout_s
        while not condition():
            assert time.perf_counter() < deadline, f"timed out waiting for {what}"
            self.executor.spin_once(timeout_sec=0.01)

    def close(self) -> None:
        self.executor.shutdown(timeout_sec=0)
        self.node.destroy_node()
        rclpy.try_shutdown(context=self.context)


def processes_naming(text: str) -> list[int]:
    """PIDs of the processes whose command line holds ``text``."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmdline = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if text in cmdline and int(entry.name) != os.getpid():
                found.append(int(entry.name))
    return found


def test_nodes_started_by_hand_start_at_once_and_the_plant_ends_the_run(tmp_path):
    """``ros2 run quad_ros <node>`` for each node of the default graph: the vehicle
    moves within seconds of the last node coming up, and the plant ends the
    scenario, says so and exits 0."""
    overlay = tmp_path / "short.yaml"
    overlay.write_text("/**:\n  ros__parameters:\n    scenario:\n      duration_s: 20.0\n")
    roles = [role for role in registry.VEHICLE_ROLES]
    # As a user starts them, one terminal after another: the last one (the plant,
    # which then starts the flight) comes once the others run.
    last = "plant"
    probe = Probe()
    children = {}

    def start(role: str) -> None:
        code = f"import sys; {registry.NODES[role].main_source()}"
        children[role] = subprocess.Popen(
            [sys.executable, "-c", code, "--ros-args", "--params-file",
             str(config_path("default")), "--params-file", str(overlay),
             "-r", "__ns:=/quad"],
            cwd=ROOT, env=subprocess_env(), stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE, text=True)

    try:
        for role in roles:
            if role != last:
                start(role)
        others = {f"/quad/{role}" for role in roles if role != last}
        probe.spin_until(lambda: probe.nodes() >= others, 90.0, "the first nodes")
        last_started, last_started_wall = time.perf_counter(), time.time()
        start(last)
        probe.spin_until(lambda: f"/quad/{last}" in probe.nodes(), 90.0, "the last node")
        all_up = time.perf_counter()
        probe.spin_until(lambda: probe.t > 0.0, 30.0, "the first step")
        moved = time.perf_counter()
        # What is left once the last node is up is the middleware's discovery of it
        # by the others (the plant starts once its peers are matched).
        assert moved - all_up < 3.5
        print(f"the probe saw the first step {moved - last_started:.2f} s after the last "
              f"node was started, {moved - all_up:.2f} s after it saw every node")
        probe.spin_until(lambda: probe.t >= 20.0 - 1e-9, 120.0, "the end of the scenario")
        plant = children["plant"]
        _, stderr = plant.communicate(timeout=60)
        assert plant.returncode == 0, stderr[-2000:]
        assert "scenario complete at t = 20.000 s" in stderr
        # The plant's own log line (wall-clock stamp): no probe's discovery in it.
        started = next(line for line in stderr.splitlines() if line.endswith("]: started"))
        started_wall = float(started.split("]")[1].strip(" ["))
        print(f"the plant started {started_wall - last_started_wall:.2f} s after it was "
              f"launched, the last node")
        assert "Traceback" not in stderr
        assert probe.t == pytest.approx(20.0)
    finally:
        for child in children.values():
            if child.poll() is None:
                child.send_signal(signal.SIGINT)
        for role, child in children.items():
            try:
                _, stderr = child.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                child.kill()
                raise
            assert "Traceback" not in (stderr or ""), (role, stderr)
        probe.close()


def test_ctrl_c_of_a_processes_run_ends_every_node_with_130_and_a_readable_bag(tmp_path):
    out = tmp_path / "out"
    probe = Probe()
    child = subprocess.Popen(
        [sys.executable, "-m", "quad_ros.cli", "run", "mission_noisy", "--processes",
         "--out", str(out), "--quiet", "--no-plots"],
        cwd=ROOT, env=subprocess_env(), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
        stderr=subprocess.PIPE, text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        probe.spin_until(lambda: probe.t >= 2.0, 120.0, "2 s of flight")
        assert processes_naming(str(out / "params.yaml"))  # the node processes run
        child.send_signal(signal.SIGINT)
        _, stderr = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
        probe.close()
    assert child.returncode == 130, stderr[-2000:]
    assert "Traceback" not in stderr and "[FATAL]" not in stderr, stderr[-2000:]
    assert processes_naming(str(out / "params.yaml")) == []  # none outlives the run
    # The bag holds every tick up to where the run stopped, as many as its recorded
    # length (the last tick its recorder got) gives, short of the whole mission. How
    # far that is past the 2 s the probe saw depends on how far the recorder, another
    # subscriber of the node processes, had come when Ctrl-C arrived: not checked.
    check_interrupted_run(out, plan_run("mission_noisy"))
