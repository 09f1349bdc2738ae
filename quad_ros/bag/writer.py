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

"""Write and read rosbag2 bags (version 9, MCAP storage) without a ROS install.

:class:`BagWriter` stores CDR bytes exactly as rclpy serialised them; message
definitions and type hashes come from the rosbags type store of ROS 2 Jazzy,
so ``ros2 bag info``, ``ros2 bag play`` and Foxglove read the result.

The bag survives Ctrl-C. The storage is written by a background thread, so a
``KeyboardInterrupt`` raised in the main thread can never land half-way
through a record; :meth:`BagWriter.close` (also run by the context manager,
on ``SystemExit`` and at interpreter exit) drains what was queued and writes
the MCAP summary and ``metadata.yaml``. SIGTERM ends a process without any
clean-up unless someone handles it: rclpy does after ``rclpy.init()``, and
:func:`sigterm_as_keyboard_interrupt` does for plain scripts.

What nothing can clean up after (SIGKILL, a power cut) leaves every complete
chunk on disk: the MCAP file is written unbuffered, each chunk reaching the
operating system whole and synced to the disk (``fdatasync``) as soon as it is
written, so ``quad-ros bag repair`` (:mod:`quad_ros.bag.repair`) rebuilds a
readable bag from them. A full disk (or any other error of the storage)
stops the recording instead: the bag is closed in place with the chunks that
were written, in room kept free for that (:data:`RESERVE_BYTES`, a file in the
bag folder while recording), :attr:`BagWriter.stopped` says why, and
:meth:`BagWriter.write` raises :class:`BagStopped`.
"""

from __future__ import annotations

import atexit
import contextlib
import errno
import io
import os
import queue
import threading
from collections import deque
from pathlib import Path
from typing import Any

from rosbags.interfaces import (Qos)
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode

from quad_ros.bag.repair import finalise_in_place
from quad_ros.bag.format import (BAG_VERSION, COMPRESSIONS, normalise_type_name, offered_qos,
                                 typestore)
from quad_ros.bag import RESERVE_NAME
from quad_ros.bag.format import sync_folder


#: Disk space held in the bag folder (``.bag_reserve``) while recording and given
#: back to close the bag: the summary of a bag takes about 200 bytes per MiB
#: chunk plus twice its metadata.yaml (a few kB), so this closes a bag of about
#: a GiB on a full disk.
RESERVE_BYTES = 256 * 1024


class BagStopped(OSError):
    """The bag's storage failed (a full disk): recording stopped, and the bag was
    closed with what was on disk (see :attr:`BagWriter.stopped`)."""


class _DurableFile:
    """The MCAP file, unbuffered: each write reaches the operating system whole or
    raises, so a process killed any time leaves every record written before on
    disk, and a failed write (a full disk) leaves nothing half-buffered behind."""

    def __init__(self, path: Path, offset: int) -> None:
        self._fd = os.open(path, os.O_WRONLY)
        os.lseek(self._fd, offset, os.SEEK_SET)
        self._position = self._synced = offset

    def write(self, data: Any) -> int:
        view = memoryview(data).cast("B")
        total = len(view)
        while view:
            written = os.write(self._fd, view)
            view = view[written:]
            self._position += written
        return total

    def tell(self) -> int:
        return self._position

    def sync(self) -> None:
        """Flush what was written to the disk, so it outlives a power cut."""
        if self._position != self._synced and self._fd >= 0:
            os.fdatasync(self._fd)
            self._synced = self._position

    def close(self) -> None:
        if self._fd >= 0:
            try:
                self.sync()  # the summary, written last
            finally:
                fd, self._fd = self._fd, -1
                os.close(fd)


def _make_reserve(path: Path, size: int) -> None:
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
    try:
        try:
            os.posix_fallocate(fd, 0, size)
        except OSError as error:
            if error.errno not in (errno.EOPNOTSUPP, errno.EINVAL, errno.ENOSYS):
                raise
            os.write(fd, bytes(size))  # no fallocate here: real zeros hold the room
    finally:
        os.close(fd)


_CLOSE = object()
_open_writers: set[BagWriter] = set()

#: Queued messages that wake the storage thread. It sleeps in between: a thread
#: woken for every message would take the GIL each time the node code releases
#: it (numpy's BLAS calls do), which made the filter's small products 3–4× slower.
WRITE_BATCH = 512

# The main thread wakes the storage thread through a queue.SimpleQueue, never
# through threading.Event or Condition: those take a Python-level lock, and a
# signal handler raising KeyboardInterrupt just after the lock is acquired
# leaves it held for good, so close() then waits on it forever. SimpleQueue's
# put() is one C call that holds no lock when it returns.
_RING = None


@atexit.register
def _close_open_writers() -> None:
    for writer in list(_open_writers):
        writer.close()


class BagWriter:
    """A rosbag2 bag, version 9 with MCAP storage, written from raw CDR bytes.

    Parameters
    ----------
    path : str or pathlib.Path
        The bag folder; it must not exist yet.
    compression : {None, "zstd"}, optional
        ``"zstd"`` compresses MCAP chunks (the file stays a plain ``.mcap``).

    Raises
    ------
    FileExistsError
        If ``path`` exists.

    Examples
    --------
    >>> with BagWriter("out/bag") as bag:                    # doctest: +SKIP
    ...     bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    ...     bag.write("/clock", 1_000_000, serialize_message(clock))
    """

    def __init__(self, path: str | Path, *, compression: str | None = None) -> None:
        if compression not in COMPRESSIONS:
            raise ValueError(f"compression must be one of {COMPRESSIONS}, not {compression!r}")
        self.path = Path(path)
        if self.path.exists():
            raise FileExistsError(f"bag folder {self.path} exists already, not overwriting it")
        self._writer = Writer(self.path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
        if compression == "zstd":
            self._writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        self._writer.open()
        self._reserve = self.path / RESERVE_NAME
        try:
            self._file = self._make_durable()
            _make_reserve(self._reserve, RESERVE_BYTES)
            sync_folder(self.path)
            sync_folder(self.path.parent)
        except OSError as error:
            self._abandon()
            raise OSError(error.errno, f"cannot start bag {self.path}: {error.strerror}") from None
        self._connections: dict[str, Any] = {}
        self._counts: dict[str, int] = {}
        self._queue: deque = deque()  # appends and pops are atomic: no lock needed
        self._doorbell: queue.SimpleQueue = queue.SimpleQueue()
        self._error: BaseException | None = None
        self._stopped: str | None = None
        self._stop_errno = 0
        self._stop_report: Any = None
        self._closed = False
        self._thread = threading.Thread(target=self._drain, name="bag-writer", daemon=True)
        self._thread.start()
        _open_writers.add(self)

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc_info: Any) -> None:
        self.close()

    @property
    def topics(self) -> dict[str, str]:
        """Message type of each topic added, by topic name."""
        return {name: conn.msgtype for name, conn in self._connections.items()}

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written to storage so far, by topic (queued ones not yet counted);
        once :attr:`stopped`, the messages in the closed bag."""
        return dict(self._counts)

    @property
    def stopped(self) -> str | None:
        """Why the storage stopped recording (``"no space left on device"``), or
        ``None``. Once set, the bag is closed and readable."""
        return self._stopped

    @property
    def stop_report(self) -> Any:
        """Once :attr:`stopped`: what the closed bag holds (a
        :class:`quad_ros.bag.repair.RepairReport`: messages, counts, ``end_ns``),
        or ``None`` if it could not be closed."""
        return self._stop_report

    def add_topic(self, name: str, msgtype: str, qos: Any = None) -> None:
        """Declare a topic before writing to it.

        Parameters
        ----------
        name : str
            Fully qualified topic name, e.g. ``/quad/imu/data``.
        msgtype : str
            ROS 2 type name, e.g. ``sensor_msgs/msg/Imu`` (``sensor_msgs/Imu``
            is accepted too). It must be in the Jazzy type store.
        qos : optional
            The profiles the publishers offered; see :func:`offered_qos`.

        Raises
        ------
        ValueError
            If the topic was added already, the type is unknown or the bag is closed.
        """
        if self._closed:
            raise ValueError(f"bag {self.path} is closed")
        if self._stopped is not None:
            raise ValueError(f"bag {self.path} stopped: {self._stopped}")
        if name in self._connections:
            raise ValueError(f"topic {name} is in the bag already")
        msgtype = normalise_type_name(msgtype)
        store = typestore()
        if msgtype not in store.fielddefs:
            raise ValueError(f"{msgtype} is not a ROS 2 Jazzy message type known to rosbags")
        # Topics are added from the caller's thread while the storage thread
        # may be writing: the connection is made by that thread, in order.
        done: queue.SimpleQueue = queue.SimpleQueue()
        self._queue.append((self._add_connection, (name, msgtype, offered_qos(qos), done)))
        self._doorbell.put(_RING)
        done.get()
        self._raise_error()
        if self._stopped is not None:
            raise ValueError(f"bag {self.path} stopped: {self._stopped}")

    def write(self, topic: str, timestamp_ns: int, data: bytes) -> None:
        """Queue one serialised message for writing.

        Parameters
        ----------
        topic : str
            A topic given to :meth:`add_topic`.
        timestamp_ns : int
            Receive time in nanoseconds (the bag's log time).
        data : bytes
            The CDR bytes, as from ``rclpy.serialization.serialize_message``
            or a ``raw=True`` subscription. They are stored unchanged.

        Raises
        ------
        BagStopped
            Once the storage stopped (see :attr:`stopped`).
        """
        self._raise_error()
        if self._closed:
            raise ValueError(f"bag {self.path} is closed")
        if self._stopped is not None:
            raise BagStopped(self._stop_errno, f"bag {self.path} stopped recording: "
                                               f"{self._stopped}")
        connection = self._connections.get(topic)
        if connection is None:
            raise ValueError(f"topic {topic} was not added to bag {self.path}")
        timestamp_ns = int(timestamp_ns)
        if timestamp_ns < 0:
            raise ValueError(f"negative timestamp {timestamp_ns} on {topic}")
        if not isinstance(data, bytes):
            data = bytes(data)
        self._queue.append((connection, timestamp_ns, data))
        # The thread sleeps only once the queue is empty, so the length passes
        # WRITE_BATCH exactly; ringing once there keeps the doorbell short.
        if len(self._queue) == WRITE_BATCH:
            self._doorbell.put(_RING)

    def close(self) -> None:
        """Write what was queued, the MCAP summary and ``metadata.yaml``.

        Safe to call more than once. A second Ctrl-C while the queue drains is
        ignored, so the bag is always left readable. A bag that :attr:`stopped`
        is closed already: this returns without error.
        """
        if self._closed:
            return
        self._closed = True
        _open_writers.discard(self)
        self._queue.append(_CLOSE)
        self._doorbell.put(_RING)
        while self._thread.is_alive():
            try:
                self._thread.join()
            except KeyboardInterrupt:
                continue
        self._raise_error()

    def _add_connection(self, name: str, msgtype: str, qos: list[Qos],
                        done: queue.SimpleQueue) -> None:
        try:
            self._connections[name] = self._writer.add_connection(
                name, msgtype, typestore=typestore(), offered_qos_profiles=qos)
            self._counts[name] = 0
        finally:
            done.put(None)

    def _make_durable(self) -> _DurableFile:
        """Put an unbuffered file under rosbags' MCAP writer (its own is buffered)."""
        storage = self._writer.storage
        buffered = storage.bio
        if not isinstance(buffered, io.BufferedWriter):
            raise TypeError(f"unexpected rosbags MCAP writer: its file is a {type(buffered)}")
        buffered.flush()
        durable = _DurableFile(storage.path, buffered.tell())
        buffered.close()
        storage.bio = durable
        durable.sync()
        return durable

    def _abandon(self) -> None:
        """Undo a bag that could not start: its files and folder."""
        with contextlib.suppress(Exception):
            self._writer.storage.bio.close()
        self._writer.storage = None
        for leftover in (self._reserve, self.path / f"{self.path.name}.mcap"):
            with contextlib.suppress(OSError):
                leftover.unlink()
        with contextlib.suppress(OSError):
            self.path.rmdir()

    def _drain(self) -> None:
        """Storage thread: write what is queued, a batch per wake-up, until :meth:`close`."""
        pending = self._queue
        while True:
            self._doorbell.get()  # extra rings only cost an empty pass
            while pending:
                item = pending.popleft()
                if item is _CLOSE:
                    self._close_storage()
                    return
                if self._stopped is not None:  # drop what comes after a stop
                    if callable(item[0]):
                        item[1][-1].put(None)  # add_topic waits on it
                    continue
                try:
                    if callable(item[0]):
                        item[0](*item[1])
                    else:
                        connection, timestamp, data = item
                        self._writer.write(connection, timestamp, data)
                        self._counts[connection.topic] += 1
                except OSError as error:
                    self._stop(error)
                except Exception as error:  # the first one is reported on the next call
                    self._error = self._error or error
            if self._stopped is None:
                try:
                    self._file.sync()  # a chunk written in this pass outlives a power cut
                except OSError as error:
                    self._stop(error)

    def _close_storage(self) -> None:
        if self._stopped is not None:
            return  # closed when it stopped
        self._free_reserve()  # the room the summary is written in
        try:
            self._writer.close()
        except OSError as error:
            self._stop(error)
        except Exception as error:
            self._error = self._error or error

    def _free_reserve(self) -> None:
        with contextlib.suppress(OSError):
            self._reserve.unlink()

    def _stop(self, error: OSError) -> None:
        """The storage failed: close the bag in place with the chunks on disk."""
        reason = (error.strerror or str(error)).lower()
        self._stop_errno = error.errno or errno.EIO
        storage, self._writer.storage = self._writer.storage, None
        if storage is not None:
            with contextlib.suppress(OSError):
                storage.bio.close()
        self._free_reserve()
        try:
            report = finalise_in_place(self.path)
        except Exception as failure:
            self._stopped = (f"{reason}; the bag could not be closed ({failure}): "
                             f"run quad-ros bag repair {self.path}")
            return
        self._counts = {topic: report.counts.get(topic, 0) for topic in self._counts}
        self._stop_report = report
        self._stopped = reason  # last: a reader of it finds the counts final

    def _raise_error(self) -> None:
        if self._error is not None:
            error, self._error = self._error, None
            raise RuntimeError(f"writing bag {self.path} failed: {error}") from error
