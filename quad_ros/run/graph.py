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

"""Bringup: start every node of a scenario, run it to the end, shut down cleanly.

Launch is not available from PyPI, so this is plain Python. One process holds
every node by default; with ``processes=True`` each node is its own OS process
started with ``--ros-args --params-file``, and this process keeps the recorder
and watches the run. Either way every node reads the run's ``params.yaml``,
written first: the profile, the scenario overlay, the seed and the resolved
duration, in one file.

In one process the nodes deliver to each other through a local bus
(``transport="bus"``, :mod:`quad_ros.ros.bus`), or through the middleware
like any rclpy nodes on one executor (``transport="rclpy"``, as ros2/demos'
``composed`` example does); both give the same bag.

What a run starts and records is derived from :mod:`quad_ros.ros.registry`. Roles
left out (``without``) are expected from outside: a user's own node on the
same topics takes the place of a built-in one.

The plant is started once the graph is connected (every node's subscriptions
see their publishers); the plant's tick timeout covers any message still lost
after that. A watchdog ends a run that makes no progress for ``watchdog_s``
with the name of the node that did not answer.
"""

from __future__ import annotations

import gc
import os
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import rclpy
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from std_srvs.srv import Trigger

from quad_ros import signals
from quad_ros.core.params.getters import ParameterError
from quad_ros.nodes.base import release_time_source_clock
from quad_ros.nodes.recorder import Recorder
from quad_ros.ros import registry
from quad_ros.ros.bus import LocalBus
from quad_ros.ros.discovery import use_discovery_profile
from quad_ros.ros.domain import DomainBusy, DomainClaim, domain_id, foreign_plants
from quad_ros.ros.executor import make_executor
from quad_ros.run.folder import prepare_output_folder
from quad_ros.run import TRANSPORTS, WATCHDOG_S
from quad_ros.run.plan import (LINEAR_PLANT, RunPlan, linear_remaps,
                               write_parameter_file)
from quad_ros.signals import die_with


#: The folder holding this ``quad_ros`` package: node processes import the same code.
PACKAGE_ROOT = Path(__file__).resolve().parent.parent

#: Wall seconds the bringup waits, once the graph is connected, for every node to
#: say its publishers have their readers (``--processes``).
MATCHED_WAIT_S = 5.0
#: Bus deliveries between two turns of the executor (a lockstep tick is ~25).
DRAIN_LIMIT = 1000
#: Executor events served at each turn: at least, and at most while messages come.
MIN_SPINS, MAX_SPINS = 3, 1000


@dataclass
class RunOutcome:
    """How a run ended."""

    sim_time_s: float
    wall_time_s: float
    interrupted: bool = False
    #: Why the run ended before the scenario did (a watchdog, a node that died), or None.
    ended: str | None = None
    #: The signal that interrupted it (SIGINT or SIGTERM), if one did.
    signal: int | None = None
    message_counts: dict[str, int] = field(default_factory=dict)
    #: Each node's counts (``/diagnostics``), by fully qualified node name.
    node_counts: dict[str, dict[str, int]] = field(default_factory=dict)
    #: Wall time (perf_counter, s) at which each tick went out: the lockstep rounds.
    tick_wall_s: list[float] = field(default_factory=list)
    #: In one process with ``timed_bus``: wall seconds in each bus callback.
    callback_time_s: dict[str, float] = field(default_factory=dict)

    @property
    def rejected_commands(self) -> int:
        """Commands the plants dropped or refused: invalid, for another tick, repeated."""
        return sum(counts.get(key, 0) for name, counts in self.node_counts.items()
                   if name.endswith(("/plant", f"/{LINEAR_PLANT}"))
                   for key in ("commands_invalid", "commands_stale", "commands_duplicate"))


class Progress:
    """One status line, refreshed about once a second: sim time and real-time factor."""

    def __init__(self, plan: RunPlan, stream=sys.stderr, enabled: bool = True) -> None:
        self.plan, self.stream, self.enabled = plan, stream, enabled
        self.started = time.perf_counter()
        self.last = 0.0

    def update(self, sim_time_s: float, force: bool = False) -> None:
        now = time.perf_counter()
        if not self.enabled or (not force and now - self.last < 1.0):
            return
        self.last = now
        wall = now - self.started
        rtf = sim_time_s / wall if wall > 0 else 0.0
        self.stream.write(f"\r{self.plan.scenario}: t = {sim_time_s:7.2f} / "
                          f"{self.plan.duration_s:.2f} s, real-time factor {rtf:6.1f}")
        self.stream.flush()

    def done(self) -> None:
        if self.enabled:
            self.stream.write("\n")
            self.stream.flush()


def expected_endpoints(plan: RunPlan) -> dict[str, tuple[int, int]]:
    """Topic -> (publishers, subscriptions) the started nodes bring, from the registry
    (the recorder's are not counted)."""
    table: dict[str, list[int]] = {}
    for namespace in plan.namespaces:
        for role in plan.roles:
            values = plan.values(role)
            entry = registry.NODES[role]
            for endpoint in entry.publications(values):
                table.setdefault(endpoint.resolve(namespace), [0, 0])[0] += 1
            for endpoint in entry.subscriptions(values):
                table.setdefault(endpoint.resolve(namespace), [0, 0])[1] += 1
    if plan.shared_clock:
        table.setdefault("/clock", [0, 0])[0] += 1
        for namespace in plan.namespaces:
            table.setdefault(f"{namespace}/rotor_cmd", [0, 0])[1] += 1
    if plan.linear_twin:
        table[f"{plan.namespace}/rotor_cmd"][1] += 1
    # /clock from several plants of one vehicle is one publisher per vehicle.
    if "/clock" in table and not plan.shared_clock:
        table["/clock"][0] = 1
    return {topic: (pubs, subs) for topic, (pubs, subs) in table.items()}


def graph_connected(node: Any, plan: RunPlan) -> list[str]:
    """What is still missing before the plant may start, as seen by ``node``: every
    endpoint the started nodes bring, and a publisher for every topic a left-out
    node is to publish (empty when connected)."""
    missing = []
    for topic, (pubs, subs) in expected_endpoints(plan).items():
        if node.count_publishers(topic) < max(pubs, 1 if subs else 0):
            missing.append(f"a publisher of {topic}")
        elif node.count_subscribers(topic) < subs:
            missing.append(f"{subs} subscriptions of {topic}")
    return missing


def publishers_matched(nodes: list[Any]) -> bool:
    """Every publisher of these nodes has matched every subscription they make on its
    topic: a volatile stream loses what it sends before its reader matched, and
    matching is seen by each side at its own moment."""
    wanted: dict[str, int] = {}
    for node in nodes:
        for subscription in node.subscriptions:
            wanted[subscription.topic_name] = wanted.get(subscription.topic_name, 0) + 1
    return all(publisher.get_subscription_count() >= wanted.get(publisher.topic_name, 0)
               for node in nodes for publisher in node.publishers)


def recorder_connected(recorder: Any, plan: RunPlan) -> bool:
    """The recorder subscribes to every topic, each subscription has its publisher,
    and each latched message (published once, at start-up) is in the bag: a short
    run could otherwise end before the middleware has delivered it."""
    wanted = plan.topics()
    received = recorder.received_counts
    return set(recorder.recorded_topics) >= set(wanted) and all(
        sub.get_publisher_count() > 0 for name, sub in recorder.subscriptions_by_topic.items()
        if name in wanted) and all(received.get(name, 0) > 0 for name in plan.latched_topics())


def run_in_process(plan: RunPlan, params_file: Path, bag_path: Path,
                   progress: Progress | None = None, timeout_s: float = 3600.0,
                   timed_bus: bool = False, transport: str = "bus",
                   watchdog_s: float = WATCHDOG_S) -> RunOutcome:
    """Every node in this process, on one executor: through a local bus
    (``transport="bus"``) or the middleware (``"rclpy"``). Runs until the scenario
    ends, the watchdog fires, or a signal."""
    if transport not in TRANSPORTS:
        raise ParameterError(f"transport must be one of {', '.join(TRANSPORTS)}, got {transport}")
    context = rclpy.Context()
    rclpy.init(args=["quad-ros", "--ros-args", "--params-file", str(params_file)], context=context,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    bus = LocalBus(timed=timed_bus) if transport == "bus" else None
    nodes: list[Any] = []
    recorder = executor = plant = None
    plants: list[Any] = []
    named: dict[str, Any] = {}
    outcome = RunOutcome(0.0, 0.0)
    started = time.perf_counter()
    try:
        for ns in plan.namespaces:
            for role in plan.roles:
                nodes.append(registry.NODES[role].node_factory()(context=context, namespace=ns, bus=bus))
                if role == "plant":
                    plants.append(nodes[-1])
        plant = plants[0]
        twin = clock = None
        if plan.shared_clock:
            clock = registry.NODES["clock"].node_factory()(context=context, bus=bus)
            nodes.append(clock)
        if plan.linear_twin:
            twin = registry.NODES["plant"].node_factory()(
                context=context, namespace=plan.namespace, node_name=LINEAR_PLANT, bus=bus,
                cli_args=["--ros-args", *[a for r in linear_remaps() for a in ("-r", r)]],
                parameter_overrides=[Parameter("model", value="linear"),
                                     Parameter("autostart", value=False)])
            nodes.append(twin)
        named = {node.get_fully_qualified_name(): node for node in nodes}
        topics = plan.topics()
        latched = plan.latched_topics()
        if bus is not None:
            recorder = Recorder(str(bag_path), list(latched.items()), context=context)
            release_time_source_clock(recorder)  # every recorded stream carries its stamp
            recorder.record_bus(bus, {n: k for n, k in topics.items() if n not in latched})
        else:
            recorder = Recorder(str(bag_path), list(topics.items()), context=context)
        executor = make_executor(context)
        for node in [*nodes, recorder]:
            executor.add_node(node)
        deadline = time.perf_counter() + watchdog_s
        while not (recorder_connected(recorder, plan)
                   and (bus is not None or (not graph_connected(recorder, plan)
                                            and publishers_matched([*nodes, recorder])))):
            executor.spin_once(timeout_sec=0.01)
            signals.check()
            _refuse_foreign_plants(recorder, plan)
            if time.perf_counter() > deadline:
                missing = graph_connected(recorder, plan)
                outcome.ended = f"the graph did not connect within {watchdog_s:g} s: " \
                                f"missing {', '.join(missing) or 'recorder subscriptions'}"
                return outcome
        # Everything built so far lives as long as the run: keep the garbage
        # collector from walking it again and again (about a third of the run).
        gc.collect()
        gc.freeze()
        started = time.perf_counter()
        for vehicle in [*([twin] if twin else []), *plants]:
            vehicle.start()
        if clock is not None:
            clock.start()
        progress = progress or Progress(plan, enabled=False)
        end = time.perf_counter() + timeout_s
        final_ns = plan.final_stamp_ns
        per_tick = plan.final_topics()
        latest = recorder.latest_stamps_ns
        last_tick, last_progress = -1, time.perf_counter()
        while not all(latest.get(name, -1) >= final_ns for name in per_tick):
            # Lockstep runs inside drain(); the executor serves timers (real time,
            # tick timeouts), parameter services and the middleware in between.
            if bus is not None:
                delivered = bus.drain(limit=DRAIN_LIMIT)
                # One spin serves one event (a timer, a service, a matched event, a
                # message from the middleware). Serve a few, and go on while messages
                # come (with someone outside listening, each publish comes back to
                # this process's subscriptions too): or they pile up behind the bus.
                for spin in range(MAX_SPINS):
                    before = bus.from_middleware
                    executor.spin_once(timeout_sec=0.0 if delivered or bus.queue else 0.002)
                    if spin + 1 >= MIN_SPINS and bus.from_middleware == before:
                        break
            else:
                executor.spin_once(timeout_sec=0.002)
            signals.check()
            if not context.ok():
                raise ExternalShutdownException()
            if recorder.stopped:  # a full disk: the bag is closed with what fit
                outcome.ended = f"the recorder stopped: {recorder.stopped}"
                break
            now = time.perf_counter()
            if plant.tick != last_tick:
                last_tick, last_progress = plant.tick, now
                progress.update(plant.plant.time_s)
            elif now - last_progress > watchdog_s:
                outcome.ended = (f"no progress for {watchdog_s:g} s at t = "
                                 f"{plant.time_ns() * 1e-9:.3f} s: node "
                                 f"{plan.silent_node(latest, plant.time_ns())} did not answer")
                break
            if now > end:
                outcome.ended = f"the run did not finish within {timeout_s:.0f} s"
                break
        progress.update(plant.plant.time_s, force=True)
        progress.done()
    except (KeyboardInterrupt, ExternalShutdownException) as error:
        outcome.interrupted = True
        outcome.signal = getattr(error, "signum", signal.SIGINT)
    finally:
        outcome.wall_time_s = time.perf_counter() - started
        _shut_down(recorder, executor, [*nodes, recorder], context)
    outcome.sim_time_s = plant.plant.time_s if plant else 0.0
    if recorder is not None and recorder.stopped and not outcome.ended:  # in the final close
        outcome.ended = f"the recorder stopped: {recorder.stopped}"
    outcome.message_counts = recorder.message_counts if recorder else {}
    outcome.node_counts = {name: dict(node.counts) for name, node in named.items()}
    outcome.tick_wall_s = list(plant.tick_wall_s) if plant else []
    outcome.callback_time_s = dict(bus.callback_time_s or {}) if bus is not None else {}
    return outcome


def _shut_down(recorder: Any, executor: Any, nodes: list[Any], context: Any,
               after_bag: Callable[[], None] | None = None) -> None:
    """End a run, whatever stopped it: the bag is closed first, so nothing recorded
    is lost, then ``after_bag`` (the node processes), the executor and the nodes
    (``None`` entries are what was never made). A second signal meanwhile is
    ignored: the bag must be left readable."""
    previous = {s: signal.signal(s, signal.SIG_IGN) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        if recorder is not None:
            recorder.close()
        if after_bag is not None:
            after_bag()
        if executor is not None:
            executor.shutdown(timeout_sec=0)
        for node in nodes:
            if node is not None:
                node.destroy_node()
        rclpy.try_shutdown(context=context)
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


def node_command(role: str, params_file: Path, namespace: str,
                 extra: tuple[str, ...] = ()) -> list[str]:
    """The command line of one node process (the same entry as ``ros2 run quad_ros <role>``)."""
    entry = registry.NODES["plant" if role == LINEAR_PLANT else role]
    code = f"import sys; sys.path.insert(0, {str(PACKAGE_ROOT)!r}); {entry.main_source()}"
    return [sys.executable, "-c", code, "--ros-args", "--params-file", str(params_file),
            "-r", f"__ns:={namespace}", *extra]


def run_processes(plan: RunPlan, params_file: Path, bag_path: Path,
                  progress: Progress | None = None, timeout_s: float = 3600.0,
                  watchdog_s: float = WATCHDOG_S) -> RunOutcome:
    """Each node its own OS process; this process records and watches."""
    commands = {f"{ns}/{role}": node_command(role, params_file, ns)
                for ns in plan.namespaces for role in plan.roles}
    start_services = [f"{ns}/plant/start" for ns in plan.namespaces]
    if plan.shared_clock:
        commands["/clock"] = node_command("clock", params_file, "/")
        start_services.append("/clock/start")
    if plan.linear_twin:
        start_services.append(f"{plan.namespace}/{LINEAR_PLANT}/start")
        remaps = [a for r in linear_remaps() for a in ("-r", r)]
        commands[f"{plan.namespace}/{LINEAR_PLANT}"] = node_command(
            LINEAR_PLANT, params_file, plan.namespace,
            ("-r", f"__node:={LINEAR_PLANT}", *remaps, "-p", "model:=linear",
             "-p", "autostart:=false"))
    children: dict[str, subprocess.Popen] = {}
    context = rclpy.Context()
    rclpy.init(args=["quad-ros"], context=context,
               signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    watcher = recorder = executor = None
    outcome = RunOutcome(0.0, 0.0)
    started = time.perf_counter()
    latest: dict[str, int] = {}
    tick_wall: list[float] = []
    node_counts: dict[str, dict[str, int]] = {}
    matched: set[str] = set()  # the nodes whose publishers have all their readers
    final_reports: set[str] = set()
    try:
        for name, command in commands.items():
            children[name] = subprocess.Popen(command, stdin=subprocess.DEVNULL,
                                              preexec_fn=die_with(os.getpid()))
        watcher = Node("bringup", context=context)

        def on_diagnostics(msg: Any) -> None:
            for status in msg.status:
                counts = {}
                for item in status.values:
                    try:
                        counts[item.key] = int(item.value)
                    except ValueError:
                        pass
                node_counts[status.name] = counts
                if status.message == registry.FINAL_REPORT:
                    final_reports.add(status.name)
                if any(item.key == registry.MATCHED_KEY and item.value == "yes"
                       for item in status.values):
                    matched.add(status.name)

        watcher.create_subscription(DiagnosticArray, "/diagnostics", on_diagnostics, 100)
        clients = [watcher.create_client(Trigger, name) for name in start_services]
        recorder = Recorder(str(bag_path), list(plan.topics().items()), context=context)
        recorder.watch("/clock", lambda _data: tick_wall.append(time.perf_counter()))
        latest = recorder.latest_stamps_ns
        executor = make_executor(context)
        executor.add_node(watcher)
        executor.add_node(recorder)
        deadline = time.perf_counter() + watchdog_s
        connected_at = None
        while True:
            missing = graph_connected(watcher, plan)
            connected = (not missing and recorder_connected(recorder, plan)
                         and all(client.service_is_ready() for client in clients))
            if connected:
                # Seen from here the graph is whole; each node must also have matched
                # its own peers (discovery is per pair), or tick 0 would be offered
                # again and again. A node of the user's (--without) may never say so.
                connected_at = connected_at or time.perf_counter()
                if (set(commands) <= matched
                        or time.perf_counter() - connected_at > MATCHED_WAIT_S):
                    break
            executor.spin_once(timeout_sec=0.05)
            signals.check()
            _refuse_foreign_plants(watcher, plan)
            outcome.ended = _dead_child(children)
            if outcome.ended:
                return outcome
            if time.perf_counter() > deadline:
                outcome.ended = (f"the graph did not connect within {watchdog_s:g} s: missing "
                                 f"{', '.join(missing) or 'the recorder subscriptions'}")
                return outcome
        started = time.perf_counter()
        for client in clients:
            client.call_async(Trigger.Request())
        progress = progress or Progress(plan, enabled=False)
        end = time.perf_counter() + timeout_s
        final_ns = plan.final_stamp_ns
        per_tick = plan.final_topics()
        truth = f"{plan.namespace}/ground_truth/odom"
        plant_name = f"{plan.namespace}/plant"
        next_check, last_stamp, last_progress = 0.0, -1, time.perf_counter()
        while True:
            executor.spin_once(timeout_sec=0.1)
            signals.check()
            # The recorder's deliveries come one per spin: look at the children and
            # the end condition at 50 Hz, not after every message.
            now = time.perf_counter()
            if now < next_check:
                continue
            next_check = now + 0.02
            if all(latest.get(name, -1) >= final_ns for name in per_tick):
                break
            if recorder.stopped:  # a full disk: the bag is closed with what fit
                outcome.ended = f"the recorder stopped: {recorder.stopped}"
                break
            stamp = latest.get(truth, -1)
            progress.update(max(stamp, 0) * 1e-9)
            if stamp != last_stamp:
                last_stamp, last_progress = stamp, now
            elif now - last_progress > watchdog_s:
                outcome.ended = (f"no progress for {watchdog_s:g} s at t = {stamp * 1e-9:.3f} s: "
                                 f"node {plan.silent_node(latest, stamp)} did not answer")
                break
            outcome.ended = _dead_child(children, finished={plant_name} if stamp >= 0 else set())
            if outcome.ended:
                break
            if now > end:
                outcome.ended = f"the run did not finish within {timeout_s:.0f} s"
                break
        progress.update(max(latest.get(truth, 0), 0) * 1e-9, force=True)
        progress.done()
        _wait_for_final_counts(executor, final_reports, plan)
    except (KeyboardInterrupt, ExternalShutdownException) as error:
        outcome.interrupted = True
        outcome.signal = getattr(error, "signum", signal.SIGINT)
    finally:
        outcome.wall_time_s = time.perf_counter() - started
        _shut_down(recorder, executor, [watcher, recorder], context,
                   after_bag=lambda: _stop_children(children))
    outcome.sim_time_s = max(latest.get(f"{plan.namespace}/ground_truth/odom", 0), 0) * 1e-9
    if recorder is not None and recorder.stopped and not outcome.ended:  # in the final close
        outcome.ended = f"the recorder stopped: {recorder.stopped}"
    outcome.message_counts = recorder.message_counts if recorder else {}
    outcome.node_counts = node_counts
    outcome.tick_wall_s = tick_wall
    return outcome


def _refuse_foreign_plants(node: Any, plan: RunPlan) -> None:
    """Raise :class:`~quad_ros.ros.domain.DomainBusy` when ``node`` sees a plant of
    another graph (started by hand, or on another host) in this run's namespaces."""
    others = foreign_plants(node, plan.namespaces)
    if others:
        raise DomainBusy(
            f"another graph's {', '.join(others)} is on ROS domain {domain_id()}: its topics "
            f"would mix with this run's; stop it, or run on another domain "
            f"(ROS_DOMAIN_ID)")


def _wait_for_final_counts(executor: Any, final_reports: set[str], plan: RunPlan,
                           timeout_s: float = 5.0) -> None:
    """Each plant, and each estimator, reports its counts once more when the
    scenario completes (:data:`quad_ros.ros.registry.FINAL_REPORT`): wait for those."""
    names = [f"{ns}/{role}" for ns in plan.namespaces for role in ("plant", "estimator")
             if role in plan.roles]
    deadline = time.perf_counter() + timeout_s
    while not all(name in final_reports for name in names) and time.perf_counter() < deadline:
        executor.spin_once(timeout_sec=0.05)


def _dead_child(children: dict[str, subprocess.Popen], finished: set[str] = frozenset()) -> str | None:
    """Why the run must end because a node process exited, or ``None``. A plant that
    completed its scenario exits with 0 on its own."""
    for name, child in children.items():
        code = child.poll()
        if code is not None and not (code == 0 and name.endswith("plant") and finished):
            return f"node {name} exited with code {code}"
    return None


def _stop_children(children: dict[str, subprocess.Popen], timeout_s: float = 10.0) -> None:
    """SIGTERM every node process, then wait; kill what does not signals. A running
    node ends its spin loop on it; one still importing, before its handlers
    exist, ends at once and quietly (SIGINT would print a traceback there)."""
    for child in children.values():
        if child.poll() is None:
            child.send_signal(signal.SIGTERM)
    deadline = time.perf_counter() + timeout_s
    for child in children.values():
        try:
            child.wait(max(0.1, deadline - time.perf_counter()))
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()


def run(plan: RunPlan, out: Path, *, processes: bool = False, progress: bool = True,
        transport: str = "bus", watchdog_s: float = WATCHDOG_S) -> RunOutcome:
    """Claim the ROS domain, write ``params.yaml``, run the graph, and leave the bag
    in ``out/bag``.

    Raises :class:`~quad_ros.ros.domain.DomainBusy` when another run holds the domain,
    :class:`~quad_ros.run.folder.OutputFolderError` when ``out`` cannot take the
    run: both before anything is written.
    """
    use_discovery_profile()  # this process's participant and the nodes'

    # Signals are raised between two spins, never inside a callback (quad_ros.signals).
    with DomainClaim(), signals.deferred():
        prepare_output_folder(out)
        bag_path = out / "bag"
        params_file = write_parameter_file(plan, out / "params.yaml")
        shown = Progress(plan, enabled=progress)
        if processes:
            return run_processes(plan, params_file, bag_path, shown, watchdog_s=watchdog_s)
        return run_in_process(plan, params_file, bag_path, shown, transport=transport,
                              watchdog_s=watchdog_s)
