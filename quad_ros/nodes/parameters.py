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

"""Declaring a node's parameters to ROS, each fact taken from where it already lives.

Every parameter of a node's sections of ``config/default.yaml`` (``/**`` and
``/**/<role>``) is declared with a :class:`ParameterDescriptor`:

* ``type``: the default value's (no dynamic typing), so ``ros2 param set``
  with an integer for a double is refused by rclpy itself;
* ``description``: the parameter's comment in the YAML, with its unit;
* ``floating_point_range`` / ``integer_range``: the bounds the node's own
  builder checks, learnt by running it (``parameter_constraints``), plus the
  upper bounds of the rates and counts (``check_limits``). ROS ranges are
  inclusive: an exclusive bound is declared at the same number and the
  builder still refuses the boundary, with its reason. Lists get no range;
* ``additional_constraints``: what a range cannot say (choices, exclusive
  bounds, bounds set by another parameter, list lengths);
* ``read_only``: the keys of ``READ_ONLY_KEYS`` (the graph's structure, values
  used once at start), and every key the builder does not read with the
  values the node starts with, nor in a branch that a writable choice can
  select (``circle.*`` when flying the mission, the vehicle on the GPS node;
  ``poles`` stays writable under ``method: lqr``, since ``method`` is): a
  change to those could not take effect.

The branches behind read-only choices (``trajectory``, ``feedback`` …) are
run once each at start, to learn their keys' ranges. Those behind writable
choices are not by default: a pole placement (``method: place``) takes most
of a second, which every controller process would pay at start. Without them
a node that reads a writable choice keeps its unread keys writable (a branch
might read them; the builder checks them when it does), but for those that
only a read-only choice's branch reads (``se3.*`` under ``law: lqr``); a test runs the full
exploration (``explore_writable=True``) for every role and requires the same
read-only flags.

A node's ``__init__`` calls, in order::

    super().__init__(name, **kwargs)                      # rclpy.node.Node
    self.values = declare_parameters(self, self.ROLE, self.build)
    self.config = self.build(self.values)
    self.add_on_set_parameters_callback(...)              # build(candidate) or refuse
    self.add_post_set_parameters_callback(...)            # apply the built config

``declare_parameters`` validates the start values itself (with the builder and
``check_limits``), so a bad ``--params-file`` value stops the node with one
:class:`ParameterError` line before anything stays declared. Unknown keys are
refused where the command line is read (:func:`quad_ros.nodes.base.check_command_line`):
rclpy keeps a node's overrides to itself.
"""

from __future__ import annotations

import math
from typing import Any, Callable, Mapping

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.node import Node
from rclpy.parameter import Parameter

from quad_ros.core.params.explore import (BuilderRuns, constraint_text, explore_builder,
                                          parameter_constraints, static_bounds)
from quad_ros.core.params.getters import Constraint, ParameterError
from quad_ros.core.params.limits import check_limits
from quad_ros.core.params.descriptions import describe_parameter
from quad_ros.core.params.files import load_profile
from quad_ros.core.params.read_only import read_only_reason

Builder = Callable[[dict[str, Any]], Any]

_INT64_MIN, _INT64_MAX = -(2 ** 63), 2 ** 63 - 1

_TYPE_WORDS = {
    Parameter.Type.BOOL: "true or false", Parameter.Type.INTEGER: "an integer",
    Parameter.Type.DOUBLE: "a number", Parameter.Type.STRING: "a string",
    Parameter.Type.BOOL_ARRAY: "a list of booleans",
    Parameter.Type.INTEGER_ARRAY: "a list of integers",
    Parameter.Type.DOUBLE_ARRAY: "a list of numbers",
    Parameter.Type.STRING_ARRAY: "a list of strings",
}

#: Explorations of a builder's branches, per builder and the values of the keys
#: its first run reads: the vehicles of one process share them (they differ in
#: keys such as initial_state that most builders do not read), and a pole
#: placement (``method: place``) takes a good part of a second.
_EXPLORED: dict[tuple[Any, ...], BuilderRuns] = {}


def _is_fixed(key: str) -> bool:
    return read_only_reason(key) is not None


def _explore(build: Builder, start: Mapping[str, Any], explore_writable: bool) -> BuilderRuns:
    first = parameter_constraints(build, start, explore=False)  # raises for bad values
    owner = getattr(build, "__self__", None)  # a bound method: its class decides (PARAMS …)
    key = (owner if isinstance(owner, type) or owner is None else type(owner),
           getattr(owner, "ROLE", None),  # one class serves every sensor
           getattr(build, "__func__", build), explore_writable,
           repr(sorted((k, start[k]) for k in first)))
    if key not in _EXPLORED:
        _EXPLORED[key] = explore_builder(
            build, start, (lambda switch: True) if explore_writable else _is_fixed)
    return _EXPLORED[key]


def _override_of(node: Node, key: str, default: Any) -> Parameter | None:
    """The value ``--params-file``, ``-p`` or ``parameter_overrides`` give ``key``, of
    whatever type, or ``None``: declared for a moment with dynamic typing (the
    override is then applied as it is), read, and undeclared again."""
    value = node.declare_parameter(key, default, ParameterDescriptor(dynamic_typing=True)).value
    node.undeclare_parameter(key)
    if type(value) is type(default) and value == default:
        return None
    return Parameter(key, value=value)


def _start_value(key: str, default: Any, override: Parameter | None) -> Any:
    """The value a key starts with: its override, of the default's type, else the default.

    An integer given for a double (``mass_kg: 1`` in a file, ``-p mass_kg:=1``) is
    taken as that double, as the core reads the same file; any other type is refused.
    """
    if override is None:
        return default
    wanted = Parameter.Type.from_parameter_value(default)
    value = override.value
    if override.type_ == wanted:
        return value
    if wanted == Parameter.Type.DOUBLE and override.type_ == Parameter.Type.INTEGER:
        return float(value)
    if wanted == Parameter.Type.DOUBLE_ARRAY and override.type_ == Parameter.Type.INTEGER_ARRAY:
        return [float(v) for v in value]
    raise ParameterError(f"parameter '{key}' must be {_TYPE_WORDS.get(wanted, wanted.name)}, "
                         f"got {value!r}")


def parameter_descriptor(role: str, key: str, default: Any,
                         constraints: Mapping[str, Constraint], read_only: str | None
                         ) -> ParameterDescriptor:
    """The descriptor of ``key`` on node ``role``.

    ``constraints`` are what the builder checks (:func:`parameter_constraints`);
    ``read_only`` the reason the key is read-only, or ``None``.
    """
    kind = Parameter.Type.from_parameter_value(default)
    description = describe_parameter(role, key)
    if read_only:
        description += f" Read-only while running: {read_only}."
    descriptor = ParameterDescriptor(name=key, type=kind.value, description=description,
                                     read_only=read_only is not None, dynamic_typing=False)
    constraint = constraints.get(key)
    if constraint is None:
        return descriptor
    descriptor.additional_constraints = constraint_text(constraint)
    low, high = static_bounds(constraints, key)
    if low is None and high is None:
        return descriptor
    if kind == Parameter.Type.DOUBLE:
        descriptor.floating_point_range = [FloatingPointRange(
            from_value=float(low) if low is not None else -math.inf,
            to_value=float(high) if high is not None else math.inf, step=0.0)]
    elif kind == Parameter.Type.INTEGER:
        descriptor.integer_range = [IntegerRange(
            from_value=math.ceil(low) if low is not None else _INT64_MIN,
            to_value=math.floor(high) if high is not None else _INT64_MAX, step=0)]
    return descriptor


def _range_text(descriptor: ParameterDescriptor) -> str:
    for ranges in (descriptor.floating_point_range, descriptor.integer_range):
        if ranges:
            return f"[{ranges[0].from_value:g}, {ranges[0].to_value:g}]"
    return "its range"


def declare_parameters(node: Node, role: str, build: Builder,
                       defaults: Mapping[str, Any] | None = None, *,
                       explore_writable: bool = False) -> dict[str, Any]:
    """Declare the parameters of node ``role`` and return their values.

    Parameters
    ----------
    node : the node, constructed (``Node.__init__`` done), nothing declared yet
        but what rclpy declares itself.
    role : the node's section of the YAML (``plant``, ``gps`` …).
    build : the node's pure builder, ``build(values) -> config``, raising
        :class:`ParameterError` (a bound method is fine).
    defaults : the flat defaults, ``/**`` then ``/**/<role>`` of the default
        profile if ``None``.
    explore_writable : also run the branches of the writable choices, to tell
        exactly which keys they read (slower at start; see the module docstring).

    Returns
    -------
    dict
        ``{key: value}`` for every default key the node declared: the override
        from ``--params-file`` / ``-p`` / ``parameter_overrides`` where there is
        one, else the default. Keys already declared (``use_sim_time``, by
        rclpy) are left alone and not returned.

    Raises
    ------
    ParameterError
        One line: an override of a key no section of the default profile has
        (with the closest name), of the wrong type, out of range, or refused
        by ``check_limits`` or the builder.
    """
    defaults = dict(load_profile("default", role) if defaults is None else defaults)
    start = {key: _start_value(key, default, _override_of(node, key, default))
             for key, default in defaults.items() if not node.has_parameter(key)}
    # The start values are checked as a change would be: the limits first (their
    # refusals say why), then the builder.
    limits = parameter_constraints(check_limits, start, explore=False)
    runs = _explore(build, start, explore_writable)
    constraints = runs.constraints()
    for key, constraint in limits.items():
        constraints[key] = constraints[key].merged(constraint) if key in constraints else constraint
    # What the node applies at run time: the keys its builder reads with the
    # start values, and in the branches of the switches that stay writable
    # (method: place reads poles); a read-only switch keeps its branch. Those
    # branches unexplored, any key may be read: none is made read-only for it.
    writable_switches = [switch for switch in runs.switches if not _is_fixed(switch)]
    read = (runs.keys_read(lambda switch: not _is_fixed(switch))
            if explore_writable or not writable_switches else None)
    # Even then, a key only the branch of a read-only switch reads (law: se3 reads
    # se3.*) cannot take effect while another branch runs.
    fixed_branches = set().union(*(checked for (switch, _), checked in runs.branches.items()
                                   if _is_fixed(switch))) - set(runs.first)
    values: dict[str, Any] = {}
    for key in sorted(start):
        reason = read_only_reason(key)
        if reason is None and (key not in read if read is not None else key in fixed_branches):
            reason = f"the {role} node does not apply it at run time"
        descriptor = parameter_descriptor(role, key, defaults[key], constraints, reason)
        try:
            node.declare_parameter(key, start[key], descriptor, ignore_override=True)
        except InvalidParameterTypeException:
            raise ParameterError(f"parameter '{key}' must be of the type of its default "
                                 f"{defaults[key]!r}, got {start[key]!r}") from None
        except InvalidParameterValueException:
            raise ParameterError(f"parameter '{key}' = {start[key]!r} is outside "
                                 f"{_range_text(descriptor)}") from None
        values[key] = node.get_parameter(key).value
    return values
