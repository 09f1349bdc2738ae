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

"""A lockstep run that only its own graph drives (docs/interface.md, "Time and lockstep").

An outside publisher (:class:`hostile.OutsiderProcess`, a process of its own) sends,
while a run flies, what would move a node off the graph's ticks or stand in
for a message of the graph: ``/clock`` ahead, ground truth ahead, a flood of
far-future setpoints, commands a tick ahead, an estimate and a setpoint for
the tick due. Each time the run completes as an
undisturbed one does, with the same messages on every topic at every tick
(deserialised and serialised again: one process per node differs from one
process in CDR padding only); the nodes count what they dropped per topic,
and the recorder leaves it out of the bag.

The run flies in this process, and a thread tells the outsider what to send,
stamped relative to the tick the run is at, at every few ticks until the
run ends.
"""

from __future__ import annotations

import shutil
import threading
import time
from pathlib import Path
from typing import Any, Callable

import pytest
from rosbags.rosbag2 import Reader

from quad_ros.bag.format import typestore
from quad_ros.run.in_process import InProcessRun
from quad_ros.run.phases import expected_endpoints
from quad_ros.run.plan import plan_run, write_parameter_file
from quad_ros.run.processes import ProcessesRun

from helpers import NS, subprocess_env, wait_for
from hostile import OutsiderProcess

SCENARIO, SEED, DURATION_S = "mission_noisy", 5, 8.0
TICK_NS = 10_000_000  # the control period of the default profile
#: Runs flown at most for one case (see :func:`disturbed_run`).
ATTEMPTS = 3
#: When the outsider begins, sim time.
FIRST_NS = 10 * TICK_NS
#: Watchdog of the disturbed runs, s: a run the outsider stalls ends with it.
WATCHDOG_S = 15.0


# --- runs -------------------------------------------------------------------------------


def canonical_messages(bag: Path) -> dict[str, dict[int, bytes]]:
    """Per topic, each message by its log time (the tick's stamp), deserialised and
    serialised again by rosbags (what the middleware carries between processes
    may differ in padding only); the first of each (a tick offered again, its
    command late on a busy machine, repeats its messages unchanged)."""
    store = typestore()
    found: dict[str, dict[int, bytes]] = {}
    with Reader(bag) as reader:
        for connection, log_time, raw in reader.messages():
            messages = found.setdefault(connection.topic, {})
            if log_time not in messages:
                msgtype = connection.msgtype
                messages[log_time] = bytes(store.serialize_cdr(
                    store.deserialize_cdr(bytes(raw), msgtype), msgtype))
    return found


def fly(folder: Path, processes: bool = False,
        while_flying: Callable[[Any, threading.Event], None] | None = None) -> Any:
    """Fly the scenario in this process (``processes``: one process per node, this one
    recording), with ``while_flying(run, ready)`` in a thread of its own meanwhile:
    the plant starts once the graph is connected and ``ready`` is set. Return the
    run's outcome."""
    plan = plan_run(SCENARIO, seed=SEED, duration_s=DURATION_S)
    params = write_parameter_file(plan, folder / "params.yaml")
    ready = threading.Event()
    if while_flying is None:
        ready.set()

    class Run(ProcessesRun if processes else InProcessRun):
        def connected(self) -> bool:
            return super().connected() and ready.is_set()

    run = Run(plan, params, folder / "bag", watchdog_s=WATCHDOG_S)
    helper = None
    if while_flying is not None:
        helper = threading.Thread(target=while_flying, args=(run, ready), daemon=True)
        helper.start()
    try:
        return run.execute()
    finally:
        if helper is not None:
            helper.join(timeout=60)


def readers_see(run: Any, topic: str, publishers: int) -> bool:
    """Whether every subscription of ``topic`` in this process (the recorder's, and in one
    process the nodes') has matched ``publishers`` publishers: discovery is per pair,
    and a reader drops what a writer it has not matched yet sends."""
    nodes = [run.recorder, *getattr(run, "nodes", [])]
    return all(subscription.get_publisher_count() >= publishers
               for node in nodes for subscription in node.subscriptions
               if subscription.topic_name == topic)


@pytest.fixture(scope="module")
def undisturbed(tmp_path_factory):
    """The run the disturbed ones must equal: in this process, nobody else publishing."""
    folder = tmp_path_factory.mktemp("undisturbed")
    outcome = fly(folder)
    assert outcome.ended is None and not outcome.interrupted
    return canonical_messages(folder / "bag")


def heard(outcome: Any) -> bool:
    """Whether a node or the recorder counted a message of the outsider."""
    return any(value for counts in outcome.node_counts.values() for key, value in counts.items()
               if key.startswith(("foreign_messages:", "off_tick_messages:")))


def disturbed_run(folder: Path, topics: dict[str, tuple[str, str]],
                  send: Callable[[OutsiderProcess, int], None], processes: bool = False,
                  every_ticks: int = 5) -> Any:
    """:func:`disturbed_run_once`, again (at most :data:`ATTEMPTS` in all) while the run
    completes and no message of the outsider reached the graph: between two processes
    of this host, Fast DDS has been seen to leave a pair matched on both sides silent
    for a whole run, and such a run says nothing."""
    for _ in range(ATTEMPTS):
        for item in folder.iterdir():
            shutil.rmtree(item) if item.is_dir() else item.unlink()
        outcome = disturbed_run_once(folder, topics, send, processes, every_ticks)
        if outcome.ended or heard(outcome):
            break
    return outcome


def disturbed_run_once(folder: Path, topics: dict[str, tuple[str, str]],
                       send: Callable[[OutsiderProcess, int], None], processes: bool,
                       every_ticks: int) -> Any:
    """Fly the scenario while an outsider process publishes on ``topics`` (name ->
    (recipe, QoS profile)): once the run is at tick ``t`` and the outsider's
    publishers have every reader the graph has, ``send(outsider, t)`` at every
    ``every_ticks`` ticks until the run ends. Returns the run's outcome."""
    sent = []

    def intrude(run: Any, ready: threading.Event) -> None:
        # Over UDP, as from another machine: a shared-memory port of this host left
        # locked by a killed process ("Failed init_port") swallows what is sent to it.
        outsider = OutsiderProcess(subprocess_env(FASTDDS_BUILTIN_TRANSPORTS="UDPv4"))
        first = -1
        try:
            outsider.join()
            for topic, (recipe, qos) in topics.items():
                outsider.advertise(topic, recipe, qos)  # there as the graph connects
            wait_for(lambda: run.recorder is not None, "the graph", timeout_s=120.0)
            for topic, (recipe, qos) in topics.items():
                if qos != "sensor_data":  # a best-effort writer meets best-effort readers only
                    # The subscriptions of the graph's nodes, and the recorder's, both ways.
                    readers = expected_endpoints(run.plan)[topic][1] + 1
                    outsider.wait_for_readers(topic, recipe, qos, readers)
                    wait_for(lambda: readers_see(run, topic, 2), f"the readers of {topic}",
                             timeout_s=60.0)
            ready.set()  # the plant may start
            # Once the graph has taken its first messages (before them, a writer of its
            # topic cannot be told from the graph's: quad_ros/ros/provenance.py).
            flying = run.tick_stamp_ns
            wait_for(lambda: flying() >= FIRST_NS, "the first ticks", timeout_s=120.0)
            sent_at, final_ns = -every_ticks, round(DURATION_S * 1e9)
            while (now := flying()) < final_ns and run.context.ok():
                tick = now // TICK_NS
                if tick >= sent_at + every_ticks:
                    sent_at, first = tick, first if first >= 0 else now
                    send(outsider, tick * TICK_NS)
                time.sleep(0.001)  # between two looks at the tick, not a wait for an event
        finally:
            ready.set()
            sent.append(outsider.close())
            print(f"the outsider sent {sent[-1]} messages from t = {first * 1e-9:.2f} s on")

    outcome = fly(folder, processes, intrude)
    assert sent and sent[0] > 0, "the run ended before the outsider sent anything"
    return outcome


def check_undisturbed(outcome: Any, folder: Path, undisturbed: dict) -> None:
    """The run completed as the undisturbed one: the same messages on every topic at
    every tick."""
    assert outcome.ended is None and not outcome.interrupted, outcome.ended
    got = canonical_messages(folder / "bag")
    assert set(got) == set(undisturbed)
    for topic, messages in undisturbed.items():
        assert got[topic] == messages, topic


def counted(outcome: Any, node: str, key: str) -> int:
    return outcome.node_counts[f"{NS}/{node}"].get(key, 0)


# --- /clock from someone else -----------------------------------------------------------


@pytest.mark.parametrize("processes", [False, True], ids=["one_process", "processes"])
def test_a_clock_stamped_ahead_moves_nothing(tmp_path, undisturbed, capfd, processes):
    """One ``/clock`` half a second ahead made the reference jump there and drop the
    real ticks: the run stalled until the watchdog. Only the plant's clock counts."""
    outcome = disturbed_run(tmp_path, {"/clock": ("clock", "default")},
                            lambda o, t: o.send("/clock", "clock", "default", t + 50 * TICK_NS),
                            processes)
    check_undisturbed(outcome, tmp_path, undisturbed)
    assert counted(outcome, "reference", "foreign_messages:/clock") > 0
    err = capfd.readouterr().err
    assert "/clock: not recording a message of" in err  # the recorder is in this process
    if not processes:  # one process per node: the middleware does not say which writer sent it
        assert "/clock: dropped a message of /intruder, not a publisher of this graph" in err


# --- streams of the graph from someone else ---------------------------------------------


def test_ground_truth_ahead_moves_no_sensor(tmp_path, undisturbed):
    """Two ground-truth messages 0.2 s ahead made the sensors measure that tick and
    drop the real ones."""
    topic = f"{NS}/ground_truth/odom"

    def send(outsider: OutsiderProcess, t: int) -> None:
        outsider.send(topic, "odometry", "default", t + 20 * TICK_NS, times=2)

    outcome = disturbed_run(tmp_path, {topic: ("odometry", "default")}, send)
    check_undisturbed(outcome, tmp_path, undisturbed)
    for sensor in ("gps", "imu", "gyro", "baro"):
        assert counted(outcome, sensor, f"foreign_messages:{topic}") > 0, sensor


@pytest.mark.parametrize("processes", [False, True], ids=["one_process", "processes"])
def test_a_flood_of_far_future_setpoints_evicts_nothing(tmp_path, undisturbed, processes):
    """300 setpoints for ticks far ahead filled the controller's pending table and
    pushed out the setpoint of the tick it waited for. Through the middleware the
    flood's sequence numbers, counting from 1, also pass the graph writer's: they
    must not be taken for its, then or when its count reaches theirs."""
    topic = f"{NS}/reference"

    def send(outsider: OutsiderProcess, t: int) -> None:
        for k in range(300):
            outsider.send(topic, "reference", "default", t + (1000 + k) * TICK_NS)

    outcome = disturbed_run(tmp_path, {topic: ("reference", "default")}, send, processes,
                            every_ticks=100)
    check_undisturbed(outcome, tmp_path, undisturbed)
    assert counted(outcome, "controller", f"foreign_messages:{topic}") > 0


def test_commands_a_tick_ahead_are_neither_flown_nor_predicted_with(tmp_path, undisturbed):
    """Well-formed commands for the next ticks: the estimator predicted with them
    (they came first) while the plant counted them stale, and the vehicle flew off."""
    topic = f"{NS}/rotor_cmd"

    def send(outsider: OutsiderProcess, t: int) -> None:
        for ahead in (1, 2, 3):
            outsider.send(topic, "command", "default", t + ahead * TICK_NS)

    outcome = disturbed_run(tmp_path, {topic: ("command", "default")}, send, every_ticks=1)
    check_undisturbed(outcome, tmp_path, undisturbed)
    assert counted(outcome, "plant", f"foreign_messages:{topic}") > 0
    assert counted(outcome, "estimator", f"foreign_messages:{topic}") > 0
    # The plant's count of the commands it dropped holds the outsider's (and nothing else).
    assert outcome.rejected_commands == counted(outcome, "plant", f"foreign_messages:{topic}")


@pytest.mark.parametrize("qos", ["default", "transient_local"])
def test_an_estimate_and_a_setpoint_for_the_tick_due_do_not_reach_the_law(
        tmp_path, undisturbed, qos):
    """``estimate/odom`` and ``reference`` stamped for the ticks just ahead: the first
    message of a stamp won, so the controller flew on the outsider's."""
    estimate, reference = f"{NS}/estimate/odom", f"{NS}/reference"

    def send(outsider: OutsiderProcess, t: int) -> None:
        for ahead in (1, 2):
            outsider.send(estimate, "odometry", qos, t + ahead * TICK_NS)
            outsider.send(reference, "reference", qos, t + ahead * TICK_NS)

    outcome = disturbed_run(
        tmp_path, {estimate: ("odometry", qos), reference: ("reference", qos)}, send,
        every_ticks=1)
    check_undisturbed(outcome, tmp_path, undisturbed)
    assert counted(outcome, "controller", f"foreign_messages:{estimate}") > 0
    assert counted(outcome, "controller", f"foreign_messages:{reference}") > 0
