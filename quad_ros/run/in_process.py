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

"""Every node of the graph in this process, on one executor: through the local bus or rclpy.

``transport="bus"`` delivers between the nodes through the local bus
(:mod:`quad_ros.ros.bus`); ``transport="rclpy"`` through the middleware, as
ros2/demos' ``composed`` example puts nodes on one executor. Both give the
same bag.
"""

from __future__ import annotations

import gc
from operator import attrgetter
from pathlib import Path
from typing import Any

import rclpy
from rclpy.parameter import Parameter

from quad_ros.core.params.getters import ParameterError
from quad_ros.nodes.base import release_time_source_clock
from quad_ros.nodes.recorder import FOREIGN, Recorder
from quad_ros.ros import registry
from quad_ros.ros.bus import LocalBus
from quad_ros.ros.codecs import header_stamp_ns
from quad_ros.ros.executor import make_executor
from quad_ros.run import TRANSPORTS, WATCHDOG_S
from quad_ros.run.phases import (GraphRun, Progress, RunOutcome, graph_connected,
                                 publishers_matched, recorder_connected)
from quad_ros.run.plan import LINEAR_PLANT, RunPlan, linear_remaps

#: Bus deliveries between two turns of the executor (a lockstep tick is ~25).
DRAIN_LIMIT = 1000
#: Executor events served at each turn: at least, and at most while messages come.
MIN_SPINS, MAX_SPINS = 3, 1000


class InProcessRun(GraphRun):
    """The graph's nodes, and the recorder, in this process (see the module docstring)."""

    def __init__(self, plan: RunPlan, params_file: Path, bag_path: Path,
                 progress: Progress | None = None, timeout_s: float = 3600.0,
                 timed_bus: bool = False, transport: str = "bus",
                 watchdog_s: float = WATCHDOG_S) -> None:
        if transport not in TRANSPORTS:
            raise ParameterError(f"transport must be one of {', '.join(TRANSPORTS)}, "
                                 f"got {transport}")
        super().__init__(plan, params_file, bag_path, progress, timeout_s, watchdog_s)
        self.timed_bus = timed_bus
        self.transport = transport
        self.bus: LocalBus | None = None
        self.nodes: list[Any] = []
        self.named: dict[str, Any] = {}  # the nodes by fully qualified name
        self.plants: list[Any] = []
        self.twin: Any = None
        self.clock: Any = None

    def build(self) -> None:
        plan, context = self.plan, self.context
        rclpy.init(args=["quad-ros", "--ros-args", "--params-file", str(self.params_file)],
                   context=context, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
        bus = self.bus = LocalBus(timed=self.timed_bus) if self.transport == "bus" else None
        for ns in plan.namespaces:
            for role in plan.roles:
                self.nodes.append(registry.NODES[role].node_factory()(
                    context=context, namespace=ns, bus=bus))
                if role == "plant":
                    self.plants.append(self.nodes[-1])
        if plan.shared_clock:
            self.clock = registry.NODES["clock"].node_factory()(context=context, bus=bus)
            self.nodes.append(self.clock)
        if plan.linear_twin:
            self.twin = registry.NODES["plant"].node_factory()(
                context=context, namespace=plan.namespace, node_name=LINEAR_PLANT, bus=bus,
                cli_args=["--ros-args", *[a for r in linear_remaps() for a in ("-r", r)]],
                parameter_overrides=[Parameter("model", value="linear"),
                                     Parameter("autostart", value=False)])
            self.nodes.append(self.twin)
        self.named = {node.get_fully_qualified_name(): node for node in self.nodes}
        topics = plan.topics()
        latched = plan.latched_topics()
        if bus is not None:
            self.recorder = Recorder(str(self.bag_path), list(latched.items()), context=context)
            release_time_source_clock(self.recorder)  # every recorded stream carries its stamp
            self.recorder.record_bus(bus, {n: k for n, k in topics.items() if n not in latched})
        else:
            self.recorder = Recorder(str(self.bag_path), list(topics.items()), context=context)
        # The run's progress from the graph's own messages: through the bus every one
        # is this process's; through the middleware, what the recorder receives (so
        # too the topics of a node left out, which a user's node outside publishes).
        outside = self.plan.topics_of_roles(self.plan.without)
        for name in topics:
            if name in latched:
                continue
            if bus is not None and name not in outside:
                bus.subscribe(name, self.stamps_of(name, attrgetter("stamp_ns")))
            else:
                self.recorder.watch(name, self.stamps_of(name, header_stamp_ns))
        self.watcher = self.recorder
        self.recorder_name = self.recorder.get_fully_qualified_name()  # kept past its end
        self.executor = make_executor(context)
        for node in [*self.nodes, self.recorder]:
            self.executor.add_node(node)

    def connected(self) -> bool:
        # Through the bus every delivery in this process is certain once subscribed;
        # through the middleware each pair must also have matched.
        return recorder_connected(self.recorder, self.plan) and (
            self.bus is not None or (not graph_connected(self.recorder, self.plan)
                                     and publishers_matched([*self.nodes, self.recorder])))

    def spin_connecting(self) -> None:
        self.executor.spin_once(timeout_sec=0.01)

    def frozen(self) -> None:
        # Everything built so far lives as long as the run: keep the garbage
        # collector from walking it again and again (about a third of the run).
        gc.collect()
        gc.freeze()

    def start(self) -> None:
        for vehicle in [*([self.twin] if self.twin else []), *self.plants]:
            vehicle.start()
        if self.clock is not None:
            self.clock.start()

    def spin(self) -> None:
        # Lockstep runs inside drain(); the executor serves timers (real time, tick
        # timeouts), parameter services and the middleware in between.
        bus, executor = self.bus, self.executor
        if bus is None:
            executor.spin_once(timeout_sec=0.002)
            return
        delivered = bus.drain(limit=DRAIN_LIMIT)
        # One spin serves one event (a timer, a service, a matched event, a message
        # from the middleware). Serve a few, and go on while messages come (with
        # someone outside listening, each publish comes back to this process's
        # subscriptions too): or they pile up behind the bus.
        for spin in range(MAX_SPINS):
            before = bus.from_middleware
            executor.spin_once(timeout_sec=0.0 if delivered or bus.queue else 0.002)
            if spin + 1 >= MIN_SPINS and bus.from_middleware == before:
                break

    def nodes_to_destroy(self) -> list[Any]:
        return [*self.nodes, self.recorder]

    def collect(self, outcome: RunOutcome) -> None:
        plant = self.plants[0] if self.plants else None
        outcome.sim_time_s = plant.plant.time_s if plant else 0.0
        outcome.node_counts = {name: dict(node.counts) for name, node in self.named.items()}
        if self.recorder.foreign_counts:  # as the recorder of --processes reports them
            outcome.node_counts[self.recorder_name] = {
                f"{FOREIGN}:{topic}": count
                for topic, count in sorted(self.recorder.foreign_counts.items())}
        outcome.tick_wall_s = list(plant.tick_wall_s) if plant else []
        outcome.callback_time_s = dict(self.bus.callback_time_s or {}) if self.bus else {}


def run_in_process(plan: RunPlan, params_file: Path, bag_path: Path,
                   progress: Progress | None = None, timeout_s: float = 3600.0,
                   timed_bus: bool = False, transport: str = "bus",
                   watchdog_s: float = WATCHDOG_S) -> RunOutcome:
    """Every node in this process, on one executor: through a local bus
    (``transport="bus"``) or the middleware (``"rclpy"``). Runs until the scenario
    ends, the watchdog fires, or a signal."""
    return InProcessRun(plan, params_file, bag_path, progress, timeout_s, timed_bus, transport,
                        watchdog_s).execute()
