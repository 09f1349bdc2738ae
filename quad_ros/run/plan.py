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
from typing import Any, Callable

import yaml

from quad_ros.core import sensors
from quad_ros.core.params.files import load_run_parameters, merge_sections, node_parameters
from quad_ros.core.params.getters import ParameterError, get_bool, get_float, get_str, get_vector
from quad_ros.core.sensors.spec import due_at
from quad_ros.core.trajectory import trajectory_from_params
from quad_ros.ros import registry


#: The second plant of ``linear_vs_nonlinear``: same commands, linear model, own topics.
LINEAR_PLANT = "plant_linear"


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

    def topics_of_roles(self, roles) -> set[str]:
        """The absolute names of the topics ``roles`` publish, in every vehicle."""
        return {endpoint.resolve(namespace) for namespace in self.namespaces for role in roles
                for endpoint in registry.NODES[role].publications(self.values(role))}

    def round_roles(self) -> list[str]:
        """The roles of a vehicle's graph in the order a lockstep round runs them: each
        after the roles whose outputs of the tick it reads, the plant first. What the
        plant waits for (the command) closes the round and orders nothing; ties keep
        the registry's order."""
        roles = list(self.graph_roles)
        closing = {e.topic for e in registry.NODES["plant"].subscriptions(self.values("plant"))}
        publishers = {e.topic: role for role in roles
                      for e in registry.NODES[role].publications(self.values(role))}
        needs = {role: {publishers[e.topic]
                        for e in registry.NODES[role].subscriptions(self.values(role))
                        if e.topic not in closing and publishers.get(e.topic, role) != role}
                 for role in roles}
        needs["plant"] = set()
        ordered: list[str] = []
        while len(ordered) < len(roles):
            ready = [r for r in roles if r not in ordered and needs[r] <= set(ordered)]
            if not ready:
                raise ValueError(f"the roles {roles} read each other's outputs in a circle")
            ordered.append(ready[0])
        return ordered

    def _sends_at(self, role: str, endpoint: registry.Endpoint, stamp_ns: int) -> bool:
        """Whether ``role`` sends ``endpoint`` at the tick stamped ``stamp_ns``: every
        tick, or a sensor's topic at the ticks its rate is due."""
        if endpoint.per_tick:
            return True
        if role not in sensors.NAMES:
            return False
        rate = get_float(self.values(role), f"{role}_rate_hz")
        period_ns = round(self.control_period_s * 1e9)
        return due_at(rate, stamp_ns * 1e-9,
                      (stamp_ns - period_ns) * 1e-9 if stamp_ns >= period_ns else None)

    def tick_outputs(self, stamp_ns: int) -> list[tuple[str, str, str]]:
        """``(namespace, role, absolute topic)`` of everything the graph sends at the tick
        ``stamp_ns``, in the order of the round (:meth:`round_roles`), the shared clock
        first."""
        outputs = [("/", "clock", "/clock")] if self.shared_clock else []
        for namespace in self.namespaces:
            for role in self.round_roles():
                for endpoint in registry.NODES[role].publications(self.values(role)):
                    if self._sends_at(role, endpoint, stamp_ns):
                        outputs.append((namespace, role, endpoint.resolve(namespace)))
        return outputs

    def final_topics(self) -> list[str]:
        """The topics the final tick goes out on: when each has it, the run is over."""
        return list(dict.fromkeys(topic for _, _, topic in self.tick_outputs(self.final_stamp_ns)))

    def latched_topics(self) -> dict[str, str]:
        """The topics whose last message is kept for late readers (the planned path)."""
        names = {}
        for namespace in self.namespaces:
            for role in self.graph_roles:
                for endpoint in registry.NODES[role].publications(self.values(role)):
                    if endpoint.qos == "latched":
                        names[endpoint.resolve(namespace)] = endpoint.type_name
        return names

    def node_names(self) -> list[str]:
        """The fully qualified names of the run's nodes in the round's order (the
        shared clock first), those left out included."""
        names = ["/clock"] if self.shared_clock else []
        return names + [f"{namespace}/{role}" for namespace in self.namespaces
                        for role in self.round_roles()]

    def clock_nodes(self) -> set[str]:
        """The run's own nodes that publish sim time (``/clock``, a vehicle's ground
        truth): each vehicle's plant and the shared clock."""
        names = {f"{namespace}/plant" for namespace in self.namespaces}
        return names | {"/clock"} if self.shared_clock else names

    def silent_node(self, answered: Callable[[str], bool], stamp_ns: int) -> str:
        """The node that has not answered the tick at ``stamp_ns`` (the tick the run
        has reached), given whether each topic has carried it (``answered``): the
        first, in the round's order, whose output of that tick is missing. When every
        output is there, the one whose output of the next tick is missing: the
        plant (or the shared clock), which did not go on."""
        for namespace, role, topic in self.tick_outputs(stamp_ns):
            if not answered(topic):
                return self._node_name(namespace, role)
        namespace, role, _ = self.tick_outputs(stamp_ns + round(self.control_period_s * 1e9))[0]
        return self._node_name(namespace, role)

    def _node_name(self, namespace: str, role: str) -> str:
        left_out = " (left out: --without)" if role in self.without else ""
        return f"{namespace.rstrip('/')}/{role}{left_out}"


def linear_remaps() -> list[str]:
    """The linear twin's remappings (``--ros-args -r``): every topic the plant
    publishes, under ``linear/``."""
    return [f"{e.topic}:=linear/{e.topic.lstrip('/')}" for e in registry.NODES["plant"].publishes]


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
