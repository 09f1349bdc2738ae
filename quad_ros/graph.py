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
every node by default (one events executor); with ``processes=True`` each node
is its own OS process started with ``--ros-args --params-file``, and this
process keeps a supervisor and the recorder. Either way every node reads the
run's ``params.yaml``, written first: the profile, the scenario overlay, the
seed and the resolved duration, in one file.

The plant waits to be started (``~/start``) until every subscription of the
graph is matched, so that no node misses tick 0.
"""

from __future__ import annotations

import gc
import signal
import subprocess
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

import yaml

from .core.params import (ParameterError, get_bool, get_float, get_str, get_vector,
                          load_run_parameters, node_parameters)
from .core.sensors import every_tick_measured
from .core.trajectory import trajectory_from_params

#: Every topic of one vehicle, relative to its namespace, with its type (SPEC §5).
TOPICS = {
    "/clock": "rosgraph_msgs/msg/Clock",
    "ground_truth/odom": "nav_msgs/msg/Odometry",
    "ground_truth/accel": "geometry_msgs/msg/AccelStamped",
    "wind": "geometry_msgs/msg/Vector3Stamped",
    "gps/fix": "sensor_msgs/msg/NavSatFix",
    "imu/data": "sensor_msgs/msg/Imu",
    "gyro/data": "sensor_msgs/msg/Imu",
    "estimate/odom": "nav_msgs/msg/Odometry",
    "reference": "trajectory_msgs/msg/MultiDOFJointTrajectory",
    "path": "nav_msgs/msg/Path",
    "rotor_cmd": "std_msgs/msg/Float64MultiArray",
}

#: Node role -> (module, class, entry function).
NODES = {
    "plant": ("quad_ros.nodes.plant", "PlantNode", "main"),
    "gps": ("quad_ros.nodes.sensors", "GpsNode", "gps_main"),
    "imu": ("quad_ros.nodes.sensors", "ImuNode", "imu_main"),
    "gyro": ("quad_ros.nodes.sensors", "GyroNode", "gyro_main"),
    "estimator": ("quad_ros.nodes.estimator", "EstimatorNode", "main"),
    "controller": ("quad_ros.nodes.controller", "ControllerNode", "main"),
    "reference": ("quad_ros.nodes.reference", "ReferenceNode", "main"),
    "clock": ("quad_ros.nodes.clock", "ClockNode", "main"),
}
ESTIMATION_ROLES = ("gps", "imu", "gyro", "estimator")

#: The folder holding this ``quad_ros`` package: node processes import the same code.
PACKAGE_ROOT = Path(__file__).resolve().parent.parent

#: The second plant of ``linear_vs_nonlinear``: same commands, linear model, own topics.
LINEAR_PLANT = "plant_linear"
LINEAR_REMAPS = ("/clock:=linear/clock", "ground_truth/odom:=linear/ground_truth/odom",
                 "ground_truth/accel:=linear/ground_truth/accel", "wind:=linear/wind")


@dataclass
class RunPlan:
    """What a run starts and for how long."""

    scenario: str
    seed: int
    sections: dict[str, dict[str, Any]]
    roles: list[str]
    duration_s: float
    control_period_s: float
    namespaces: list[str] = field(default_factory=lambda: ["/quad"])
    linear_twin: bool = False

    @property
    def namespace(self) -> str:
        """The first (with one vehicle, the only) vehicle namespace."""
        return self.namespaces[0]

    @property
    def shared_clock(self) -> bool:
        """Several vehicles share one clock node; one vehicle's plant is its own clock."""
        return len(self.namespaces) > 1

    @property
    def ticks(self) -> int:
        """Number of ticks published, tick 0 and the final one included."""
        return int(round(self.duration_s / self.control_period_s)) + 1

    def vehicle_topics(self, namespace: str) -> dict[str, str]:
        """Absolute topic name -> type of one vehicle (no ``/clock``)."""
        wanted = {name: kind for name, kind in TOPICS.items() if not name.startswith("/")}
        if "estimator" not in self.roles:
            for name in ("gps/fix", "imu/data", "gyro/data", "estimate/odom"):
                wanted.pop(name)
        if self.linear_twin:
            wanted["linear/ground_truth/odom"] = TOPICS["ground_truth/odom"]
        return {f"{namespace}/{name}": kind for name, kind in wanted.items()}

    def topics(self) -> dict[str, str]:
        """Absolute topic name -> type of everything this run publishes."""
        wanted = {"/clock": TOPICS["/clock"]}
        for namespace in self.namespaces:
            wanted.update(self.vehicle_topics(namespace))
        return wanted


def plan_run(scenario: str, *, seed: int | None = None, profile: str = "default",
             duration_s: float | None = None, realtime: bool = False,
             realtime_factor: float | None = None, vehicles: int = 1) -> RunPlan:
    """Resolve a scenario into parameters and nodes; raise ParameterError for bad input.

    With ``vehicles`` > 1 the vehicles are ``/quad1`` … ``/quadN``, each with its
    own nodes, starting ``vehicle_spacing_m`` apart along x and flying the path
    moved by as much, each with its own noise (run seed + 1000·(i − 1)), all on
    one shared clock.
    """
    if vehicles < 1:
        raise ParameterError(f"--vehicles must be at least 1, got {vehicles}")
    sections = load_run_parameters(scenario, profile)
    shared = sections.setdefault("/**", {})
    if seed is not None:
        shared["run_seed"] = seed
    plant = node_parameters(sections, "plant")
    reference = trajectory_from_params(node_parameters(sections, "reference"))
    if duration_s is None:
        duration_s = get_float(plant, "scenario.duration_s", minimum=0.0) or reference.duration_s
    if not duration_s > 0.0:
        raise ParameterError(f"--duration must be > 0, got {duration_s}")
    shared["scenario.duration_s"] = float(duration_s)
    plant_section = sections.setdefault("/**/plant", {})
    plant_section["autostart"] = False  # started by the bringup once the graph is connected
    if realtime:
        plant_section["lockstep"] = False
        if realtime_factor is not None:
            plant_section["realtime_factor"] = float(realtime_factor)
    feedback = get_str(node_parameters(sections, "controller"), "feedback")
    roles = ["plant", "controller", "reference"]
    if get_bool(plant, "scenario.estimator") or feedback == "estimate":
        roles[1:1] = list(ESTIMATION_ROLES)
    physics = get_float(plant, "physics_rate_hz", minimum=0.0, exclusive_minimum=True)
    control = get_float(plant, "control_rate_hz", minimum=0.0, exclusive_minimum=True)
    period = round(physics / control) / physics
    run_seed = int(node_parameters(sections, "plant")["run_seed"])
    namespaces = ["/quad"]
    if vehicles > 1:
        namespaces = [f"/quad{i}" for i in range(1, vehicles + 1)]
        spacing = get_float(plant, "vehicle_spacing_m", minimum=0.0)
        start = list(get_vector(plant, "initial_state", 12))
        offset = list(get_vector(node_parameters(sections, "reference"), "offset_m", 3))
        plant_section["clock"] = "follow"
        sections["/**/clock"] = {"vehicles": namespaces}
        for i, namespace in enumerate(namespaces):
            moved = list(start)
            moved[0] += i * spacing
            sections[f"{namespace}/**"] = {"initial_state": moved,
                                           "run_seed": run_seed + 1000 * i}
            sections[f"{namespace}/reference"] = {
                "offset_m": [offset[0] + i * spacing, offset[1], offset[2]]}
    return RunPlan(scenario=scenario, seed=run_seed, sections=sections, roles=roles,
                   duration_s=float(duration_s), control_period_s=period,
                   namespaces=namespaces, linear_twin=scenario == "linear_vs_nonlinear")


def unflatten(flat: dict[str, Any]) -> dict[str, Any]:
    """Dotted keys back into nested mappings, as a ROS parameter file nests them."""
    tree: dict[str, Any] = {}
    for key, value in flat.items():
        node = tree
        *parents, leaf = key.split(".")
        for part in parents:
            node = node.setdefault(part, {})
        node[leaf] = value
    return tree


def write_parameter_file(plan: RunPlan, path: Path) -> Path:
    """The run's parameters as one ROS parameter file (also ``params.yaml`` of the outputs)."""
    document = {pattern: {"ros__parameters": unflatten(values)}
                for pattern, values in plan.sections.items()}
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(f"# quad_ros run parameters: scenario {plan.scenario}, seed {plan.seed}\n"
                    + yaml.safe_dump(document, sort_keys=False))
    return path


# --- one process ----------------------------------------------------------------------


@dataclass
class RunOutcome:
    """How a run ended."""

    sim_time_s: float
    wall_time_s: float
    interrupted: bool = False
    message_counts: dict[str, int] = field(default_factory=dict)
    rejected_commands: int = 0
    #: Wall time (perf_counter, s) at which each tick went out: the lockstep rounds.
    tick_wall_s: list[float] = field(default_factory=list)
    #: In one process with ``timed_bus``: wall seconds in each bus callback.
    callback_time_s: dict[str, float] = field(default_factory=dict)


def _node_class(role: str):
    module, cls, _ = NODES[role]
    return getattr(__import__(module, fromlist=[cls]), cls)


def _all_matched(nodes) -> bool:
    """Every publisher of ours reaches every subscription of ours on its topic."""
    wanted: dict[str, int] = {}
    for node in nodes:
        for sub in node.subscriptions:
            wanted[sub.topic_name] = wanted.get(sub.topic_name, 0) + 1
    for node in nodes:
        for pub in node.publishers:
            if pub.get_subscription_count() < wanted.get(pub.topic_name, 0):
                return False
    return True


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


def run_in_process(plan: RunPlan, params_file: Path, bag_path: Path,
                   progress: Progress | None = None, timeout_s: float = 3600.0,
                   timed_bus: bool = False) -> RunOutcome:
    """Every node in this process, delivering to each other through a local bus
    (:mod:`quad_ros.nodes.intra`); the middleware carries the topics to anyone
    outside. Runs until the scenario ends or Ctrl-C."""
    import rclpy  # noqa: PLC0415
    from rclpy.executors import ExternalShutdownException  # noqa: PLC0415
    from rclpy.experimental import EventsExecutor  # noqa: PLC0415

    from .nodes.base import attach_clocks_to_bus  # noqa: PLC0415
    from .nodes.intra import LocalBus  # noqa: PLC0415
    from .nodes.recorder import Recorder  # noqa: PLC0415

    context = rclpy.Context()
    rclpy.init(args=["quad-ros", "--ros-args", "--params-file", str(params_file)], context=context)
    bus = LocalBus(timed=timed_bus)
    nodes: list[Any] = []
    recorder = None
    executor = None
    interrupted = False
    started = time.perf_counter()
    plant = None
    plants: list[Any] = []
    try:
        for ns in plan.namespaces:
            for role in plan.roles:
                nodes.append(_node_class(role)(context=context, namespace=ns, bus=bus))
                if role == "plant":
                    plants.append(nodes[-1])
        plant = plants[0]
        twin = None
        clock = None
        if plan.shared_clock:
            from .nodes.clock import ClockNode  # noqa: PLC0415
            clock = ClockNode(context=context, bus=bus)
            nodes.append(clock)
        ns = plan.namespace
        if plan.linear_twin:
            from rclpy.parameter import Parameter  # noqa: PLC0415
            twin = _node_class("plant")(
                context=context, namespace=ns, node_name=LINEAR_PLANT, bus=bus,
                cli_args=["--ros-args", *[a for r in LINEAR_REMAPS for a in ("-r", r)]],
                parameter_overrides=[Parameter("model", value="linear"),
                                     Parameter("autostart", value=False)])
            nodes.append(twin)
        topics = plan.topics()
        latched = {name: kind for name, kind in topics.items() if name.endswith("/path")}
        recorder = Recorder(str(bag_path), list(latched.items()), context=context)
        recorder.record_bus(bus, {n: k for n, k in topics.items() if n not in latched})
        attach_clocks_to_bus([*nodes, recorder], bus)
        executor = EventsExecutor(context=context)
        for node in [*nodes, recorder]:
            executor.add_node(node)
        deadline = time.perf_counter() + 30.0
        while not (set(recorder.recorded_topics) >= set(topics)
                   and _all_matched([*nodes, recorder])):
            executor.spin_once(timeout_sec=0.01)
            if time.perf_counter() > deadline:
                raise RuntimeError("the graph did not connect within 30 s")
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
        while not _drained(plants, recorder, plan):
            # Lockstep runs inside drain(); the executor serves timers (real time),
            # parameter services and the middleware in between.
            delivered = bus.drain(limit=5000)
            executor.spin_once(timeout_sec=0.0 if delivered else 0.002)
            if not rclpy.ok(context=context):
                raise ExternalShutdownException()
            progress.update(plant.plant.time_s)
            if time.perf_counter() > end:
                raise RuntimeError(f"the run did not finish within {timeout_s:.0f} s")
        progress.update(plant.plant.time_s, force=True)
        progress.done()
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupted = True
    finally:
        wall = time.perf_counter() - started
        _shut_down(recorder, executor, [*nodes, recorder], context)
    return RunOutcome(sim_time_s=plant.plant.time_s if plant else 0.0, wall_time_s=wall,
                      interrupted=interrupted,
                      message_counts=recorder.message_counts if recorder else {},
                      rejected_commands=sum(p.rejected_commands for p in plants),
                      tick_wall_s=list(plant.tick_wall_s) if plant else [],
                      callback_time_s=dict(bus.callback_time_s or {}))


def _shut_down(recorder: Any, executor: Any, nodes: list[Any], context: Any,
               after_bag: Callable[[], None] | None = None) -> None:
    """End a run, whatever stopped it: the bag is closed first, so nothing recorded
    is lost, then ``after_bag`` (the node processes), the executor and the nodes
    (``None`` entries are what was never made)."""
    import rclpy  # noqa: PLC0415

    if recorder is not None:
        recorder.close()
    if after_bag is not None:
        after_bag()
    if executor is not None:
        executor.shutdown()
    for node in nodes:
        if node is not None:
            node.destroy_node()
    rclpy.try_shutdown(context=context)


def _drained(plants, recorder, plan: RunPlan) -> bool:
    """The plants finished and the recorder holds the whole final tick (the answers too)."""
    if not all(plant.finished for plant in plants):
        return False
    counts = recorder.received_counts
    return all(counts.get(name, 0) >= plan.ticks for name in plan.topics() if name.endswith(
        ("/clock", "odom", "rotor_cmd", "reference")))


# --- one process per node --------------------------------------------------------------


def node_command(role: str, params_file: Path, namespace: str,
                 extra: tuple[str, ...] = ()) -> list[str]:
    """The command line of one node process (the same entry as ``ros2 run quad_ros <role>``)."""
    module, _, function = NODES["plant" if role == LINEAR_PLANT else role]
    code = (f"import sys; sys.path.insert(0, {str(PACKAGE_ROOT)!r}); "
            f"from {module} import {function}; sys.exit({function}())")
    return [sys.executable, "-c", code, "--ros-args", "--params-file", str(params_file),
            "-r", f"__ns:={namespace}", *extra]


def run_processes(plan: RunPlan, params_file: Path, bag_path: Path,
                  progress: Progress | None = None, timeout_s: float = 3600.0) -> RunOutcome:
    """Each node its own OS process; this process supervises and records."""
    import rclpy  # noqa: PLC0415
    from rclpy.executors import ExternalShutdownException  # noqa: PLC0415
    from rclpy.experimental import EventsExecutor  # noqa: PLC0415
    from rclpy.node import Node  # noqa: PLC0415
    from std_msgs.msg import Empty  # noqa: PLC0415

    from . import wire  # noqa: PLC0415

    from .nodes.base import STREAM_QOS  # noqa: PLC0415
    from .nodes.recorder import Recorder  # noqa: PLC0415

    commands = {f"{ns}/{role}": node_command(role, params_file, ns)
                for ns in plan.namespaces for role in plan.roles}
    start_topics = [f"{ns}/plant/start" for ns in plan.namespaces]
    if plan.shared_clock:
        commands["/clock"] = node_command("clock", params_file, "/")
        start_topics.append("/clock/start")
    if plan.linear_twin:
        start_topics.append(f"{plan.namespace}/{LINEAR_PLANT}/start")
        remaps = [a for r in LINEAR_REMAPS for a in ("-r", r)]
        commands[LINEAR_PLANT] = node_command(
            LINEAR_PLANT, params_file, plan.namespace,
            ("-r", f"__node:={LINEAR_PLANT}", *remaps, "-p", "model:=linear",
             "-p", "autostart:=false"))
    children: dict[str, subprocess.Popen] = {}
    context = rclpy.Context()
    rclpy.init(args=["quad-ros"], context=context)
    supervisor = recorder = executor = None
    interrupted = False
    started = time.perf_counter()
    latest = {"t": 0.0, "ticks": 0}
    tick_wall: list[float] = []
    try:
        for role, command in commands.items():
            children[role] = subprocess.Popen(command, stdin=subprocess.DEVNULL)
        supervisor = Node("bringup", context=context)
        start_pubs = [supervisor.create_publisher(Empty, topic, STREAM_QOS)
                      for topic in start_topics]

        def on_clock(data: bytes) -> None:
            latest["t"] = wire.CLOCK.decode(data).stamp_ns * 1e-9
            latest["ticks"] += 1
            tick_wall.append(time.perf_counter())

        recorder = Recorder(str(bag_path), list(plan.topics().items()), context=context)
        recorder.watch("/clock", on_clock)
        executor = EventsExecutor(context=context)
        executor.add_node(supervisor)
        executor.add_node(recorder)
        wanted = set(plan.topics())
        deadline = time.perf_counter() + 60.0
        while not (set(recorder.recorded_topics) >= wanted
                   and _graph_connected(supervisor, plan)
                   and all(p.get_subscription_count() >= 1 for p in start_pubs)):
            executor.spin_once(timeout_sec=0.05)
            _check_children(children)
            if time.perf_counter() > deadline:
                raise RuntimeError("the node processes did not connect within 60 s")
        # Endpoints are discovered; give the pairwise matching a moment to settle.
        settle = time.perf_counter() + 1.0
        while time.perf_counter() < settle:
            executor.spin_once(timeout_sec=0.05)
        started = time.perf_counter()
        for pub in start_pubs:
            pub.publish(Empty())
        progress = progress or Progress(plan, enabled=False)
        end = time.perf_counter() + timeout_s
        next_check = 0.0
        while True:
            executor.spin_once(timeout_sec=0.1)
            # The recorder's deliveries come one per spin: look at the children and
            # the end condition at 50 Hz, not after every message.
            now = time.perf_counter()
            if now < next_check:
                continue
            next_check = now + 0.02
            if _recorded_all(recorder, plan):
                break
            progress.update(latest["t"])
            _check_children(children)
            if now > end:
                raise RuntimeError(f"the run did not finish within {timeout_s:.0f} s")
        progress.update(latest["t"], force=True)
        progress.done()
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupted = True
    finally:
        wall = time.perf_counter() - started
        _shut_down(recorder, executor, [supervisor, recorder], context,
                   after_bag=lambda: _stop_children(children))
    return RunOutcome(sim_time_s=latest["t"], wall_time_s=wall, interrupted=interrupted,
                      message_counts=recorder.message_counts if recorder else {},
                      tick_wall_s=tick_wall)


def _expected_endpoints(plan: RunPlan) -> dict[str, tuple[int, int]]:
    """Topic -> (publishers, subscribers) the node processes bring, at least."""
    est = "estimator" in plan.roles
    # The controller subscribes to the one feedback topic it uses (none open loop).
    feedback = get_str(node_parameters(plan.sections, "controller"), "feedback")
    table: dict[str, tuple[int, int]] = {}
    for ns in plan.namespaces:
        table[f"{ns}/ground_truth/odom"] = (1, (3 if est else 0) + int(feedback == "ground_truth"))
        table[f"{ns}/rotor_cmd"] = (1, 1 + int(est) + int(plan.linear_twin)
                                    + int(plan.shared_clock))
        table[f"{ns}/reference"] = (1, 1)
        if est:
            table[f"{ns}/estimate/odom"] = (1, int(feedback == "estimate"))
            for topic in ("imu/data", "gyro/data", "gps/fix", "ground_truth/accel"):
                table[f"{ns}/{topic}"] = (1, 1)
    # /clock: each vehicle's reference; the estimator when a tick can come without
    # a measurement; the controller open loop; the plants on a shared clock.
    estimator = node_parameters(plan.sections, "estimator")
    rates = [get_float(estimator, f"{name}_rate_hz") for name in ("gps", "imu", "gyro")]
    tick_rate = 1.0 / plan.control_period_s
    per_vehicle = (1 + int(est and not every_tick_measured(rates, tick_rate))
                   + int(feedback == "open_loop") + int(plan.shared_clock))
    table["/clock"] = (1, len(plan.namespaces) * per_vehicle)
    return table


def _graph_connected(node, plan: RunPlan) -> bool:
    """Every endpoint the node processes bring is discovered (the recorder's too)."""
    for topic, (pubs, subs) in _expected_endpoints(plan).items():
        if node.count_publishers(topic) < pubs or node.count_subscribers(topic) < subs + 1:
            return False
    return True


def _recorded_all(recorder, plan: RunPlan) -> bool:
    """The recorder holds every vehicle's whole final tick, its answer included."""
    counts = recorder.received_counts
    names = [n for n in plan.topics() if n.endswith(("/clock", "odom", "rotor_cmd", "reference"))]
    return all(counts.get(name, 0) >= plan.ticks for name in names)


def _check_children(children: dict[str, subprocess.Popen]) -> None:
    for role, child in children.items():
        code = child.poll()
        if code is not None:
            raise RuntimeError(f"node '{role}' exited with code {code}")


def _stop_children(children: dict[str, subprocess.Popen], timeout_s: float = 10.0) -> None:
    """SIGINT every node process, then wait; kill what does not stop."""
    for child in children.values():
        if child.poll() is None:
            child.send_signal(signal.SIGINT)
    deadline = time.perf_counter() + timeout_s
    for child in children.values():
        try:
            child.wait(max(0.1, deadline - time.perf_counter()))
        except subprocess.TimeoutExpired:
            child.kill()
            child.wait()


def run(plan: RunPlan, out: Path, *, processes: bool = False,
        progress: bool = True) -> RunOutcome:
    """Write ``params.yaml``, run the graph, and leave the bag in ``out/bag``."""
    out.mkdir(parents=True, exist_ok=True)
    params_file = write_parameter_file(plan, out / "params.yaml")
    bag_path = out / "bag"
    if bag_path.exists():
        raise FileExistsError(f"{bag_path} exists already: choose another --out")
    runner: Callable[..., RunOutcome] = run_processes if processes else run_in_process
    return runner(plan, params_file, bag_path, Progress(plan, enabled=progress))


