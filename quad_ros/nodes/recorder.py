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

"""The ``recorder`` node: records topics into a rosbag2 bag (MCAP), like ``ros2 bag record``.

Subscriptions are raw, so the CDR bytes the publishers sent go into the bag
unchanged. A message whose type begins with a stamp (a ``std_msgs/Header``, or
``rosgraph_msgs/Clock``: every stream of this graph) is logged at that stamp,
the sim time of the tick it belongs to, so the bag's log times are as
deterministic as its messages. Other messages are logged at their receive time
on the node clock, ``/clock`` time (the recorder runs on sim time, as
``ros2 bag record --use-sim-time`` does).

Given its topics (as the bringup gives the run's), the recorder writes only
the messages of the graph's own publishers (:mod:`quad_ros.ros.provenance`):
a foreign one is counted per topic (:attr:`Recorder.foreign_counts`, and on
``/diagnostics`` as ``foreign_messages:<topic>``), said once a second at
most with its publisher's name, and left out of the bag, so a run's bag and
figures are its graph's. Recording everything, it records everyone, as
``ros2 bag record -a`` does.

A full disk stops the recording: the bag is closed with what fit (see
:mod:`quad_ros.bag`), :attr:`Recorder.stopped` says why, and the node's
executable exits with code 1.

Parameters: ``output`` (bag folder; empty gives ``rosbag2_<date>-<time>`` in
the working directory, as ``ros2 bag record`` names it) and ``topics`` (string
array of topic names; empty means every topic of the graph, found again every
``discovery_period_s`` as nodes come and go).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden

from quad_ros.bag.writer import BagStopped, BagWriter
from quad_ros.bag.format import typestore
from quad_ros.ros.qos import compatible_qos
from quad_ros.ros.message_types import import_message_type
from quad_ros.ros.executor import make_executor, spin_until
from quad_ros.ros import codecs, provenance
from quad_ros.ros.codecs import header_stamp_ns
from quad_ros.ros.qos import STREAM_QOS

#: Wall seconds between two ``/diagnostics`` reports of the foreign messages left out.
REPORT_PERIOD_S = 1.0
#: The prefix of the count of foreign messages of a topic (as the nodes count them).
FOREIGN = "foreign_messages"

#: Topics left out when recording everything (``ros2 bag record -a`` keeps
#: them; here they are only noise).
DEFAULT_EXCLUDE = ("/rosout", "/parameter_events", "/diagnostics")


def begins_with_stamp(msgtype: str) -> bool:
    """Whether messages of ``msgtype`` start with a ``builtin_interfaces/Time``: a
    ``std_msgs/Header`` first, or a ``rosgraph_msgs/Clock``."""
    fields = typestore().fielddefs.get(msgtype)
    if not fields or not fields[1]:
        return False
    first_type = fields[1][0][1][1]
    return first_type in ("std_msgs/msg/Header", "builtin_interfaces/msg/Time")


class Recorder(Node):
    """Record topics of the graph into a :class:`~quad_ros.bag.writer.BagWriter`.

    A topic is subscribed once it has a publisher, with a QoS that publisher
    can serve: reliable, and transient local when it offers it (the planned
    ``path`` is latched). Publishers that appear later with another QoS
    keep the subscription made for the first ones.

    Parameters
    ----------
    output : str or pathlib.Path, optional
        Bag folder; overrides the ``output`` parameter.
    topics : sequence, optional
        Topic names or ``(name, type)`` pairs; overrides the ``topics``
        parameter. Empty or ``None`` (and an empty parameter) means all.
    writer : BagWriter, optional
        Write into this bag instead of creating one at ``output``.
    use_sim_time : bool or None
        Stamp with ``/clock`` time (default) or wall time; ``None`` takes
        the ``use_sim_time`` parameter as configured.
    depth : int
        History depth of each subscription: room for bursts a slow
        recorder has not written yet.
    discovery_period_s : float
        Wall-clock seconds between two looks at the graph.
    exclude : sequence of str
        Topics not recorded when recording everything.
    own_only : bool or None
        Write only the messages of the graph's own publishers; ``None`` (the
        default) means so when given topics, not when recording everything.
    **kwargs
        Passed to :class:`rclpy.node.Node` (``context``, ``namespace``,
        ``parameter_overrides``, ...).
    """

    def __init__(self, output: str | Path | None = None, topics: Sequence[Any] | None = None,
                 *, writer: BagWriter | None = None, use_sim_time: bool | None = True,
                 depth: int = 1000, discovery_period_s: float = 0.2,
                 exclude: Sequence[str] = DEFAULT_EXCLUDE, own_only: bool | None = None,
                 **kwargs: Any) -> None:
        if use_sim_time is not None:
            overrides = list(kwargs.pop("parameter_overrides", None) or [])
            overrides.append(Parameter("use_sim_time", Parameter.Type.BOOL, use_sim_time))
            kwargs["parameter_overrides"] = overrides
        super().__init__("recorder", **kwargs)
        output_parameter = self.declare_parameter("output", "")
        # Declared by type: an empty list default would make it a byte array.
        topics_parameter = self.declare_parameter("topics", Parameter.Type.STRING_ARRAY)
        if output is None:
            output = output_parameter.value or time.strftime("rosbag2_%Y_%m_%d-%H_%M_%S")
        if not topics:
            topics = topics_parameter.value or []

        self._wanted: dict[str, str | None] = {}
        for entry in topics:
            name, msgtype = (entry, None) if isinstance(entry, str) else entry
            self._wanted[self.resolve_topic_name(name)] = msgtype
        self._record_all = not self._wanted
        self._own_only = not self._record_all if own_only is None else own_only
        self._bus: Any = None
        #: Foreign messages left out of the bag, by topic.
        self.foreign_counts: dict[str, int] = {}
        self._reported: dict[str, int] = {}
        self._last_warned: dict[str, float] = {}
        self._diagnostics = self.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self._exclude = set(exclude)
        self._depth = depth
        self._bag = writer if writer is not None else BagWriter(output)
        self._recorded: dict[str, Any] = {}
        self._received: dict[str, int] = {}
        self._skipped: set[str] = set()
        self._watchers: dict[str, list[Any]] = {}
        self._latest: dict[str, int] = {}
        self._closed = False

        self.get_logger().info(
            f"recording {'all topics' if self._record_all else ', '.join(self._wanted)} "
            f"to {self._bag.path}")
        # Wall-clock polling: the sim clock may not run yet, or run very fast.
        wall = Clock(clock_type=ClockType.STEADY_TIME)
        self._timer = self.create_timer(discovery_period_s, self._discover, clock=wall)
        self._report_timer = self.create_timer(REPORT_PERIOD_S, self.report_foreign, clock=wall)
        self._discover()

    @property
    def path(self) -> Path:
        """The bag folder."""
        return self._bag.path

    @property
    def recorded_topics(self) -> dict[str, str]:
        """Type of each topic subscribed so far, by name."""
        return self._bag.topics

    @property
    def received_counts(self) -> dict[str, int]:
        """Messages received so far, by topic (some may still be on their way to disk)."""
        return dict(self._received)

    @property
    def subscriptions_by_topic(self) -> dict[str, Any]:
        """The recorder's middleware subscription of each topic, by name."""
        return dict(self._recorded)

    @property
    def latest_stamps_ns(self) -> dict[str, int]:
        """The newest header stamp received on each stamped topic, ns."""
        return self._latest

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far, by topic (final once :meth:`close` returned)."""
        return self._bag.message_counts

    @property
    def stopped(self) -> str | None:
        """Why recording stopped early (a full disk), with where the bag ends
        (``"no space left on device (bag closed at t = 12.3 s)"``), or ``None``."""
        reason, report = self._bag.stopped, self._bag.stop_report
        if reason is None or report is None:  # None, or why the bag was left open
            return reason
        if report.end_ns is None:
            return f"{reason} (bag closed empty)"
        return f"{reason} (bag closed at t = {report.end_ns * 1e-9:.1f} s)"

    def watch(self, name: str, callback: Any) -> None:
        """Also hand the bytes of every message recorded on ``name`` to ``callback``
        (a bringup following the run needs no subscription of its own)."""
        self._watchers.setdefault(self.resolve_topic_name(name), []).append(callback)

    def close(self) -> None:
        """Stop recording and finalise the bag (MCAP summary and ``metadata.yaml``).

        Safe to call more than once; called by :func:`main` on shutdown and
        on Ctrl-C.
        """
        if self._closed:
            return
        self.report_foreign()
        self._closed = True
        self._timer.cancel()
        self._report_timer.cancel()
        for subscription in self._recorded.values():
            self.destroy_subscription(subscription)
        self._recorded.clear()
        self._bag.close()
        counts = self._bag.message_counts
        wrote = f"wrote {sum(counts.values())} messages on {len(counts)} topics to {self._bag.path}"
        if self.stopped:
            self.get_logger().error(f"recording stopped: {self.stopped}; {wrote}")
        else:
            self.get_logger().info(wrote)

    def record_bus(self, bus: Any, topics: dict[str, str]) -> None:
        """Record these topics (absolute name -> type) from a local bus as well as
        from the middleware (see :mod:`quad_ros.ros.bus`).

        Each record from the bus is encoded here into the CDR bytes a middleware
        subscription would have handed over (:mod:`quad_ros.ros.codecs`) and logged at
        its header stamp, the tick it belongs to. The middleware subscription
        records what publishers outside this process send on the same topics.
        """
        write = self._bag.write
        received = self._received
        latest = self._latest
        self._bus = bus
        for name, msgtype in topics.items():
            self._bag.add_topic(name, msgtype, [STREAM_QOS])
            received[name] = 0
            codec = codecs.CODECS[msgtype]
            encode = codec.encode

            def on_record(record: Any, name: str = name, encode=encode) -> None:
                if not self._closed:
                    stamp = record.stamp_ns
                    try:
                        write(name, stamp, encode(record))
                    except BagStopped:
                        return  # reported by close() and `stopped`
                    received[name] += 1
                    if stamp > latest.get(name, -1):
                        latest[name] = stamp

            bus.subscribe(name, on_record)
            bus.local_subscriptions[name] += 1
            self._recorded[name] = self._raw_subscription(
                codec.msg_class(), name, True, STREAM_QOS, bus)

    def _raw_subscription(self, msg_class: Any, name: str, stamped: bool, qos: Any,
                          bus: Any) -> Any:
        """The middleware subscription recording ``name`` (see :meth:`_writer_of`)."""
        origin = provenance.TopicOrigin(name, bus)
        origin.subscription = self.create_subscription(
            msg_class, name, provenance.with_message_info(self._writer_of(name, stamped, origin)),
            qos, raw=True, event_callbacks=SubscriptionEventCallbacks(matched=origin.on_matched))
        return origin.subscription

    def _writer_of(self, name: str, stamped: bool, origin: provenance.TopicOrigin) -> Any:
        """The callback recording the raw bytes of ``name``: logged at their header
        stamp when ``stamped``, else at the receive time; with a local bus, what the
        bus brought already is skipped; with ``own_only``, what ``origin`` says is
        foreign is counted and skipped."""
        write = self._bag.write
        clock = self.get_clock()
        received = self._received
        latest = self._latest
        watchers = self._watchers.setdefault(name, [])
        bus = origin.bus
        own_only = self._own_only

        def on_message(data: bytes, info: dict[str, Any]) -> None:
            if self._closed or (bus is not None and bus.is_echo(name, data)):
                return
            if own_only and not origin.own(info, data):
                self._left_out(name)
                return
            stamp = header_stamp_ns(data) if stamped else None
            if stamp is None:
                stamp = clock.now().nanoseconds
            elif stamp > latest.get(name, -1):
                latest[name] = stamp
            try:
                write(name, stamp, data)
            except BagStopped:
                return  # reported by close() and `stopped`
            received[name] += 1
            for watcher in watchers:
                watcher(data)

        return on_message

    def _left_out(self, name: str) -> None:
        """A foreign message on ``name``: counted, said once a second at most."""
        count = self.foreign_counts[name] = self.foreign_counts.get(name, 0) + 1
        now = time.monotonic()
        if now - self._last_warned.get(name, -REPORT_PERIOD_S) >= REPORT_PERIOD_S:
            self._last_warned[name] = now
            self.get_logger().warning(
                f"{name}: not recording a message of "
                f"{provenance.foreign_publishers(self, name, self._bus)}, not a publisher of "
                f"this graph; {count} so far")

    def report_foreign(self) -> None:
        """The foreign messages left out, per topic, on ``/diagnostics`` (the bringup
        of ``--processes`` collects the nodes' counts from there), when they changed."""
        if self._closed or self.foreign_counts == self._reported or not self.context.ok():
            return
        self._reported = dict(self.foreign_counts)
        status = DiagnosticStatus(
            level=DiagnosticStatus.WARN, name=self.get_fully_qualified_name(),
            hardware_id="recorder",
            message=f"{sum(self._reported.values())} foreign messages not recorded",
            values=[KeyValue(key=f"{FOREIGN}:{topic}", value=str(count))
                    for topic, count in sorted(self._reported.items())])
        self._diagnostics.publish(DiagnosticArray(status=[status]))

    def _discover(self) -> None:
        """Subscribe to the wanted topics that now have a publisher."""
        if self._closed or self._bag.stopped:
            return
        if self._record_all:
            candidates = {
                name: types[0] for name, types in self.get_topic_names_and_types()
                if name not in self._exclude and not topic_or_service_is_hidden(name)}
        else:
            candidates = dict(self._wanted)
        for name, msgtype in candidates.items():
            if name in self._recorded or name in self._skipped:
                continue
            publishers = self.get_publishers_info_by_topic(name)
            if publishers:
                self._subscribe(name, msgtype or publishers[0].topic_type, publishers)
        if not self._record_all and all(n in self._recorded or n in self._skipped
                                        for n in self._wanted):
            self._timer.cancel()

    def _subscribe(self, name: str, msgtype: str, publishers: list) -> None:
        try:
            msg_class = import_message_type(msgtype)
            self._bag.add_topic(name, msgtype, [p.qos_profile for p in publishers])
        except (ImportError, ValueError) as error:
            self.get_logger().warning(f"not recording {name}: {error}")
            self._skipped.add(name)
            return
        self._received[name] = 0
        self._recorded[name] = self._raw_subscription(
            msg_class, name, begins_with_stamp(msgtype), compatible_qos(publishers, self._depth),
            None)
        self.get_logger().debug(f"recording {name} [{msgtype}]")


def main(args: list[str] | None = None) -> int:
    """Run the ``recorder`` executable until Ctrl-C or shutdown.

    Returns
    -------
    int
        Exit code: 0; 1 if recording stopped (a full disk: the bag is closed
        with what fit); 2 with a one-line error if the bag folder exists or
        cannot be made.
    """
    rclpy.init(args=args)
    recorder = None
    code = 0
    try:
        recorder = Recorder(use_sim_time=True)
        executor = make_executor(recorder.context)
        executor.add_node(recorder)
        spin_until(executor, lambda: recorder.stopped is not None)
        code = 1 if recorder.stopped else 0
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except OSError as error:  # FileExistsError, or no room to start the bag
        print(f"recorder: error: {error}", file=sys.stderr)
        code = 2
    finally:
        if recorder is not None:
            recorder.close()
            recorder.destroy_node()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
