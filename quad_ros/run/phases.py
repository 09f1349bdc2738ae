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

"""The four phases of a graph run, whatever carries its messages: connect, start, watch, collect.

:class:`GraphRun` is the template: it builds the graph, waits until it is
connected (every endpoint the registry says the started nodes bring, and the
recorder's), starts the plants, then watches the run until the final tick is
in the bag, a signal comes, the disk is full, a node dies, no tick completes
for ``watchdog_s`` (naming the node that did not answer) or the run overruns
its time; whatever ended it, the bag is closed first. Its two transports fill
in how the graph is built, served and taken down: every node in this process
(:mod:`quad_ros.run.in_process`) or one OS process per node
(:mod:`quad_ros.run.processes`).
"""

from __future__ import annotations

import signal
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import rclpy
from rclpy.executors import ExternalShutdownException

from quad_ros import signals
from quad_ros.nodes.recorder import Recorder
from quad_ros.ros import registry
from quad_ros.ros.domain import DomainBusy, domain_id, foreign_plants
from quad_ros.run import WATCHDOG_S
from quad_ros.run.plan import LINEAR_PLANT, RunPlan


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


def refuse_foreign_plants(node: Any, plan: RunPlan) -> None:
    """Raise :class:`~quad_ros.ros.domain.DomainBusy` when ``node`` sees a plant of
    another graph (started by hand, or on another host) in this run's namespaces."""
    others = foreign_plants(node, plan.namespaces)
    if others:
        raise DomainBusy(
            f"another graph's {', '.join(others)} is on ROS domain {domain_id()}: its topics "
            f"would mix with this run's; stop it, or run on another domain "
            f"(ROS_DOMAIN_ID)")


def shut_down(recorder: Any, executor: Any, nodes: list[Any], context: Any,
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


class GraphRun:
    """One run of the graph in its four phases (see the module docstring).

    A transport implements :meth:`build`, :meth:`connected`, :meth:`start`,
    :meth:`spin`, :meth:`tick_stamp_ns` and :meth:`collect`, and may add
    :meth:`spin_connecting`, :meth:`dead_node`, :meth:`looking`,
    :meth:`frozen` and :meth:`after_final_tick`. It sets :attr:`recorder`,
    :attr:`executor` and :attr:`watcher` (the node that looks at the graph) in
    :meth:`build`.
    """

    def __init__(self, plan: RunPlan, params_file: Path, bag_path: Path,
                 progress: Progress | None = None, timeout_s: float = 3600.0,
                 watchdog_s: float = WATCHDOG_S) -> None:
        self.plan, self.params_file, self.bag_path = plan, params_file, bag_path
        self.progress = progress or Progress(plan, enabled=False)
        self.timeout_s, self.watchdog_s = timeout_s, watchdog_s
        self.context = rclpy.Context()
        self.recorder: Recorder | None = None
        self.executor: Any = None
        self.watcher: Any = None

    # --- what a transport does -------------------------------------------------------

    def build(self) -> None:
        """Make the nodes (or their processes), the recorder and the executor."""
        raise NotImplementedError

    def connected(self) -> bool:
        """Whether the graph is connected enough for the plants to start."""
        raise NotImplementedError

    def missing(self) -> str:
        """What is still missing, for the line of a graph that does not connect."""
        return ", ".join(graph_connected(self.watcher, self.plan)) or "the recorder subscriptions"

    def spin_connecting(self) -> None:
        """Serve the graph while it connects."""
        self.executor.spin_once(timeout_sec=0.05)

    def dead_node(self, started: bool) -> str | None:
        """Why the run must end because a node is gone, or ``None``."""
        return None

    def frozen(self) -> None:
        """Once connected: what lives as long as the run is built."""

    def start(self) -> None:
        """Start the plants (and the shared clock)."""
        raise NotImplementedError

    def spin(self) -> None:
        """Serve the graph once while it runs."""
        raise NotImplementedError

    def looking(self) -> bool:
        """Whether to look at the end conditions after this spin (a transport whose
        spins come one per message looks less often)."""
        return True

    def tick_stamp_ns(self) -> int:
        """The stamp of the latest tick the run has reached, ns (−1 before tick 0)."""
        raise NotImplementedError

    def after_final_tick(self) -> None:
        """Once the final tick is in: what else the run waits for."""

    def nodes_to_destroy(self) -> list[Any]:
        """The nodes of this process, destroyed at the end."""
        return [self.recorder]

    def after_bag(self) -> None:
        """What ends once the bag is closed (the node processes)."""

    def collect(self, outcome: RunOutcome) -> None:
        """Fill in the run's figures from what it left (counts, tick times)."""

    # --- the template ---------------------------------------------------------------

    def execute(self) -> RunOutcome:
        """Run the phases; return how the run ended."""
        outcome = RunOutcome(0.0, 0.0)
        started = time.perf_counter()
        try:
            self.build()
            if not self._connect(outcome):
                return outcome
            self.frozen()
            started = time.perf_counter()
            self.start()
            self._watch(outcome)
            self.after_final_tick()
        except (KeyboardInterrupt, ExternalShutdownException) as error:
            outcome.interrupted = True
            outcome.signal = getattr(error, "signum", signal.SIGINT)
        finally:
            outcome.wall_time_s = time.perf_counter() - started
            shut_down(self.recorder, self.executor, self.nodes_to_destroy(), self.context,
                      after_bag=self.after_bag)
        if self.recorder is not None and self.recorder.stopped and not outcome.ended:
            outcome.ended = f"the recorder stopped: {self.recorder.stopped}"  # in the final close
        outcome.message_counts = self.recorder.message_counts if self.recorder else {}
        self.collect(outcome)
        return outcome

    def _connect(self, outcome: RunOutcome) -> bool:
        deadline = time.perf_counter() + self.watchdog_s
        while not self.connected():
            self.spin_connecting()
            signals.check()
            refuse_foreign_plants(self.watcher, self.plan)
            outcome.ended = self.dead_node(started=False)
            if outcome.ended:
                return False
            if time.perf_counter() > deadline:
                outcome.ended = (f"the graph did not connect within {self.watchdog_s:g} s: "
                                 f"missing {self.missing()}")
                return False
        return True

    def _watch(self, outcome: RunOutcome) -> None:
        plan, recorder = self.plan, self.recorder
        end = time.perf_counter() + self.timeout_s
        final_ns = plan.final_stamp_ns
        final_topics = plan.final_topics()
        latest = recorder.latest_stamps_ns
        last_stamp, last_progress = -1, time.perf_counter()
        while True:
            self.spin()
            signals.check()
            if not self.context.ok():
                raise ExternalShutdownException()
            if not self.looking():
                continue
            if all(latest.get(name, -1) >= final_ns for name in final_topics):
                break
            if recorder.stopped:  # a full disk: the bag is closed with what fit
                outcome.ended = f"the recorder stopped: {recorder.stopped}"
                break
            now = time.perf_counter()
            stamp = self.tick_stamp_ns()
            self.progress.update(max(stamp, 0) * 1e-9)
            if stamp != last_stamp:
                last_stamp, last_progress = stamp, now
            elif now - last_progress > self.watchdog_s:
                outcome.ended = (f"no progress for {self.watchdog_s:g} s at t = "
                                 f"{max(stamp, 0) * 1e-9:.3f} s: node "
                                 f"{plan.silent_node(latest, stamp)} did not answer")
                break
            outcome.ended = self.dead_node(started=stamp >= 0)
            if outcome.ended:
                break
            if now > end:
                outcome.ended = f"the run did not finish within {self.timeout_s:.0f} s"
                break
        self.progress.update(max(self.tick_stamp_ns(), 0) * 1e-9, force=True)
        self.progress.done()
