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

"""What a run starts and for how long, resolved from a scenario without ROS."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from quad_ros.ros import registry
from quad_ros.core.params.getters import ParameterError, get_bool, get_float, get_str, get_vector
from quad_ros.core.params.files import load_run_parameters, merge_sections, node_parameters
from quad_ros.core.trajectory import trajectory_from_params


#: The second plant of ``linear_vs_nonlinear``: same commands, linear model, own topics.
LINEAR_PLANT = "plant_linear"
LINEAR_REMAPS = ("/clock:=linear/clock", "ground_truth/odom:=linear/ground_truth/odom",
                 "ground_truth/accel:=linear/ground_truth/accel", "wind:=linear/wind",
                 "ground_truth/touchdown:=linear/ground_truth/touchdown")

#: The per-tick topics in the order a lockstep round produces them: the first one
#: missing the stalled tick names the node that did not answer.
ROUND_ORDER = ("ground_truth/odom", "imu/data", "gyro/data", "/clock", "reference",
               "estimate/odom", "rotor_cmd")


#: Wall seconds without a new tick after which a run is ended (``--watchdog``).
WATCHDOG_S = 30.0
#: The in-process transports.
TRANSPORTS = ("bus", "rclpy")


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
    #: Roles of the vehicle graph left to the user's own nodes.
    without: tuple[str, ...] = ()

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

    @property
    def final_stamp_ns(self) -> int:
        """Stamp of the final tick, ns."""
        return int(round((self.ticks - 1) * self.control_period_s * 1e9))

    @property
    def graph_roles(self) -> list[str]:
        """Every role of a vehicle's graph: the ones started and the ones left out."""
        return [*self.roles, *self.without]

    def values(self, role: str) -> dict[str, Any]:
        """The parameters of ``role`` (for the registry's ``when`` conditions)."""
        return node_parameters(self.sections, role)

    def vehicle_topics(self, namespace: str) -> dict[str, str]:
        """Absolute topic name -> type of what one vehicle's graph publishes (no ``/clock``)."""
        topics = {}
        for role in self.graph_roles:
            for endpoint in registry.NODES[role].publications(self.values(role)):
                if not endpoint.topic.startswith("/"):
                    topics[endpoint.resolve(namespace)] = endpoint.type_name
        if self.linear_twin:
            topics[f"{namespace}/linear/ground_truth/odom"] = registry.ODOMETRY
        return topics

    def topics(self) -> dict[str, str]:
        """Absolute topic name -> type of everything this run publishes."""
        wanted = {"/clock": registry.CLOCK}
        for namespace in self.namespaces:
            wanted.update(self.vehicle_topics(namespace))
        return wanted

    def per_tick_topics(self) -> list[str]:
        """The topics that carry every tick: when each has the final one, the run is over."""
        names = ["/clock"]
        for namespace in self.namespaces:
            for role in self.graph_roles:
                for endpoint in registry.NODES[role].publications(self.values(role)):
                    if endpoint.per_tick and not endpoint.topic.startswith("/"):
                        names.append(endpoint.resolve(namespace))
        return names

    def latched_topics(self) -> dict[str, str]:
        """The topics whose last message is kept for late readers (the planned path)."""
        names = {}
        for namespace in self.namespaces:
            for role in self.graph_roles:
                for endpoint in registry.NODES[role].publications(self.values(role)):
                    if endpoint.qos == "latched":
                        names[endpoint.resolve(namespace)] = endpoint.type_name
        return names

    def silent_node(self, latest_ns: dict[str, int], stamp_ns: int) -> str:
        """The node that has not answered the tick at ``stamp_ns``, from the newest
        stamp received on each topic."""
        for namespace in self.namespaces:
            for topic in ROUND_ORDER:
                name = topic if topic.startswith("/") else f"{namespace}/{topic}"
                if name in self.topics() and latest_ns.get(name, -1) < stamp_ns:
                    role = registry.publisher_of(name, self.graph_roles, self.values,
                                                 namespace) or "clock"
                    left_out = " (left out: --without)" if role in self.without else ""
                    return f"{namespace}/{role}{left_out}"
        return "none (every topic has the tick)"


def plan_run(scenario: str, *, seed: int | None = None, profile: str = "default",
             duration_s: float | None = None, realtime: bool = False,
             realtime_factor: float | None = None, vehicles: int = 1,
             without: tuple[str, ...] = (),
             overrides: dict[str, dict[str, Any]] | None = None) -> RunPlan:
    """Resolve a scenario into parameters and nodes; raise ParameterError for bad input.

    With ``vehicles`` > 1 the vehicles are ``/quad1`` … ``/quadN``, each with its
    own nodes, starting ``vehicle_spacing_m`` apart along x and flying the path
    moved by as much, each with its own noise (run seed + 1000·(i − 1)), all on
    one shared clock. ``without`` leaves roles of the vehicle graph to the
    user's own nodes. ``overrides`` (``{section: {key: value}}``, as a parameter
    file reads) is laid over the scenario's parameters before anything is derived
    from them, as one more ``--params-file`` would be (``quad-ros sweep --set``).
    """
    for role in without:
        if role not in registry.REPLACEABLE_ROLES:
            raise ParameterError(f"--without {role}: not a node that can be left out "
                                 f"(one of {', '.join(registry.REPLACEABLE_ROLES)})")
    if vehicles < 1:
        raise ParameterError(f"--vehicles must be at least 1, got {vehicles}")
    sections = merge_sections(load_run_parameters(scenario, profile), overrides or {})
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
    estimation = get_bool(plant, "scenario.estimator") or feedback == "estimate"
    graph_roles = [role for role in registry.VEHICLE_ROLES
                   if estimation or not registry.NODES[role].estimation]
    roles = [role for role in graph_roles if role not in without]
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
                   namespaces=namespaces, linear_twin=scenario == "linear_vs_nonlinear",
                   without=tuple(r for r in graph_roles if r in without))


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
