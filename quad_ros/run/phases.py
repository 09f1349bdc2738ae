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
its time; whatever ended it, the bag is closed first, and a signal meanwhile
still ends the run with its exit code. How far the run has come is taken from
the plant's own ticks (:mod:`quad_ros.run.ticks`): messages from outside,
whatever their stamps, neither move it on nor end it, and another sim clock
appearing on the domain is said in one line. Its two transports fill in how
the graph is built, served and taken down: every node in this process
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
from quad_ros.run.ticks import TickWatch

#: Wall seconds between two looks for another graph's clock on the domain.
CLOCK_LOOK_S = 0.5
#: Wall seconds a graph has to connect, at least (``--watchdog`` when longer).
CONNECT_WAIT_S = 30.0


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


#: What rmw names an endpoint whose node discovery has not reported yet.
UNKNOWN_NODE = "_NODE_NAME_UNKNOWN_"


def other_clocks(node: Any, plan: RunPlan) -> list[str]:
    """The sim-time authorities on the domain besides this run's: publishers of
    ``/clock`` and of each vehicle's ground truth beyond the run's own, as
    ``node`` has discovered them (``"/intruder publishes /clock"``)."""
    expected = expected_endpoints(plan)
    found: dict[str, list[str]] = {}
    for topic in ["/clock", *(f"{ns}/ground_truth/odom" for ns in plan.namespaces)]:
        publishers = node.get_publishers_info_by_topic(topic)
        if len(publishers) <= expected.get(topic, (0, 0))[0]:
            continue
        names = sorted(f"{p.node_namespace.rstrip('/')}/{p.node_name}" for p in publishers)
        if any(UNKNOWN_NODE in name for name in names):
            continue  # discovery has the endpoint, not yet its node: named at the next look
        # One publisher under each of the run's own names is the run's; the rest, and a
        # second one under such a name (a plant on another host), are another graph's.
        for name in dict.fromkeys(names):
            if name in plan.clock_nodes():
                names.remove(name)
        for name in names:
            found.setdefault(name, []).append(topic)
    return [f"{name} publishes {', '.join(topics)}" for name, topics in sorted(found.items())]


def shut_down(recorder: Any, executor: Any, nodes: list[Any], context: Any,
              after_bag: Callable[[], None] | None = None) -> None:
    """End a run, whatever stopped it: the bag is closed first, so nothing recorded
    is lost, then ``after_bag`` (the node processes), the executor and the nodes
    (``None`` entries are what was never made). A signal meanwhile is noted, not
    raised (:func:`quad_ros.signals.deferred`): the bag must be left readable, and
    the run still ends with the signal's exit code."""
    with signals.deferred():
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
        #: The plant's ticks as this process receives them: its view of the run.
        self.ticks = TickWatch(f"{plan.namespace}/ground_truth/odom",
                               round(plan.control_period_s * 1e9))
        #: Whether the final tick came in, every output of it with it.
        self.completed = False
        self._told: set[str] = set()  # the other clocks said already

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
        """The stamp of the latest tick the run has reached, ns (−1 before tick 0): by
        default the latest the plant's ticks have come to (:attr:`ticks`), which
        the transport feeds with the stamps of the graph's messages."""
        return self.ticks.reached_ns

    def stamps_of(self, name: str, stamp_of: Callable[[Any], int | None]) -> Callable[[Any], None]:
        """A callback handing the stamp of each message on ``name`` (as ``stamp_of``
        reads it) to :attr:`ticks`."""
        on_stamp = self.ticks.on_stamp
        return lambda message: on_stamp(name, stamp_of(message))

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
            outcome.signal = getattr(error, "signum", signal.SIGINT)
        finally:
            outcome.wall_time_s = time.perf_counter() - started
            shut_down(self.recorder, self.executor, self.nodes_to_destroy(), self.context,
                      after_bag=self.after_bag)
            # A signal during the bag's closing is noted there: the run still ends with it.
            outcome.signal = outcome.signal or signals.requested()
            outcome.interrupted = outcome.signal is not None
        if self.recorder is not None and self.recorder.stopped and not outcome.ended:
            outcome.ended = f"the recorder stopped: {self.recorder.stopped}"  # in the final close
        outcome.message_counts = self.recorder.message_counts if self.recorder else {}
        self.collect(outcome)
        if outcome.signal is not None and not self.completed and not outcome.ended:
            outcome.ended = (f"stopped by {signal.Signals(outcome.signal).name} at t = "
                             f"{outcome.sim_time_s:.3f} s")
        return outcome

    def _connect(self, outcome: RunOutcome) -> bool:
        # A short watchdog is for the ticks: starting many processes on a busy machine
        # takes longer than a tick may.
        wait_s = max(self.watchdog_s, CONNECT_WAIT_S)
        deadline = time.perf_counter() + wait_s
        while not self.connected():
            self.spin_connecting()
            signals.check()
            refuse_foreign_plants(self.watcher, self.plan)
            outcome.ended = self.dead_node(started=False)
            if outcome.ended:
                return False
            if time.perf_counter() > deadline:
                outcome.ended = (f"the graph did not connect within {wait_s:g} s: "
                                 f"missing {self.missing()}")
                return False
        return True

    def hung_nodes(self) -> set[str]:
        """The nodes (fully qualified names) that have stopped running altogether, as
        far as the transport can tell."""
        return set()

    def silent_node(self) -> str:
        """The node that did not answer the tick the run has reached (see
        :mod:`quad_ros.run.ticks`): the first, in the round's order, that has stopped
        running (:meth:`hung_nodes`), else the first whose output is missing or was
        not sent again while the plant offered the tick again."""
        plan, ticks = self.plan, self.ticks
        hung = self.hung_nodes()
        for name in plan.node_names():
            if name in hung:
                return name
        stamp = max(ticks.reached_ns, 0)
        outputs = plan.tick_outputs(stamp)
        # If nothing after the plant answered the offers again (no node sends a tick
        # twice), go by the first sending only.
        again = any(ticks.answered(topic, stamp) for _, role, topic in outputs
                    if role not in ("plant", "clock"))
        return plan.silent_node(lambda topic: ticks.answered(topic, stamp, since_offers=again),
                                stamp)

    def _look_for_other_clocks(self) -> None:
        """Say once, in one line, that another graph's clock is on the domain: its
        ticks are not this run's (the run goes by its own plant's)."""
        others = [o for o in other_clocks(self.watcher, self.plan) if o not in self._told]
        if others:
            self._told.update(others)
            print(f"quad-ros: refused another sim clock on ROS domain {domain_id()}: "
                  f"{'; '.join(others)}; this run keeps to its own plant's ticks (give each "
                  f"graph its own ROS_DOMAIN_ID)", file=sys.stderr, flush=True)

    def _watch(self, outcome: RunOutcome) -> None:
        plan, recorder = self.plan, self.recorder
        end = time.perf_counter() + self.timeout_s
        final_ns = plan.final_stamp_ns
        final_topics = plan.final_topics()
        last_stamp, last_progress = -1, time.perf_counter()
        next_clock_look = 0.0
        while True:
            self.spin()
            signals.check()
            if not self.context.ok():
                raise ExternalShutdownException()
            if not self.looking():
                continue
            if self.ticks.complete(final_topics, final_ns):
                self.completed = True
                break
            if recorder.stopped:  # a full disk: the bag is closed with what fit
                outcome.ended = f"the recorder stopped: {recorder.stopped}"
                break
            now = time.perf_counter()
            if now >= next_clock_look:
                next_clock_look = now + CLOCK_LOOK_S
                self._look_for_other_clocks()
            stamp = self.tick_stamp_ns()
            self.progress.update(max(stamp, 0) * 1e-9)
            if stamp != last_stamp:
                last_stamp, last_progress = stamp, now
            elif now - last_progress > self.watchdog_s:
                outcome.ended = (f"no progress for {self.watchdog_s:g} s at t = "
                                 f"{max(stamp, 0) * 1e-9:.3f} s: node "
                                 f"{self.silent_node()} did not answer")
                break
            outcome.ended = self.dead_node(started=stamp >= 0)
            if outcome.ended:
                break
            if now > end:
                outcome.ended = f"the run did not finish within {self.timeout_s:.0f} s"
                break
        self.progress.update(max(self.tick_stamp_ns(), 0) * 1e-9, force=True)
        self.progress.done()
