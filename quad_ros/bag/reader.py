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

"""Reading a bag back: its messages and what its metadata says.

:func:`open_bag` and :func:`bag_messages` read a bag whatever is on disk: a
folder without a bag, an empty file, one that is no MCAP file, a file cut
short (no summary or no ``metadata.yaml``: what SIGKILL or a power cut
leaves) or damaged bytes each raise :class:`BagUnreadable` with one line, the
cut ones pointing to ``quad-ros bag repair``, never an error of the reading
library.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any, NamedTuple

import yaml
from rosbags.rosbag2 import Reader

from quad_ros.bag.format import typestore
from quad_ros.bag.repair import MAGIC, OP_FOOTER, NotABag, bag_file

#: An MCAP footer record (opcode, length, summary start, summary offset start,
#: CRC), then the closing magic: the last bytes of a file its writer closed.
_FOOTER_TAIL = 1 + 8 + 8 + 8 + 4 + len(MAGIC)


class BagUnreadable(ValueError):
    """A bag that cannot be read back; the message is one line. ``cut``: it looks cut
    short, which ``quad-ros bag repair`` mends."""

    def __init__(self, message: str, *, cut: bool = False) -> None:
        super().__init__(message)
        self.cut = cut


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split())
    return f"{type(error).__name__}: {text}" if text else type(error).__name__


def _cut(folder: Path, why: str) -> BagUnreadable:
    return BagUnreadable(f"{folder}: {why}: the bag looks cut short (a recording that was "
                         f"killed, or lost power); `quad-ros bag repair {folder}` makes a "
                         "readable bag of its complete chunks", cut=True)


def check_bag(path: str | Path) -> list[Path]:
    """The bag folder's MCAP files, once the folder looks like a complete bag: MCAP
    files, none empty, each with its footer, and ``metadata.yaml`` beside them.

    Raises
    ------
    BagUnreadable
        Saying which of those is wrong (``cut`` for a missing footer or metadata).
    """
    folder = Path(path)
    files = sorted(folder.glob("*.mcap")) if folder.is_dir() else []
    if not files:
        try:
            bag_file(folder)  # says what the folder is, or holds instead
        except NotABag as error:
            raise BagUnreadable(f"no bag to read: {error}") from None
    for file in files:
        size = file.stat().st_size
        with file.open("rb") as stream:
            head = stream.read(len(MAGIC))
            if size == 0:
                raise BagUnreadable(f"{file} is empty: nothing was recorded in it")
            if head != MAGIC:
                raise BagUnreadable(f"{file} is not an MCAP file (it does not begin like one)")
            stream.seek(max(0, size - _FOOTER_TAIL))
            tail = stream.read(_FOOTER_TAIL)
        if len(tail) < _FOOTER_TAIL or tail[-len(MAGIC):] != MAGIC or tail[0] != OP_FOOTER:
            raise _cut(folder, f"{file.name} ends without its MCAP footer")
    if not (folder / "metadata.yaml").is_file():
        raise _cut(folder, "no metadata.yaml")
    return files


@contextmanager
def open_bag(path: str | Path) -> Iterator[Reader]:
    """A rosbags ``Reader`` of the bag folder, open; see :func:`check_bag`.

    Raises
    ------
    BagUnreadable
        If the folder holds no complete bag, or the reader refuses it.
    """
    check_bag(path)
    try:
        reader = Reader(path)
        reader.open()
    except Exception as error:  # noqa: BLE001  (a damaged summary or metadata fails
        # the reader in ways that are no closed list: each is one line here)
        raise BagUnreadable(f"{path} cannot be read: {_one_line(error)}") from error
    try:
        yield reader
    finally:
        reader.close()


def bag_messages(reader: Reader, connections: Any = None) -> Iterator[tuple[Any, int, bytes]]:
    """``(connection, log time ns, CDR bytes)`` of every message, in log-time order, as
    ``reader.messages`` gives them; an error of the reader on damaged bytes (a length
    or an offset that a flipped bit changed, a chunk that does not decompress) is
    raised as :class:`BagUnreadable`, once the messages before it were given."""
    messages = iter(reader.messages() if connections is None
                    else reader.messages(connections=connections))
    while True:
        try:
            item = next(messages)
        except StopIteration:
            return
        except Exception as error:  # noqa: BLE001  (as in open_bag)
            raise BagUnreadable(f"{reader.path} is damaged: {_one_line(error)}") from error
        yield item


class BagMessage(NamedTuple):
    """One message read back from a bag."""

    topic: str
    msgtype: str
    timestamp_ns: int
    message: Any


def read_bag(path: str | Path, topics: Iterable[str] | None = None) -> list[BagMessage]:
    """Read every message of a bag, in log-time order.

    Messages are deserialised with the rosbags type store, not rclpy: the
    check is independent of the library that wrote the bytes, and it works
    where rclpy is not installed. Field names are the ROS ones
    (``msg.header.stamp.sec``); fixed and numeric arrays come back as numpy
    arrays.

    Parameters
    ----------
    path : str or pathlib.Path
        The bag folder (with ``metadata.yaml``).
    topics : iterable of str, optional
        Only these topics; all by default.

    Returns
    -------
    list of BagMessage
        ``(topic, msgtype, timestamp_ns, message)`` tuples.
    """
    store = typestore()
    wanted = None if topics is None else set(topics)
    out = []
    with Reader(path) as reader:
        connections = [c for c in reader.connections if wanted is None or c.topic in wanted]
        for connection, timestamp, data in reader.messages(connections=connections):
            message = store.deserialize_cdr(data, connection.msgtype)
            out.append(BagMessage(connection.topic, connection.msgtype, timestamp, message))
    return out


def bag_info(path: str | Path) -> dict[str, Any]:
    """Summarise a bag from its ``metadata.yaml``, as ``ros2 bag info`` does.

    Returns
    -------
    dict
        ``version``, ``storage``, ``message_count``, ``duration_ns`` and
        ``topics``: topic name to ``(msgtype, message_count)``.
    """
    text = (Path(path) / "metadata.yaml").read_text()
    info = yaml.safe_load(text)["rosbag2_bagfile_information"]
    return {
        "version": info["version"],
        "storage": info["storage_identifier"],
        "message_count": info["message_count"],
        "duration_ns": info["duration"]["nanoseconds"],
        "topics": {t["topic_metadata"]["name"]: (t["topic_metadata"]["type"], t["message_count"])
                   for t in info["topics_with_message_count"]},
    }
