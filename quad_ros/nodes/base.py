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

"""What every quad_ros node shares: parameters, topics from the registry, counts, ``main``.

A node declares every parameter its section of ``config/default.yaml`` holds
(``/**`` plus ``/**/<role>``), with the file's values as defaults, so a node
started with no parameter file runs the default profile. ``--params-file``
overrides them as usual. The node turns the flat values into core objects in
``build`` (which raises :class:`ParameterError` for a bad value) and uses them
in ``apply``; a change made at run time goes through ``build`` first and is
rejected with its one-line reason if it fails.

Its publishers and subscriptions are the ones its entry in
:mod:`quad_ros.ros.registry` lists, with the QoS named there. A subscription
takes only the messages of the graph's own publishers
(:mod:`quad_ros.ros.provenance`): a foreign one costs a count per topic
(``foreign_messages:<topic>``) and a rate-limited line naming its publisher.
An input for a tick other than the one due (:mod:`quad_ros.nodes.lockstep`)
is dropped and counted per topic too (``off_tick_messages:<topic>``,
``stale_messages:<topic>``). Every subscription callback runs behind a guard:
an input that makes it raise costs one rate-limited error line and a count,
and the node keeps its last valid state.
Counts of what each node accepted and refused go out on ``/diagnostics``
(``diagnostic_msgs/DiagnosticArray``) once a second and when a run ends.
"""

from __future__ import annotations

import difflib
import gc
import math
import sys
import time
from fnmatch import fnmatchcase
from typing import Any, Callable

import rclpy
import yaml
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.time import Time

from quad_ros import signals
from quad_ros.core.timing import tick_timing
from quad_ros.ros import codecs, provenance, registry
from quad_ros.ros.executor import make_executor
from quad_ros.ros.qos import QOS, STREAM_QOS
from quad_ros.core.params.getters import ParameterError
from quad_ros.core.params.known_keys import check_known_keys
from quad_ros.core.params.files import config_path, load_parameter_file, node_parameters
from quad_ros.ros.bus import BusPublisher, LocalBus
from quad_ros.nodes.lockstep import AHEAD, DUE, HELD, REPEAT, STALE, TickGrid, TickInbox
from quad_ros.nodes.parameters import declare_parameters

#: Vehicle namespace when none is given on the command line (``-r __ns:=/quad2``).
DEFAULT_NAMESPACE = "quad"


#: A tick offered again reaches a node on each of its inputs: it answers once
#: per offer, offers being at least a tick timeout apart (wall seconds).
RESEND_GAP_S = 0.1

#: Wall seconds between two looks at whether every publisher has its readers.
MATCHED_POLL_S = 0.02
#: Wall seconds between two ``/diagnostics`` reports of a node.
DIAGNOSTICS_PERIOD_S = 1.0
#: The counts of inputs refused by who sent them or by their tick, per topic
#: (``<prefix>:<topic>``), and the prefixes of the refused in ``/diagnostics``.
FOREIGN, OFF_TICK_KEY, STALE_KEY = "foreign_messages", "off_tick_messages", "stale_messages"
REFUSED_SUFFIXES = ("_invalid", "_stale", "_errors", "_rejected", "messages")

def default_values(role: str) -> dict[str, Any]:
    """The flat parameters of ``role`` in the shipped default profile."""
    return node_parameters(load_parameter_file(config_path("default")), role)


#: Why a quad_ros node refuses ``use_sim_time`` false, in one line.
SIM_TIME_ONLY = ("use_sim_time is false, but a quad_ros node runs on the sim time of the "
                 "plant's ticks (docs/interface.md, \"Time and lockstep\"): leave it out "
                 "or set it true")


def sim_time_overrides(kwargs: dict[str, Any]) -> None:
    """Make a node run on sim time (docs/interface.md): an explicit override wins over
    ``--ros-args`` ones, whose ``use_sim_time:=false`` :func:`check_command_line` has
    refused. An override that asks for false raises :class:`ParameterError`."""
    overrides = list(kwargs.pop("parameter_overrides", None) or [])
    if any(p.name == "use_sim_time" and p.value is False for p in overrides):
        raise ParameterError(SIM_TIME_ONLY)
    overrides.append(Parameter("use_sim_time", Parameter.Type.BOOL, True))
    kwargs["parameter_overrides"] = overrides


def release_time_source_clock(node: Node) -> None:
    """Remove the ``/clock`` subscription rclpy's time source made for ``node``.

    A quad_ros node sets its sim time itself, from the stamps of the inputs it
    works on (:meth:`QuadNode.follow_stamp`), or from ``/clock`` messages it
    subscribes to anyway: the time source's own subscription would be one more
    delivery per tick for the same number. Call it before the node makes a
    ``/clock`` subscription of its own.
    """
    for subscription in list(node.subscriptions):
        if subscription.topic_name == "/clock":
            node.destroy_subscription(subscription)


class QuadNode(Node):
    """Base of the quad_ros nodes.

    Subclasses set ``ROLE`` (node name, YAML section, registry entry) and
    implement ``build(values) -> config`` (pure; raise :class:`ParameterError`)
    and ``apply(config)``.
    """

    ROLE = ""

    def __init__(self, *, bus: LocalBus | None = None, **kwargs: Any) -> None:
        kwargs.setdefault("namespace", DEFAULT_NAMESPACE)
        sim_time_overrides(kwargs)
        self.bus = bus
        super().__init__(kwargs.pop("node_name", self.ROLE), **kwargs)
        release_time_source_clock(self)
        self.entry = registry.NODES[self.ROLE]
        if bus is not None:
            bus.node_names.add(self.get_fully_qualified_name())
        # Typed, ranged, described, read-only where structural (nodes/parameters.py).
        self.values = declare_parameters(self, self.ROLE, self.build)
        #: The stamps of the lockstep ticks, from the control period (read-only rates).
        self.tick_grid = TickGrid(*tick_timing(self.values))
        #: The topic of the input being handled (set by :meth:`guard`), for the counts.
        self.topic_in_hand = ""
        self._pending: tuple[dict[str, Any], Any] | None = None
        self.config = self.build(self.values)
        self.add_on_set_parameters_callback(self._validate_change)
        self.add_post_set_parameters_callback(self._apply_change)
        #: What the node accepted, refused and repeated, by name (``/diagnostics``).
        self.counts: dict[str, int] = {"callback_errors": 0}
        self._clock = self.get_clock()
        self._latest_stamp_ns = -1
        self._resent = (-1, 0.0)
        self._bus_publishers: list[BusPublisher] = []
        self._listened: list[Any] = []  # the subscriptions of the registry's topics
        self._inboxes: list[TickInbox] = []  # made by make_inbox, for ticks_skipped
        self._wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._last_logged: dict[str, float] = {}
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._diagnostics_timer = self.create_timer(
            DIAGNOSTICS_PERIOD_S, self._every_second, clock=self._wall)
        #: Every publisher has the readers the default graph has of it (see
        #: :meth:`expected_readers`); said on ``/diagnostics`` as it becomes true.
        self.publishers_matched = False
        self._matched_timer = self.create_timer(MATCHED_POLL_S, self._poll_matched,
                                                clock=self._wall)

    # --- topics: from the registry entry ------------------------------------------

    def _endpoint(self, endpoints: tuple[registry.Endpoint, ...], topic: str) -> registry.Endpoint:
        for endpoint in endpoints:
            if endpoint.topic == topic and endpoint.active(self.values):
                return endpoint
        raise KeyError(f"{self.ROLE}: {topic} is not in its registry entry")

    def advertise(self, topic: str) -> BusPublisher:
        """The publisher of ``topic`` as the registry lists it, for the records of
        :mod:`quad_ros.ros.codecs` (see :class:`quad_ros.ros.bus.BusPublisher`)."""
        endpoint = self._endpoint(self.entry.publishes, topic)
        codec = codecs.CODECS[endpoint.type_name]
        matched: list[BusPublisher] = []
        events = PublisherEventCallbacks(matched=lambda info: matched[0].on_matched(info))
        publisher = BusPublisher(
            self.create_publisher(codec.msg_class(), topic, QOS[endpoint.qos],
                                  event_callbacks=events),
            codec, self.bus)
        matched.append(publisher)
        self._bus_publishers.append(publisher)
        return publisher

    def expected_readers(self, publisher: BusPublisher) -> int:
        """How many subscriptions ``publisher`` has in the default graph: those of
        the registry's other nodes of a vehicle (the estimation ones when the
        scenario flies the estimate) on its topic. Endpoints that depend on another
        node's parameters are not counted, nor any recorder."""
        estimation = bool(self.values.get("scenario.estimator", True))
        return sum(
            1 for role, entry in registry.NODES.items()
            if entry.per_vehicle and role != self.ROLE and (estimation or not entry.estimation)
            for endpoint in entry.subscribes
            if endpoint.when is None
            and self.resolve_topic_name(endpoint.topic) == publisher.topic_name)

    def unmatched_publishers(self) -> list[str]:
        """``topic (n of m)`` of each publisher short of its :meth:`expected_readers`."""
        missing = []
        for publisher in self._bus_publishers:
            have, want = publisher.get_subscription_count(), self.expected_readers(publisher)
            if have < want:
                missing.append(f"{publisher.topic_name} ({have} of {want})")
        return missing

    def unmatched(self) -> list[str]:
        """What this node still waits for from discovery: publishers short of their
        readers, and subscriptions with no publisher yet (a reader's own view covers
        the endpoints that depend on its parameters, which a publisher cannot count)."""
        return self.unmatched_publishers() + [
            f"{subscription.topic_name} (no publisher)" for subscription in self._listened
            if subscription.get_publisher_count() == 0]

    def _poll_matched(self) -> None:
        # Matching is the middleware's discovery: a few seconds at most, then this stops.
        if not self.unmatched():
            self.publishers_matched = True
            self.destroy_timer(self._matched_timer)
            self.publish_diagnostics()

    def listen(self, topic: str, callback: Callable[[Any], None],
               foreign_ok: Callable[[], bool] | None = None,
               on_foreign: Callable[[Any], None] | None = None) -> Any:
        """Subscribe to ``topic`` as the registry lists it; ``callback`` gets each
        record of the graph's own publishers, from the local bus or the middleware.

        The subscription is a real one in the ROS graph; with a local bus it takes
        only what the bus did not bring (see :mod:`quad_ros.ros.bus`). A message
        from a publisher that is not the graph's (:mod:`quad_ros.ros.provenance`)
        is counted and dropped (and handed to ``on_foreign``, for counts of the
        node's own), unless ``foreign_ok()`` says it is welcome (the plant in real
        time takes anyone's command). A message that does not
        decode, or makes ``callback`` raise, gets one rate-limited error line and
        a count, and is dropped.
        """
        endpoint = self._endpoint(self.entry.subscribes, topic)
        codec = codecs.CODECS[endpoint.type_name]
        subscription = self.listen_raw(endpoint.resolve(self.get_namespace()), codec, callback,
                                       QOS[endpoint.qos], foreign_ok, on_foreign)
        self._listened.append(subscription)
        return subscription

    def listen_raw(self, name: str, codec: codecs.Codec, callback: Callable[[Any], None],
                   qos: QoSProfile = STREAM_QOS,
                   foreign_ok: Callable[[], bool] | None = None,
                   on_foreign: Callable[[Any], None] | None = None) -> Any:
        """:meth:`listen` for a topic given by its absolute name (not in the registry)."""
        name = self.resolve_topic_name(name)
        guarded = self.guard(name, callback)
        decode = codec.decode
        bus = self.bus
        if bus is not None:
            bus.subscribe(name, guarded)
            bus.local_subscriptions[name] += 1
        origin = provenance.TopicOrigin(name, bus)
        own = origin.own

        def on_bytes(data: bytes, info: dict[str, Any]) -> None:
            if bus is not None and bus.is_echo(name, data):
                return  # published in this process: the bus delivered it already
            try:
                record = decode(data)
            except ValueError as error:  # bad input, whoever sent it (docs/faults.md)
                self.count("malformed_messages")
                self.get_logger().error(f"{name}: dropped a malformed {codec.type_name}: {error}",
                                        throttle_duration_sec=1.0)
                return
            if not own(info, data) and (foreign_ok is None or not foreign_ok()):
                self._refuse_foreign(name)
                if on_foreign is not None:
                    on_foreign(record)
                return
            guarded(record)

        origin.subscription = self.create_subscription(
            codec.msg_class(), name, provenance.with_message_info(on_bytes), qos, raw=True,
            event_callbacks=SubscriptionEventCallbacks(matched=origin.on_matched))
        return origin.subscription

    def _refuse_foreign(self, topic: str) -> None:
        """A message on ``topic`` from a publisher that is not the graph's: counted,
        and said once a second at most, with the publisher's name."""
        key = f"{FOREIGN}:{topic}"
        self.count(key)
        self.warn_limited(key, lambda: (
            f"{topic}: dropped a message of {provenance.foreign_publishers(self, topic, self.bus)}"
            f", not a publisher of this graph; {self.counts[key]} so far"))

    def guard(self, name: str, callback: Callable[[Any], None]) -> Callable[[Any], None]:
        """``callback`` that never raises: an exception is one error line and a count."""
        logger = self.get_logger()

        def guarded(record: Any) -> None:
            self.topic_in_hand = name
            try:
                callback(record)
            except Exception as error:  # noqa: BLE001 - no input may crash a node (docs/faults.md)
                if not self.context.ok():
                    return  # shutting down: publishing may fail, and nothing is lost
                self.counts["callback_errors"] += 1
                logger.error(f"{name}: input dropped, {type(error).__name__}: {error}; "
                             "keeping the last valid state", throttle_duration_sec=1.0)

        # What `quad-ros bench --profile` reports the time under: the role and its callback
        # (one class serves every sensor).
        guarded.__qualname__ = f"{self.ROLE}.{getattr(callback, '__name__', 'callback')}"
        return guarded

    # --- sim time and counts ------------------------------------------------------

    def follow_stamp(self, stamp_ns: int) -> None:
        """Keep the node's sim time at the newest tick it has seen (its inputs carry
        the tick's stamp)."""
        if stamp_ns > self._latest_stamp_ns:
            self._latest_stamp_ns = stamp_ns
            self._clock.set_ros_time_override(
                Time(nanoseconds=stamp_ns, clock_type=ClockType.ROS_TIME))

    def make_inbox(self, channels: Any) -> TickInbox:
        """A :class:`TickInbox` of ``channels`` on this node's tick grid, whose
        passed-over ticks are among the node's counts (``ticks_skipped``)."""
        inbox = TickInbox(channels, self.tick_grid)
        self._inboxes.append(inbox)
        return inbox

    def new_input(self, inbox: TickInbox, channel: str, msg: Any,
                  publisher: BusPublisher) -> bool:
        """File an input stamped with its tick in ``inbox``: true when it was kept, for
        the tick now due or a later one (:mod:`quad_ros.nodes.lockstep`; the node
        then asks :meth:`TickInbox.ready` whether the tick due can be acted on). For the tick
        answered last (offered again), send the same answer once more through
        ``publisher``; an older tick, or a stamp between two ticks, is dropped and
        counted under the input's topic, and so is the oldest of the inputs held
        far ahead when one more comes."""
        if inbox.grid is None:
            inbox.grid = self.tick_grid  # an inbox made without one ticks on the node's period
        stamp_ns = msg.stamp_ns
        filed = inbox.put(channel, stamp_ns, msg)
        if filed is DUE or filed is HELD or filed is AHEAD:
            return True
        if filed is REPEAT:
            self._answer_again(publisher, inbox.answer, stamp_ns)
        elif filed is STALE:
            self.count(f"{STALE_KEY}:{self.topic_in_hand}")  # a tick offered again, come late
        else:
            self._refuse_off_tick(inbox.dropped_ns, inbox.due_ns)
            return inbox.dropped_ns != stamp_ns  # one held far ahead made room for it
        return False

    def _refuse_off_tick(self, stamp_ns: int, due_ns: int) -> None:
        """An input dropped off the tick: stamped between two ticks, or the oldest of
        those held far ahead when one more came."""
        topic = self.topic_in_hand
        key = f"{OFF_TICK_KEY}:{topic}"
        self.count(key)
        self.warn_limited(key, lambda: (
            f"{topic}: dropped a message stamped {stamp_ns * 1e-9:.3f} s: the tick due is "
            f"t = {due_ns * 1e-9:.3f} s; {self.counts[key]} so far"))

    def _answer_again(self, publisher: BusPublisher, answer: Any, stamp_ns: int) -> None:
        # At most once per offer of the tick: it reaches a node on each of its inputs.
        now = time.monotonic()
        if answer is None or (stamp_ns == self._resent[0] and now - self._resent[1] < RESEND_GAP_S):
            return
        self._resent = (stamp_ns, now)
        self.count("answers_repeated")
        publisher.publish(answer)

    def count(self, name: str, by: int = 1) -> None:
        """Add to one of the node's counts."""
        self.counts[name] = self.counts.get(name, 0) + by

    def warn_limited(self, key: str, text: str | Callable[[], str],
                     period_s: float = 1.0) -> None:
        """A warning that repeats at most once per ``period_s`` of wall time for
        each ``key``: the first at once. (rclpy's ``throttle_duration_sec`` limits
        per line of code: two sensors' rejections would share one budget.) ``text``
        may be a function, called only when the line is written."""
        now = time.monotonic()
        if now - self._last_logged.get(key, -math.inf) < period_s:
            return
        self._last_logged[key] = now
        self.get_logger().warning(text if isinstance(text, str) else text())

    def _every_second(self) -> None:
        for publisher in self._bus_publishers:
            publisher.refresh()
        self.publish_diagnostics()

    def publish_diagnostics(self, message: str = "") -> None:
        """This node's counts on ``/diagnostics``, one ``DiagnosticStatus``."""
        if not self.context.ok():
            return
        skipped = sum(inbox.skipped_ticks for inbox in self._inboxes)
        if skipped:
            self.counts["ticks_skipped"] = skipped
        refused = sum(v for k, v in self.counts.items()
                      if k.endswith(REFUSED_SUFFIXES) or k.startswith((FOREIGN, OFF_TICK_KEY)))
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN if refused else DiagnosticStatus.OK,
            name=self.get_fully_qualified_name(), hardware_id=self.ROLE,
            message=message or (f"{refused} inputs refused" if refused else "ok"),
            values=[KeyValue(key=k, value=str(v)) for k, v in sorted(self.counts.items())]
            + [KeyValue(key=registry.MATCHED_KEY,
                        value="yes" if self.publishers_matched else "no")])
        report = DiagnosticArray(status=[status])
        report.header.stamp = self._clock.now().to_msg()
        self._diagnostics.publish(report)

    # --- to implement -------------------------------------------------------------

    def build(self, values: dict[str, Any]) -> Any:
        """Turn flat parameters into the node's core objects; raise ParameterError."""
        raise NotImplementedError

    def apply(self, config: Any) -> None:
        """Start using a configuration built by :meth:`build` at run time."""
        self.config = config

    #: Set by a node whose work is over (the plant at the scenario's end): its
    #: executable then exits once what it published is delivered.
    done = False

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


#: Parameters rclpy gives a node besides those of the YAML.
ROS_PARAMETERS = ("use_sim_time", "start_type_description_service", "qos_overrides.*")


def check_command_line(role: str, args: list[str]) -> None:
    """Read every ``--params-file`` of a command line as the core does, and every
    ``-p name:=value``, so that a missing file, broken YAML, a key left without a
    value or an unknown key (with the closest known name) is one clear line; rcl
    would stop with a traceback, or ignore the key without a word."""
    known = {key for values in load_parameter_file(config_path("default")).values()
             for key in values}
    own = set(default_values(role))
    for index, arg in enumerate(args[:-1]):
        value = args[index + 1]
        if arg == "--params-file":
            sections = load_parameter_file(value)
            for pattern, values in sections.items():
                for key, item in values.items():
                    if item is None:
                        raise ParameterError(f"parameter '{key}' of '{pattern}' in {value} "
                                             "has no value")
            if node_parameters(sections, role).get("use_sim_time") is False:
                raise ParameterError(f"{value}: {SIM_TIME_ONLY}")
            check_known_keys(sections, source=value)
        elif arg in ("-p", "--param") and ":=" in value:
            name, text = value.split(":=", 1)
            if name == "use_sim_time" and yaml.safe_load(text or "~") is False:
                raise ParameterError(SIM_TIME_ONLY)
            if name in own or name in known or any(fnmatchcase(name, pattern)
                                                   for pattern in ROS_PARAMETERS):
                continue
            close = difflib.get_close_matches(name, sorted(own), n=1)
            hint = f"did you mean '{close[0]}'?" if close else "it is not a parameter of it"
            raise ParameterError(f"unknown parameter '{name}' for the {role} node: {hint}")


def spin_node(node: Node, stop: Callable[[], bool] = lambda: False) -> None:
    """Spin one node until shutdown, ``stop()``, or until it is ``done``; then wait
    (briefly) until its reliable messages are delivered."""
    executor = make_executor(node.context)
    executor.add_node(node)
    try:
        while node.context.ok() and not stop() and not getattr(node, "done", False):
            executor.spin_once(timeout_sec=0.1)
        if getattr(node, "done", False):
            for publisher in node.publishers:
                publisher.wait_for_all_acked(Duration(seconds=1.0))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        executor.shutdown(timeout_sec=0)


def run_node(factory: Callable[[], Node], role: str, args: list[str] | None = None,
             refuse: Callable[[], str | None] | None = None) -> int:
    """Entry point body of a node executable.

    A bad parameter or parameter file gives one line on stderr and exit code 2,
    never a traceback, and so does ``refuse()`` when it says why the node must not
    start. Ctrl-C and SIGTERM end it quietly, with 130 and 143 as any program a
    signal ends: only a node whose work is done (the plant at the scenario's end)
    exits with 0, so a bringup tells the two apart. A signal is noted, never
    raised inside a callback: the spin loop ends on it between two callbacks,
    and no context is shut down under a publishing one.
    """
    signals.install()
    with signals.deferred():
        code = _run_node(factory, role, sys.argv if args is None else args, refuse)
    signum = signals.requested()
    return 128 + signum if signum and code == 0 else code


def _run_node(factory: Callable[[], Node], role: str, args: list[str],
              refuse: Callable[[], str | None] | None = None) -> int:
    try:
        check_command_line(role, args)
        reason = refuse() if refuse is not None else None
        if reason:
            print(f"{role}: error: {reason}", file=sys.stderr)
            return 2
        rclpy.init(args=args, signal_handler_options=rclpy.signals.SignalHandlerOptions.NO)
    except ParameterError as error:
        print(f"{role}: error: {str(error).splitlines()[0]}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 0  # the signal's exit code is run_node's
    except Exception as error:  # noqa: BLE001 - rcl's errors for bad --ros-args
        print(f"{role}: error: {str(error).splitlines()[0]}", file=sys.stderr)
        return 2
    node = None
    try:
        node = factory()
        # The node lives as long as the process: spare the garbage collector from
        # walking it (and rclpy, numpy, scipy) at every collection.
        gc.collect()
        gc.freeze()
        spin_node(node, lambda: signals.requested() is not None)
    except ParameterError as error:
        print(f"{role}: error: {error}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            on_exit = getattr(node, "on_exit", None)
            if on_exit is not None:
                on_exit()
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
