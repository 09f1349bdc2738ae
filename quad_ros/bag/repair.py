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

"""Repair a rosbag2 MCAP bag cut short: ``quad-ros bag repair DIR``.

A recording ended by SIGKILL, a power cut or a full disk leaves an MCAP file
without its summary and footer, and a bag folder without ``metadata.yaml``:
rosbags, the mcap library and ``ros2 bag`` refuse it, though every chunk
written before the end is intact on disk. This module reads such a file from
its start, record by record: it keeps the schemas, the channels and every
complete chunk (checked: its length, its decompressed size, its CRC when the
writer stored one, and every record inside), and stops at the first record
that is cut or does not parse. The bytes kept are the file's own, unchanged;
a new summary (schemas, channels, chunk indexes, statistics) and footer are
appended to them, and ``metadata.yaml`` is written as the recorder writes it
(each topic's type, offered QoS profiles and message count; start and
duration), which is what ``ros2 bag reindex`` rebuilds for a bag.

By default the original file is kept as ``<name>.mcap.broken`` beside the
repaired ``<name>.mcap``: like ``ros2 bag reindex``, nothing recorded is
touched. ``--in-place`` cuts the file at the end of what is kept and appends
the summary there, for a disk with no room for a copy; the bag writer does
this itself when the disk fills (see :mod:`quad_ros.bag`).
"""

from __future__ import annotations

import errno
import os
import struct
import sys
from binascii import crc32
from dataclasses import dataclass, field
from io import BytesIO, StringIO
from pathlib import Path
from typing import Any, BinaryIO

from rosbags.rosbag2.metadata import dump_qos_v9, parse_qos
from ruamel.yaml import YAML

from quad_ros.bag import BROKEN_SUFFIX, RESERVE_NAME
from quad_ros.bag.format import BAG_VERSION, sync_folder, typestore


#: What starts and ends every MCAP file.
MAGIC = b"\x89MCAP0\r\n"

# The opcodes of the MCAP records (https://mcap.dev/spec).
OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE = 0x01, 0x02, 0x03, 0x04, 0x05
OP_CHUNK, OP_MESSAGE_INDEX, OP_CHUNK_INDEX, OP_STATISTICS = 0x06, 0x07, 0x08, 0x0B
OP_METADATA, OP_METADATA_INDEX, OP_SUMMARY_OFFSET, OP_DATA_END = 0x0C, 0x0D, 0x0E, 0x0F

#: Records a writer writes once it closes the file: a scan stops at them.
_CLOSING = frozenset((OP_DATA_END, OP_METADATA, OP_FOOTER, OP_CHUNK_INDEX, OP_STATISTICS,
                      OP_SUMMARY_OFFSET, OP_METADATA_INDEX))
_RECORD = struct.Struct("<BQ")
_FOOTER_LENGTH = 9 + 20 + len(MAGIC)
_CHUNK_HEAD = struct.Struct("<QQQI")
_MESSAGE_HEAD = struct.Struct("<HIQQ")


class NotABag(ValueError):
    """The folder holds no MCAP bag this module can read."""


class NothingToRepair(ValueError):
    """The bag is complete already."""


@dataclass
class Schema:
    id: int
    name: str
    encoding: str
    data: bytes


@dataclass
class Channel:
    id: int
    schema_id: int
    topic: str
    message_encoding: str
    metadata: dict[str, str]


@dataclass
class Chunk:
    """One complete chunk record of the file and the message indexes after it."""

    start: int
    length: int
    message_start_time: int
    message_end_time: int
    compression: str
    compressed_size: int
    uncompressed_size: int
    counts: dict[int, int]
    index_offsets: dict[int, int] = field(default_factory=dict)
    index_length: int = 0
    #: Its message indexes were cut: the repair writes them.
    needs_index: bool = False

    @property
    def end(self) -> int:
        return self.start + self.length

    @property
    def indexed(self) -> bool:
        """Every channel of the chunk has its message index after it."""
        return set(self.index_offsets) == set(self.counts)


@dataclass
class McapScan:
    """What a read of an MCAP file from its start found."""

    path: Path
    size: int
    profile: str
    library: str
    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    chunks: list[Chunk]
    #: Bytes from the start that hold only complete records worth keeping.
    good_end: int
    #: The file ends with a valid footer: it was closed.
    finalised: bool
    #: Why the read stopped before the end of the file, if it did.
    problem: str | None

    @property
    def counts(self) -> dict[int, int]:
        """Messages by channel id, in the chunks kept."""
        counts = {cid: 0 for cid in self.channels}
        for chunk in self.chunks:
            for cid, count in chunk.counts.items():
                counts[cid] += count
        return counts

    @property
    def message_count(self) -> int:
        return sum(sum(chunk.counts.values()) for chunk in self.chunks)

    @property
    def start_ns(self) -> int | None:
        return min((c.message_start_time for c in self.chunks), default=None)

    @property
    def end_ns(self) -> int | None:
        return max((c.message_end_time for c in self.chunks), default=None)


@dataclass
class RepairReport:
    """What a repair kept, and where it put the files."""

    folder: Path
    file: Path
    #: The original file, when a repaired copy was written beside it.
    kept: Path | None
    messages: int
    #: Messages kept on each topic.
    counts: dict[str, int]
    dropped_bytes: int
    start_ns: int | None
    end_ns: int | None
    problem: str | None

    def line(self) -> str:
        """``recovered N messages on M topics (K bytes dropped at the end)``."""
        return (f"recovered {self.messages} messages on {len(self.counts)} topics "
                f"({self.dropped_bytes} bytes dropped at the end)")


class _Cut(Exception):
    """A record that ends past the data or does not parse: reading stops before it."""


def _string(data: bytes | memoryview, pos: int) -> tuple[str, int]:
    if pos + 4 > len(data):
        raise _Cut("string length past the end")
    (length,) = struct.unpack_from("<I", data, pos)
    pos += 4
    if pos + length > len(data):
        raise _Cut("string past the end")
    return bytes(data[pos:pos + length]).decode(), pos + length


def _string_map(data: bytes | memoryview, pos: int) -> tuple[dict[str, str], int]:
    if pos + 4 > len(data):
        raise _Cut("map length past the end")
    (length,) = struct.unpack_from("<I", data, pos)
    pos += 4
    end = pos + length
    if end > len(data):
        raise _Cut("map past the end")
    out = {}
    while pos < end:
        key, pos = _string(data, pos)
        value, pos = _string(data, pos)
        out[key] = value
    if pos != end:
        raise _Cut("map length does not match its entries")
    return out, pos


def _parse_schema(body: bytes | memoryview) -> Schema:
    if len(body) < 2:
        raise _Cut("schema record too short")
    (sid,) = struct.unpack_from("<H", body, 0)
    name, pos = _string(body, 2)
    encoding, pos = _string(body, pos)
    if pos + 4 > len(body):
        raise _Cut("schema data length past the end")
    (length,) = struct.unpack_from("<I", body, pos)
    if pos + 4 + length != len(body):
        raise _Cut("schema data length does not match the record")
    return Schema(sid, name, encoding, bytes(body[pos + 4:]))


def _parse_channel(body: bytes | memoryview) -> Channel:
    if len(body) < 4:
        raise _Cut("channel record too short")
    cid, sid = struct.unpack_from("<HH", body, 0)
    topic, pos = _string(body, 4)
    encoding, pos = _string(body, pos)
    metadata, pos = _string_map(body, pos)
    if pos != len(body):
        raise _Cut("channel record longer than its fields")
    return Channel(cid, sid, topic, encoding, metadata)


def _decompress(data: bytes | memoryview, compression: str) -> bytes:
    if compression == "":
        return bytes(data)
    try:
        if compression == "zstd":
            # The codec a chunk names, imported when a compressed bag has one.
            if sys.version_info >= (3, 14):
                from compression import zstd  # noqa: PLC0415 (the standard library's)
            else:
                from backports import zstd  # noqa: PLC0415 (its backport)
            return zstd.decompress(bytes(data))
        if compression == "lz4":
            from lz4.frame import decompress  # noqa: PLC0415 (as zstd above)
            return decompress(bytes(data))
    except Exception as error:  # a cut or overwritten chunk: its data do not decode
        raise _Cut(f"{compression} data do not decompress ({error})") from error
    raise _Cut(f"unknown chunk compression {compression!r}")


def _parse_chunk(body: bytes, start: int, schemas: dict[int, Schema],
                 channels: dict[int, Channel]) -> Chunk:
    """Check one chunk record whole; its schemas and channels go into the dicts
    only if it is."""
    if len(body) < _CHUNK_HEAD.size:
        raise _Cut("chunk record too short")
    start_time, end_time, size, crc = _CHUNK_HEAD.unpack_from(body, 0)
    compression, pos = _string(body, _CHUNK_HEAD.size)
    if pos + 8 > len(body):
        raise _Cut("chunk data length past the end")
    (compressed_size,) = struct.unpack_from("<Q", body, pos)
    pos += 8
    if pos + compressed_size != len(body):
        raise _Cut("chunk data length does not match the record")
    raw = _decompress(memoryview(body)[pos:], compression)
    if len(raw) != size:
        raise _Cut(f"chunk holds {len(raw)} bytes, its header says {size}")
    if crc and crc32(raw) != crc:
        raise _Cut("chunk CRC does not match")
    new_schemas: dict[int, Schema] = {}
    new_channels: dict[int, Channel] = {}
    counts: dict[int, int] = {}
    view = memoryview(raw)
    pos = 0
    while pos < size:
        if pos + 9 > size:
            raise _Cut("record header cut inside the chunk")
        op, length = _RECORD.unpack_from(raw, pos)
        pos += 9
        if pos + length > size:
            raise _Cut("record cut inside the chunk")
        if op == OP_MESSAGE:
            if length < _MESSAGE_HEAD.size:
                raise _Cut("message record too short")
            cid, _, log_time, _ = _MESSAGE_HEAD.unpack_from(raw, pos)
            if cid not in channels and cid not in new_channels:
                raise _Cut(f"message on unknown channel {cid}")
            if not start_time <= log_time <= end_time:
                raise _Cut("message time outside the chunk's span")
            counts[cid] = counts.get(cid, 0) + 1
        elif op == OP_SCHEMA:
            schema = _parse_schema(view[pos:pos + length])
            new_schemas[schema.id] = schema
        elif op == OP_CHANNEL:
            channel = _parse_channel(view[pos:pos + length])
            new_channels[channel.id] = channel
        pos += length
    schemas.update(new_schemas)
    channels.update(new_channels)
    return Chunk(start, 9 + len(body), start_time, end_time, compression, compressed_size,
                 size, counts)


def _read_record(bio: BinaryIO, pos: int, size: int) -> tuple[int, int]:
    """The opcode and length of the record at ``pos``; _Cut if it ends past ``size``."""
    head = bio.read(9)
    if len(head) < 9:
        raise _Cut(f"record header cut at byte {pos}")
    op, length = _RECORD.unpack(head)
    if pos + 9 + length > size:
        raise _Cut(f"record 0x{op:02x} at byte {pos} ends past the end of the file")
    return op, length


def _has_footer(bio: BinaryIO, size: int) -> bool:
    if size < len(MAGIC) * 2 + _FOOTER_LENGTH:
        return False
    bio.seek(size - _FOOTER_LENGTH)
    tail = bio.read(_FOOTER_LENGTH)
    if tail[-8:] != MAGIC or tail[:9] != _RECORD.pack(OP_FOOTER, 20):
        return False
    summary_start, _, _ = struct.unpack_from("<QQI", tail, 9)
    return summary_start == 0 or summary_start <= size - _FOOTER_LENGTH


def scan_mcap(path: str | Path) -> McapScan:
    """Read an MCAP file from its start and keep what is complete.

    Parameters
    ----------
    path : str or pathlib.Path
        The file; it may end anywhere, in a record or past a footer.

    Returns
    -------
    McapScan
        Schemas, channels and complete chunks found, and ``good_end``: the
        file up to there holds only those (and their message indexes).

    Raises
    ------
    NotABag
        If the file does not start like an MCAP file of the ``ros2`` profile.
    """
    path = Path(path)
    size = path.stat().st_size
    with path.open("rb") as bio:
        if bio.read(len(MAGIC)) != MAGIC:
            raise NotABag(f"{path} is not an MCAP file" if size else
                          f"{path} is empty: nothing was written to it")
        finalised = _has_footer(bio, size)
        bio.seek(len(MAGIC))
        profile = library = ""
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        chunks: list[Chunk] = []
        pos = good_end = len(MAGIC)
        problem = None
        try:
            op, length = _read_record(bio, pos, size)
            body = bio.read(length)
            profile, at = _string(body, 0)
            library, _ = _string(body, at)
        except (_Cut, UnicodeDecodeError):
            op = None
        if op != OP_HEADER:
            raise NotABag(f"{path} has no complete MCAP header: nothing was recorded in it")
        pos = good_end = pos + 9 + length
        try:
            last = None
            while pos < size:
                op, length = _read_record(bio, pos, size)
                if op in _CLOSING:
                    break  # the writer was closing: what follows is rebuilt
                if op != OP_MESSAGE_INDEX and last is not None and not last.indexed:
                    # Only the last chunk can have its message indexes written anew.
                    raise _Cut(f"the chunk at byte {last.start} lacks its message indexes")
                body = bio.read(length)
                try:
                    if op == OP_CHUNK:
                        last = _parse_chunk(body, pos, schemas, channels)
                        chunks.append(last)
                    elif op == OP_MESSAGE_INDEX and last is not None:
                        if length < 6:
                            raise _Cut("message index too short")
                        (cid,) = struct.unpack_from("<H", body, 0)
                        last.index_offsets[cid] = pos
                        last.index_length = pos + 9 + length - last.end
                    elif op == OP_SCHEMA:
                        schema = _parse_schema(body)
                        schemas[schema.id] = schema
                    elif op == OP_CHANNEL:
                        channel = _parse_channel(body)
                        channels[channel.id] = channel
                    else:
                        raise _Cut("not a record this bag writer leaves in its data")
                except _Cut as error:
                    raise _Cut(f"record 0x{op:02x} at byte {pos}: {error}") from error
                pos += 9 + length
                good_end = pos
        except _Cut as error:
            problem = str(error)
        except UnicodeDecodeError as error:
            problem = f"a name at byte {pos} is not UTF-8 ({error.reason})"
    if profile and profile != "ros2":
        raise NotABag(f"{path} is an MCAP file of the {profile!r} profile, not a rosbag2 one")
    if chunks and not chunks[-1].indexed:
        # The writer was cut among the last chunk's message indexes: they are
        # written anew (readers find a chunk's channels through them).
        good_end = chunks[-1].end
        chunks[-1].index_offsets, chunks[-1].index_length = {}, 0
        chunks[-1].needs_index = True
    return McapScan(path, size, profile, library, schemas, channels, chunks, good_end,
                    finalised, problem)


def _put_string(out: BytesIO, text: str) -> None:
    data = text.encode()
    out.write(struct.pack("<I", len(data)))
    out.write(data)


def _put_map(out: BytesIO, values: dict[str, str]) -> None:
    inner = BytesIO()
    for key, value in values.items():
        _put_string(inner, key)
        _put_string(inner, value)
    out.write(struct.pack("<I", inner.tell()))
    out.write(inner.getvalue())


def _put_record(out: BytesIO, op: int, body: BytesIO | bytes) -> None:
    data = body.getvalue() if isinstance(body, BytesIO) else body
    out.write(_RECORD.pack(op, len(data)))
    out.write(data)


def _summary(scan: McapScan, metadata_yaml: str, offset: int) -> bytes:
    """The records that close an MCAP file whose data end at ``offset``: the
    rosbag2 metadata record, data end, summary, summary offsets and footer."""
    out = BytesIO()

    def at() -> int:
        return offset + out.tell()

    metadata_start = at()
    body = BytesIO()
    _put_string(body, "rosbag2")
    _put_map(body, {"serialized_metadata": metadata_yaml})
    _put_record(out, OP_METADATA, body)
    metadata_end = at()
    _put_record(out, OP_DATA_END, struct.pack("<I", 0))

    summary_start = at()
    groups = []
    group_start = at()
    for schema in scan.schemas.values():
        body = BytesIO()
        body.write(struct.pack("<H", schema.id))
        _put_string(body, schema.name)
        _put_string(body, schema.encoding)
        body.write(struct.pack("<I", len(schema.data)))
        body.write(schema.data)
        _put_record(out, OP_SCHEMA, body)
    groups.append((OP_SCHEMA, group_start, at()))
    group_start = at()
    for channel in scan.channels.values():
        body = BytesIO()
        body.write(struct.pack("<HH", channel.id, channel.schema_id))
        _put_string(body, channel.topic)
        _put_string(body, channel.message_encoding)
        _put_map(body, channel.metadata)
        _put_record(out, OP_CHANNEL, body)
    groups.append((OP_CHANNEL, group_start, at()))
    group_start = at()
    for chunk in scan.chunks:
        body = BytesIO()
        body.write(struct.pack("<QQQQ", chunk.message_start_time, chunk.message_end_time,
                               chunk.start, chunk.length))
        body.write(struct.pack("<I", 10 * len(chunk.index_offsets)))
        for cid, index_at in chunk.index_offsets.items():
            body.write(struct.pack("<HQ", cid, index_at))
        body.write(struct.pack("<Q", chunk.index_length))
        _put_string(body, chunk.compression)
        body.write(struct.pack("<QQ", chunk.compressed_size, chunk.uncompressed_size))
        _put_record(out, OP_CHUNK_INDEX, body)
    groups.append((OP_CHUNK_INDEX, group_start, at()))
    group_start = at()
    body = BytesIO()
    body.write(struct.pack("<QQ", metadata_start, metadata_end - metadata_start))
    _put_string(body, "rosbag2")
    _put_record(out, OP_METADATA_INDEX, body)
    groups.append((OP_METADATA_INDEX, group_start, at()))
    group_start = at()
    counts = scan.counts
    body = BytesIO()
    body.write(struct.pack("<QHIIII", scan.message_count, len(scan.schemas), len(scan.channels),
                           0, 1, len(scan.chunks)))
    body.write(struct.pack("<QQ", scan.start_ns or 0, scan.end_ns or 0))
    body.write(struct.pack("<I", 10 * len(counts)))
    for cid in sorted(counts):
        body.write(struct.pack("<HQ", cid, counts[cid]))
    _put_record(out, OP_STATISTICS, body)
    groups.append((OP_STATISTICS, group_start, at()))

    offsets_start = at()
    for op, start, end in groups:
        if end > start:
            _put_record(out, OP_SUMMARY_OFFSET, struct.pack("<BQQ", op, start, end - start))
    out.write(_RECORD.pack(OP_FOOTER, 20))
    out.write(struct.pack("<QQ", summary_start, offsets_start))
    # The CRC covers the summary up to the footer's own offsets (MCAP spec).
    summary_bytes = out.getvalue()[summary_start - offset:]
    out.write(struct.pack("<I", crc32(summary_bytes)))
    out.write(MAGIC)
    return out.getvalue()


def _type_hash(msgtype: str) -> str:
    store = typestore()
    return store.hash_rihs01(msgtype) if msgtype in store.fielddefs else ""


def bag_metadata(scan: McapScan, file_name: str) -> dict[str, Any]:
    """``rosbag2_bagfile_information`` for the chunks kept, as the recorder's
    writer (rosbags, version 9) writes it."""
    counts = scan.counts
    count = scan.message_count
    start = scan.start_ns if count else 2**63 - 1
    duration = max(0, (scan.end_ns or 0) - start) if count else 0
    topics = []
    for cid, channel in scan.channels.items():
        schema = scan.schemas.get(channel.schema_id)
        msgtype = schema.name if schema else ""
        qos = channel.metadata.get("offered_qos_profiles", "")
        topics.append({
            "topic_metadata": {
                "name": channel.topic,
                "type": msgtype,
                "serialization_format": channel.message_encoding,
                "offered_qos_profiles": dump_qos_v9(parse_qos(qos) if qos else []),
                "type_description_hash": _type_hash(msgtype),
            },
            "message_count": counts[cid],
        })
    return {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "relative_file_paths": [file_name],
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": count,
        "topics_with_message_count": topics,
        "compression_format": "",
        "compression_mode": "",
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": count}],
        "custom_data": None,
        "ros_distro": "rosbags",
    }


def _yaml(document: Any) -> str:
    yaml = YAML(typ="safe")
    yaml.default_flow_style = False
    text = StringIO()
    yaml.dump(document, text)
    return text.getvalue()


def _write_metadata(folder: Path, information: dict[str, Any]) -> None:
    tmp = folder / "metadata.yaml.tmp"
    with tmp.open("w", encoding="utf8") as out:
        out.write(_yaml({"rosbag2_bagfile_information": information}))
        out.flush()
        os.fsync(out.fileno())
    tmp.replace(folder / "metadata.yaml")
    sync_folder(folder)


def _message_indexes(scan: McapScan, source: Path) -> bytes:
    """The message index records of the last chunk, if they were cut, as the
    writer puts them after the chunk; the chunk's entry learns their offsets."""
    if not scan.chunks or not scan.chunks[-1].needs_index:
        return b""
    chunk = scan.chunks[-1]
    with source.open("rb") as bio:
        bio.seek(chunk.start + 9)
        body = bio.read(chunk.length - 9)
    head = _CHUNK_HEAD.size
    _, pos = _string(body, head)
    raw = _decompress(memoryview(body)[pos + 8:], chunk.compression)
    entries: dict[int, list[tuple[int, int]]] = {}
    pos = 0
    while pos < len(raw):
        op, length = _RECORD.unpack_from(raw, pos)
        if op == OP_MESSAGE:
            cid, _, log_time, _ = _MESSAGE_HEAD.unpack_from(raw, pos + 9)
            entries.setdefault(cid, []).append((log_time, pos))
        pos += 9 + length
    out = BytesIO()
    for cid, items in entries.items():
        chunk.index_offsets[cid] = chunk.end + out.tell()
        body = BytesIO()
        body.write(struct.pack("<HI", cid, 16 * len(items)))
        for item in sorted(items):
            body.write(struct.pack("<QQ", *item))
        _put_record(out, OP_MESSAGE_INDEX, body)
    chunk.index_length = out.tell()
    chunk.needs_index = False
    return out.getvalue()


def _finalise(scan: McapScan, target: Path, copy_from: Path | None) -> None:
    """Write ``target``: the kept bytes (copied from ``copy_from``, or ``target``
    itself cut there), the last chunk's message indexes if they were cut, and a
    new summary and footer."""
    indexes = _message_indexes(scan, copy_from or target)
    information = bag_metadata(scan, target.name)
    tail = indexes + _summary(scan, _yaml(information).strip(), scan.good_end + len(indexes))
    if copy_from is None:
        with target.open("r+b") as out:
            out.truncate(scan.good_end)
            out.seek(scan.good_end)
            out.write(tail)
            out.flush()
            os.fsync(out.fileno())
        return
    with copy_from.open("rb") as src, target.open("xb") as out:
        left = scan.good_end
        while left:
            block = src.read(min(left, 1 << 20))
            if not block:
                raise OSError(f"{copy_from} shrank while it was copied")
            out.write(block)
            left -= len(block)
        out.write(tail)
        out.flush()
        os.fsync(out.fileno())


def _report(scan: McapScan, folder: Path, file: Path, kept: Path | None) -> RepairReport:
    counts = scan.counts
    return RepairReport(folder, file, kept, scan.message_count,
                        {c.topic: counts[cid] for cid, c in scan.channels.items()},
                        scan.size - scan.good_end, scan.start_ns, scan.end_ns, scan.problem)


def bag_file(folder: str | Path) -> Path:
    """The one MCAP file of a bag folder.

    Raises
    ------
    NotABag
        If ``folder`` is not a folder, or holds no ``.mcap`` file, or several.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise NotABag(f"{folder} is not a folder")
    files = sorted(folder.glob("*.mcap"))
    if not files:
        broken = sorted(folder.glob(f"*.mcap{BROKEN_SUFFIX}"))
        hint = f" (only {broken[0].name}, the original of a repaired bag)" if broken else ""
        raise NotABag(f"{folder} holds no .mcap file{hint}")
    if len(files) > 1:
        raise NotABag(f"{folder} holds {len(files)} .mcap files; this repairs bags of one file")
    return files[0]


#: The errors of a write that found no room.
_NO_ROOM = (errno.ENOSPC, errno.EFBIG, errno.EDQUOT)


def _drop_last_chunk(scan: McapScan) -> None:
    """Keep the file only up to the last chunk (its schemas and channels stay in
    the summary: their topics are listed with the messages they kept)."""
    last = scan.chunks.pop()
    scan.good_end = last.start


def finalise_in_place(folder: str | Path) -> RepairReport:
    """Close a bag whose writer stopped: cut the MCAP file after its last complete
    chunk, append the summary and write ``metadata.yaml``. Needs no room beyond
    the summary (a few kB); a file that was closed already is left as it is.

    Raises
    ------
    NotABag
        If the folder holds no MCAP bag.
    OSError
        If the summary or ``metadata.yaml`` cannot be written.
    """
    folder = Path(folder)
    path = bag_file(folder)
    scan = scan_mcap(path)
    while not scan.finalised:
        try:
            _finalise(scan, path, None)
            break
        except OSError as error:
            # No room for the last chunk's message indexes (16 bytes a message)
            # and the summary: close the bag without that chunk.
            if error.errno not in _NO_ROOM or not scan.chunks:
                raise
            _drop_last_chunk(scan)
    _write_metadata(folder, bag_metadata(scan, path.name))
    (folder / RESERVE_NAME).unlink(missing_ok=True)
    return _report(scan, folder, path, None)


def repair_bag(folder: str | Path, *, in_place: bool = False) -> RepairReport:
    """Rebuild a readable bag (MCAP summary and ``metadata.yaml``) from what is on disk.

    Parameters
    ----------
    folder : str or pathlib.Path
        The bag folder, holding one ``.mcap`` file.
    in_place : bool
        Cut and close the file itself instead of writing a repaired copy and
        keeping the original as ``<name>.mcap.broken``.

    Returns
    -------
    RepairReport

    Raises
    ------
    NotABag
        If the folder holds no MCAP bag (or the name for the original is taken).
    NothingToRepair
        If the file has its footer and the folder its ``metadata.yaml``.
    OSError
        If the repaired bag cannot be written (then nothing was changed).
    """
    folder = Path(folder)
    path = bag_file(folder)
    scan = scan_mcap(path)
    if scan.finalised:
        if (folder / "metadata.yaml").is_file():
            raise NothingToRepair(
                f"{folder} is a complete bag already ({path.name} has its summary and "
                f"the folder its metadata.yaml): nothing to repair")
        # Closed storage, metadata.yaml never written: rebuild that alone.
        _write_metadata(folder, bag_metadata(scan, path.name))
        return _report(scan, folder, path, None)
    if in_place:
        return finalise_in_place(folder)
    kept = path.with_name(path.name + BROKEN_SUFFIX)
    if kept.exists():
        raise NotABag(f"{kept} exists already: move it away to repair {path.name} again")
    repaired = path.with_name(path.name + ".repairing")
    repaired.unlink(missing_ok=True)  # the leftover of a repair that was cut itself
    try:
        _finalise(scan, repaired, path)
    except BaseException:
        repaired.unlink(missing_ok=True)
        raise
    path.rename(kept)
    repaired.rename(path)
    _write_metadata(folder, bag_metadata(scan, path.name))
    (folder / RESERVE_NAME).unlink(missing_ok=True)
    return _report(scan, folder, path, kept)
