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

"""What every quad_ros node shares: parameters from the YAML, validation, QoS, ``main``.

A node declares every parameter its section of ``config/default.yaml`` holds
(``/**`` plus ``/**/<role>``), with the file's values as defaults, so a node
started with no parameter file runs the default profile. ``--params-file``
overrides them as usual. The node turns the flat values into core objects in
``build`` (which raises :class:`ParameterError` for a bad value) and uses them
in ``apply``; a change made at run time goes through ``build`` first and is
rejected with its one-line reason if it fails.
"""

from __future__ import annotations

import gc
import sys
from typing import Any, Callable

import rclpy
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.executors import ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.clock import ClockType
from rclpy.event_handler import PublisherEventCallbacks
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.time import Time

from .. import wire
from ..core.params import ParameterError, config_path, load_parameter_file, node_parameters
from ..wire import ClockRecord, Codec

RCLError = _rclpy.RCLError
from .intra import BusPublisher, LocalBus

#: Vehicle namespace when none is given on the command line (``-r __ns:=/quad2``).
DEFAULT_NAMESPACE = "quad"

#: The graph's streams: reliable, deep enough that a slow recorder loses nothing
#: in lockstep, and transient local so that a node whose subscription matched a
#: moment late (separate processes discover each other asynchronously) still
#: gets tick 0, without which lockstep would wait for ever. Volatile readers
#: (``ros2 topic echo``, ``ros2 bag record``) are compatible and get no history.
STREAM_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                        reliability=ReliabilityPolicy.RELIABLE,
                        durability=DurabilityPolicy.TRANSIENT_LOCAL)
#: Commands into the plant: volatile, so any publisher can command it (a
#: transient-local reader would refuse a volatile writer such as ``ros2 topic pub``).
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
#: Latched: a late subscriber still gets the planned path.
LATCHED_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1,
                         reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL)

_UNITS = (("_hz", "Hz"), ("_mps2", "m/s²"), ("_mps", "m/s"), ("_radps2", "rad/s²"),
          ("_radps", "rad/s"), ("_rad", "rad"), ("_deg", "deg"), ("_m2", "m²"), ("_m", "m"),
          ("_s", "s"), ("_kg", "kg"), ("_kgm2", "kg·m²"), ("_kgpm3", "kg/m³"),
          ("_nspm", "N·s/m"))


def describe(key: str) -> str:
    """A parameter's description: its name, unit (from the suffix) and where it is documented."""
    leaf = key.rsplit(".", 1)[-1]
    unit = next((u for suffix, u in _UNITS if leaf.endswith(suffix)), None)
    unit_text = f" [{unit}]" if unit else ""
    return f"{key}{unit_text}; documented in config/default.yaml (SPEC §2–4)"


def default_values(role: str) -> dict[str, Any]:
    """The flat parameters of ``role`` in the shipped default profile."""
    return node_parameters(load_parameter_file(config_path("default")), role)


class QuadNode(Node):
    """Base of the quad_ros nodes.

    Subclasses set ``ROLE`` (node name and YAML section) and implement
    ``build(values) -> config`` (pure; raise :class:`ParameterError`) and
    ``apply(config)``.
    """

    ROLE = ""

    def __init__(self, *, bus: LocalBus | None = None, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", DEFAULT_NAMESPACE)
        self.bus = bus
        super().__init__(kwargs.pop("node_name", self.ROLE), **kwargs)
        defaults = default_values(self.ROLE)
        defaults.pop("use_sim_time", None)
        for key, value in sorted(defaults.items()):
            self.declare_parameter(key, value, ParameterDescriptor(
                description=describe(key), dynamic_typing=True))
        # Every node runs on sim time unless told otherwise on the command line.
        if not self._parameter_overrides.get("use_sim_time"):
            self.set_parameters([Parameter("use_sim_time", value=True)])
        self.values = {key: self.get_parameter(key).value for key in defaults}
        self._pending: tuple[dict[str, Any], Any] | None = None
        self.config = self.build(self.values)
        self.add_on_set_parameters_callback(self._validate_change)
        self.add_post_set_parameters_callback(self._apply_change)
        self._clock_listened = False

    # --- topics: through the local bus in one process, else the middleware --------

    def advertise(self, codec: Codec, topic: str, qos: QoSProfile = STREAM_QOS) -> BusPublisher:
        """A publisher of ``codec``'s records (see :class:`quad_ros.nodes.intra.BusPublisher`)."""
        matched: list[BusPublisher] = []
        events = PublisherEventCallbacks(matched=lambda info: matched[0].on_matched(info))
        publisher = BusPublisher(
            self.create_publisher(codec.msg_class(), topic, qos, event_callbacks=events),
            codec, self.bus)
        matched.append(publisher)
        return publisher

    def listen(self, codec: Codec, topic: str, callback: Callable[[Any], None],
               qos: QoSProfile = STREAM_QOS) -> Any:
        """Call ``callback`` with each record on ``topic``: from the local bus if there is
        one (returns ``None``), else decoded from the middleware's raw bytes (returns the
        subscription). A message that does not decode gets one rate-limited error line
        and is dropped."""
        if self.bus is not None:
            self.bus.subscribe(self.resolve_topic_name(topic), callback)
            return None
        decode = codec.decode
        logger = self.get_logger()
        name = self.resolve_topic_name(topic)

        def on_bytes(data: bytes) -> None:
            try:
                record = decode(data)
            except ValueError as error:
                logger.error(f"{name}: dropped a malformed {codec.type_name}: {error}",
                             throttle_duration_sec=1.0)
                return
            callback(record)

        return self.create_subscription(codec.msg_class(), topic, on_bytes, qos, raw=True)

    def listen_clock(self, callback: Callable[[ClockRecord], None]) -> None:
        """Call ``callback`` with every ``/clock`` tick, and drive the node's sim time
        from the same delivery (the time source's own ``/clock`` subscription would be
        a second one per tick)."""
        set_time = sim_time_setter(self)

        def on_clock(record: ClockRecord) -> None:
            set_time(record.stamp_ns)
            callback(record)

        drop_clock_subscription(self)
        self.listen(wire.CLOCK, "/clock", on_clock, STREAM_QOS)
        self._clock_listened = True

    def time_from_inputs(self) -> Callable[[int], None]:
        """For a node whose every input is stamped with the tick it belongs to: a
        function to call with those stamps (ns), which keeps the node's sim time at
        the latest tick seen. Over the middleware this replaces the time source's
        ``/clock`` subscription, a delivery per tick that would wake the process
        for nothing else; on the local bus ``/clock`` costs nothing and drives it."""
        if self.bus is not None:
            return lambda _stamp_ns: None
        drop_clock_subscription(self)
        self._clock_listened = True
        set_time = sim_time_setter(self)
        latest = [-1]

        def follow(stamp_ns: int) -> None:
            if stamp_ns > latest[0]:
                latest[0] = stamp_ns
                set_time(stamp_ns)

        return follow

    # --- to implement -------------------------------------------------------------

    def build(self, values: dict[str, Any]) -> Any:
        """Turn flat parameters into the node's core objects; raise ParameterError."""
        raise NotImplementedError

    def apply(self, config: Any) -> None:
        """Start using a configuration built by :meth:`build` at run time."""
        self.config = config

    # --- run-time parameter changes ----------------------------------------------

    def _validate_change(self, parameters: list[Parameter]) -> SetParametersResult:
        candidate = dict(self.values)
        for parameter in parameters:
            if parameter.name in candidate:
                candidate[parameter.name] = parameter.value
        try:
            config = self.build(candidate)
        except ParameterError as error:
            self._pending = None
            return SetParametersResult(successful=False, reason=str(error))
        self._pending = (candidate, config)
        return SetParametersResult(successful=True)

    def _apply_change(self, parameters: list[Parameter]) -> None:
        if self._pending is None:
            return
        self.values, config = self._pending
        self._pending = None
        self.apply(config)


def drop_clock_subscription(node: Node) -> None:
    """Remove the time source's own ``/clock`` subscription (whoever calls this feeds
    the time through :func:`sim_time_setter`)."""
    source = getattr(node, "_time_source", None)
    subscription = getattr(source, "_clock_sub", None)
    if subscription is not None:
        node.destroy_subscription(subscription)
        source._clock_sub = None


def _set_source_time(source: Any, time_point: Time) -> None:
    # What TimeSource.clock_callback does with a /clock message (rclpy has no
    # public call for it): remember the time, and set it on the node's clocks.
    source._last_time_set = time_point
    for clock in source._associated_clocks:
        clock.set_ros_time_override(time_point)


def sim_time_setter(node: Node) -> Callable[[int], None]:
    """A function setting the node's sim time (ns), as its time source does for a
    ``/clock`` message."""
    source = node._time_source

    def set_time(stamp_ns: int) -> None:
        _set_source_time(source, Time(nanoseconds=stamp_ns, clock_type=ClockType.ROS_TIME))

    return set_time


def attach_clocks_to_bus(nodes: list[Node], bus: LocalBus) -> None:
    """Feed the sim time of these nodes from the bus instead of their own ``/clock``
    subscriptions: one delivery a tick for all of them, one time point made per
    tick (nodes that listen to ``/clock`` themselves already follow it)."""
    sources = []
    for node in nodes:
        if getattr(node, "_time_source", None) is None or getattr(node, "_clock_listened", False):
            continue
        drop_clock_subscription(node)
        sources.append(node._time_source)
    if not sources:
        return

    def set_all(record: ClockRecord) -> None:
        time_point = Time(nanoseconds=record.stamp_ns, clock_type=ClockType.ROS_TIME)
        for source in sources:
            _set_source_time(source, time_point)

    bus.subscribe("/clock", set_all)


def spin_until_shutdown(node: Node) -> None:
    """Spin one node with the events executor in a ``spin_once`` loop (it honours Ctrl-C)."""
    from rclpy.experimental import EventsExecutor  # noqa: PLC0415

    executor = EventsExecutor(context=node.context)
    executor.add_node(node)
    try:
        while rclpy.ok(context=node.context):
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown()


def check_parameter_files(args: list[str]) -> None:
    """Read every ``--params-file`` of a command line as the core does, so that a
    missing file, broken YAML or a key left without a value is one clear line
    (rcl would stop with a traceback)."""
    for index, arg in enumerate(args[:-1]):
        if arg == "--params-file":
            for pattern, values in load_parameter_file(args[index + 1]).items():
                for key, value in values.items():
                    if value is None:
                        raise ParameterError(
                            f"parameter '{key}' of '{pattern}' in {args[index + 1]} has no value")


def run_node(factory: Callable[[], Node], role: str, args: list[str] | None = None) -> int:
    """Entry point body of a node executable.

    A bad parameter or parameter file gives one line on stderr and exit code 2,
    never a traceback.
    """
    args = sys.argv if args is None else args
    try:
        check_parameter_files(args)
        rclpy.init(args=args)
    except (ParameterError, RCLError) as error:
        print(f"{role}: error: {str(error).splitlines()[0]}", file=sys.stderr)
        return 2
    try:
        node = factory()
    except ParameterError as error:
        print(f"{role}: error: {error}", file=sys.stderr)
        rclpy.try_shutdown()
        return 2
    # The node lives as long as the process: spare the garbage collector from
    # walking it (and rclpy, numpy, scipy) at every collection.
    gc.collect()
    gc.freeze()
    try:
        spin_until_shutdown(node)
    finally:
        on_exit = getattr(node, "on_exit", None)
        if on_exit is not None:
            on_exit()
        node.destroy_node()
        rclpy.try_shutdown()
    return 0
