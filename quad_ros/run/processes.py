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

"""Each node of the graph its own OS process; this process records and watches the run.

A node process is started as ``ros2 run quad_ros <node>`` would start it
(:func:`node_command`: the registry's entry point, with the run's
``--params-file`` and namespace), in a session of its own and ended with its
parent. The bringup starts the plants through their ``~/start`` service once
the graph is connected and every node has said on ``/diagnostics`` that its
publishers have their readers (or after :data:`MATCHED_WAIT_S`).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.node import Node
from std_srvs.srv import Trigger

from quad_ros.nodes.recorder import Recorder
from quad_ros.ros import registry
from quad_ros.ros.codecs import header_stamp_ns
from quad_ros.ros.domain import BRINGUP_VARIABLE
from quad_ros.ros.executor import make_executor
from quad_ros.run import WATCHDOG_S
from quad_ros.run.phases import GraphRun, Progress, RunOutcome, graph_connected, recorder_connected
from quad_ros.run.plan import LINEAR_PLANT, RunPlan, linear_remaps
from quad_ros.signals import die_with

#: The folder holding this ``quad_ros`` package: node processes import the same code.
PACKAGE_ROOT = Path(__file__).resolve().parents[2]

#: Wall seconds the bringup waits, once the graph is connected, for every node to
#: say its publishers have their readers.
MATCHED_WAIT_S = 5.0
#: Wall seconds a plant that exited with 0 has for its final tick to reach the
#: bringup before its exit counts as a death.
EXIT_GRACE_S = 2.0
#: Wall seconds without a /diagnostics report (one a second) after which a node
#: counts as stopped.
HUNG_AFTER_S = 3.0
#: The names the node processes of plants end with (the linear twin's is its own).
PLANT_NAMES = ("/plant", f"/{LINEAR_PLANT}")


def node_command(role: str, params_file: Path, namespace: str,
                 extra: tuple[str, ...] = ()) -> list[str]:
    """The command line of one node process (the same entry as ``ros2 run quad_ros <role>``)."""
    entry = registry.NODES["plant" if role == LINEAR_PLANT else role]
    code = f"import sys; sys.path.insert(0, {str(PACKAGE_ROOT)!r}); {entry.main_source()}"
    return [sys.executable, "-c", code, "--ros-args", "--params-file", str(params_file),
            "-r", f"__ns:={namespace}", *extra]


class ProcessesRun(GraphRun):
    """One process per node; this one records and watches (see the module docstring)."""

    def __init__(self, plan: RunPlan, params_file: Path, bag_path: Path,
                 progress: Progress | None = None, timeout_s: float = 3600.0,
                 watchdog_s: float = WATCHDOG_S) -> None:
        super().__init__(plan, params_file, bag_path, progress, timeout_s, watchdog_s)
        self.commands = {f"{ns}/{role}": node_command(role, params_file, ns)
                         for ns in plan.namespaces for role in plan.roles}
        self.start_services = [f"{ns}/plant/start" for ns in plan.namespaces]
        if plan.shared_clock:
            self.commands["/clock"] = node_command("clock", params_file, "/")
            self.start_services.append("/clock/start")
        if plan.linear_twin:
            self.start_services.append(f"{plan.namespace}/{LINEAR_PLANT}/start")
            remaps = [a for r in linear_remaps() for a in ("-r", r)]
            self.commands[f"{plan.namespace}/{LINEAR_PLANT}"] = node_command(
                LINEAR_PLANT, params_file, plan.namespace,
                ("-r", f"__node:={LINEAR_PLANT}", *remaps, "-p", "model:=linear",
                 "-p", "autostart:=false"))
        self.children: dict[str, subprocess.Popen] = {}
        self.clients: list[Any] = []
        self.node_counts: dict[str, dict[str, int]] = {}
        self.matched: set[str] = set()  # the nodes whose publishers have all their readers
        self.final_reports: set[str] = set()
        #: When each node last reported on /diagnostics (once a second while it runs).
        self.reported_wall_s: dict[str, float] = {}
        self.tick_wall: list[float] = []
        self.connected_at: float | None = None
        self.exited_at: dict[str, float] = {}  # when a plant was seen to have exited with 0
        self._next_look = 0.0

    def build(self) -> None:
        rclpy.init(args=["quad-ros"], context=self.context,
                   signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        # The node processes are this run's own: the plant's refusal of a running
        # graph (quad_ros.ros.domain.graph_on_domain) is not for them.
        env = {**os.environ, BRINGUP_VARIABLE: str(os.getpid())}
        for name, command in self.commands.items():
            self.children[name] = subprocess.Popen(command, stdin=subprocess.DEVNULL, env=env,
                                                   preexec_fn=die_with(os.getpid()))
        self.watcher = Node("bringup", context=self.context)
        self.watcher.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics,
                                         100)
        self.clients = [self.watcher.create_client(Trigger, name)
                        for name in self.start_services]
        self.recorder = Recorder(str(self.bag_path), list(self.plan.topics().items()),
                                 context=self.context)
        self.recorder.watch("/clock", lambda _data: self.tick_wall.append(time.perf_counter()))
        # The run's progress, from the stamps of what the recorder receives.
        latched = self.plan.latched_topics()
        for name in self.plan.topics():
            if name not in latched:
                self.recorder.watch(name, self.stamps_of(name, header_stamp_ns))
        self.executor = make_executor(self.context)
        self.executor.add_node(self.watcher)
        self.executor.add_node(self.recorder)

    def _on_diagnostics(self, msg: Any) -> None:
        now = time.perf_counter()
        for status in msg.status:
            self.reported_wall_s[status.name] = now
            counts = {}
            for item in status.values:
                try:
                    counts[item.key] = int(item.value)
                except ValueError:
                    pass
            self.node_counts[status.name] = counts
            if status.message == registry.FINAL_REPORT:
                self.final_reports.add(status.name)
            if any(item.key == registry.MATCHED_KEY and item.value == "yes"
                   for item in status.values):
                self.matched.add(status.name)

    def connected(self) -> bool:
        if graph_connected(self.watcher, self.plan) or not recorder_connected(
                self.recorder, self.plan) or not all(c.service_is_ready() for c in self.clients):
            return False
        # Seen from here the graph is whole; each node must also have matched its
        # own peers (discovery is per pair), or tick 0 would be offered again and
        # again. A node of the user's (--without) may never say so.
        self.connected_at = self.connected_at or time.perf_counter()
        return (set(self.commands) <= self.matched
                or time.perf_counter() - self.connected_at > MATCHED_WAIT_S)

    def dead_node(self, started: bool) -> str | None:
        # A plant that completed its scenario exits with 0 on its own: once its final
        # report or its final tick is in. Any other exit, or a plant's before that
        # (a signal, a crash), is a node death.
        for name, child in self.children.items():
            code = child.poll()
            if code is None:
                continue
            if code != 0 or not started or not name.endswith(PLANT_NAMES):
                return f"node {name} exited with code {code}"
            if name in self.final_reports or self.ticks.reached_ns >= self.plan.final_stamp_ns:
                continue
            # What it sent before it exited may still be on its way to this process.
            exited = self.exited_at.setdefault(name, time.perf_counter())
            if time.perf_counter() - exited > EXIT_GRACE_S:
                return (f"node {name} exited with code 0 at t = "
                        f"{max(self.ticks.reached_ns, 0) * 1e-9:.3f} s, before the "
                        f"scenario's end")
        return None

    def hung_nodes(self) -> set[str]:
        # A node stopped (SIGSTOP) or stuck in a call no longer reports; one that
        # waits for its inputs still does. A stopped node can also hold up what
        # others receive through shared memory, so this comes before the outputs.
        now = time.perf_counter()
        return {name for name, last in self.reported_wall_s.items()
                if now - last > HUNG_AFTER_S and name not in self.final_reports}

    def start(self) -> None:
        for client in self.clients:
            client.call_async(Trigger.Request())

    def spin(self) -> None:
        self.executor.spin_once(timeout_sec=0.1)

    def looking(self) -> bool:
        # The recorder's deliveries come one per spin: look at the children and the
        # end condition at 50 Hz, not after every message.
        now = time.perf_counter()
        if now < self._next_look:
            return False
        self._next_look = now + 0.02
        return True

    def after_final_tick(self, timeout_s: float = 5.0) -> None:
        """Each plant, and each estimator, reports its counts once more when the
        scenario completes (:data:`quad_ros.ros.registry.FINAL_REPORT`): wait for those."""
        names = [f"{ns}/{role}" for ns in self.plan.namespaces
                 for role in ("plant", "estimator") if role in self.plan.roles]
        deadline = time.perf_counter() + timeout_s
        while not all(name in self.final_reports for name in names) and \
                time.perf_counter() < deadline:
            self.executor.spin_once(timeout_sec=0.05)

    def nodes_to_destroy(self) -> list[Any]:
        return [self.watcher, self.recorder]

    def after_bag(self, timeout_s: float = 10.0) -> None:
        """SIGTERM every node process, then wait; kill what does not stop. A running
        node ends its spin loop on it; one still importing, before its handlers
        exist, ends at once and quietly (SIGINT would print a traceback there)."""
        for child in self.children.values():
            if child.poll() is None:
                child.send_signal(signal.SIGTERM)
                child.send_signal(signal.SIGCONT)  # a stopped node (SIGSTOP) must see it too
        deadline = time.perf_counter() + timeout_s
        for child in self.children.values():
            try:
                child.wait(max(0.1, deadline - time.perf_counter()))
            except subprocess.TimeoutExpired:
                child.kill()
                child.wait()

    def collect(self, outcome: RunOutcome) -> None:
        outcome.sim_time_s = max(self.tick_stamp_ns(), 0) * 1e-9
        outcome.node_counts = self.node_counts
        outcome.tick_wall_s = self.tick_wall


def run_processes(plan: RunPlan, params_file: Path, bag_path: Path,
                  progress: Progress | None = None, timeout_s: float = 3600.0,
                  watchdog_s: float = WATCHDOG_S) -> RunOutcome:
    """Each node its own OS process; this process records and watches."""
    return ProcessesRun(plan, params_file, bag_path, progress, timeout_s, watchdog_s).execute()
