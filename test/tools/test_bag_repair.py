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

"""Bags that survive: cut files repaired by ``quad-ros bag repair``, a run killed
with SIGKILL, a run that fills its disk.

Every expectation about what a cut file holds comes from the mcap library
(Foxglove's reference reader), not from the repair's own reading: the
messages of the chunks it reads whole before the cut. Repaired bags are read
back with rosbags and with mcap, summary and CRCs included.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import shutil
import signal
import struct
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.highlevel import AnyReader

from quad_ros import cli
from quad_ros.run import graph
from quad_ros.run.plan import plan_run
from quad_ros.ros import codecs
from quad_ros.bag.writer import BagWriter
from quad_ros.bag.reader import bag_info, read_bag
from quad_ros.bag.format import typestore
from quad_ros.bag.repair import RESERVE_NAME, repair_bag, scan_mcap

from helpers import ROOT, subprocess_env, wait_for, wait_for_exit
#: The runs of this module: the noisy mission, 20 s of it.
SCENARIO, SEED, DURATION_S = "mission_noisy", 0, 20.0
#: A killed run is killed once its bag has grown past this: two chunks or more.
KILL_AT_BYTES = 2_500_000
#: What the mcap library raises for a file that ends too soon.
READ_ERRORS = (McapError, EOFError, ValueError, KeyError, OSError, struct.error)


# --- what the mcap library reads ------------------------------------------------------


def whole_chunk_messages(path: Path) -> list[tuple[str, int, bytes]]:
    """(topic, log time, bytes) of every message in the chunks the mcap library
    reads whole from the start of ``path``, in file order, up to where it fails."""
    topics: dict[int, str] = {}
    out = []
    with path.open("rb") as stream:
        try:
            for record in StreamReader(stream, emit_chunks=True, validate_crcs=True).records:
                if isinstance(record, Chunk):
                    for inner in breakup_chunk(record, validate_crc=True):
                        if isinstance(inner, Channel):
                            topics[inner.id] = inner.topic
                        elif isinstance(inner, Message):
                            out.append((topics[inner.channel_id], inner.log_time, inner.data))
        except READ_ERRORS:
            pass
    return out


def mcap_reads_whole(path: Path) -> list[tuple[str, int, bytes]]:
    """Every message of a finalised file, in file order, through its summary; the
    file read again record by record, CRCs checked, must end with its footer."""
    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
        assert summary is not None and summary.statistics is not None
        messages = [(c.topic, m.log_time, m.data)
                    for _, c, m in reader.iter_messages(log_time_order=False)]
        assert summary.statistics.message_count == len(messages)
    with path.open("rb") as stream:
        records = list(StreamReader(stream, validate_crcs=True).records)
    assert isinstance(records[-1], Footer)
    return messages


def mcap_refuses(path: Path) -> bool:
    """The mcap library fails to read every message of ``path``."""
    try:
        with path.open("rb") as stream:
            list(make_reader(stream).iter_messages())
    except READ_ERRORS:
        return True
    return False


def rosbags_refuses(folder: Path) -> bool:
    try:
        with AnyReader([folder]) as reader:
            list(reader.messages())
    except Exception:  # rosbags raises its own errors, and struct's, for a cut file
        return True
    return False


def rosbags_reads(folder: Path) -> list[tuple[str, int, bytes]]:
    with AnyReader([folder]) as reader:
        return [(c.topic, t, bytes(d)) for c, t, d in reader.messages()]


def check_repaired(folder: Path, expected: list[tuple[str, int, bytes]], report) -> None:
    """The repaired bag holds exactly ``expected``, readable by both libraries,
    and its report and metadata.yaml count them."""
    whole = mcap_reads_whole(folder / "bag.mcap")
    assert whole == expected
    assert sorted(rosbags_reads(folder)) == sorted(expected)
    info = bag_info(folder)
    assert report.messages == info["message_count"] == len(expected)
    for topic, (_, count) in info["topics"].items():
        assert count == report.counts[topic] == sum(1 for t, _, _ in expected if t == topic)
    if expected:
        assert info["duration_ns"] == max(t for _, t, _ in expected) - min(
            t for _, t, _ in expected)


def by_topic(messages: list[tuple[str, int, bytes]], types: dict[str, str]) -> dict[str, list]:
    """Topic -> its messages in file order, each tick once (a tick offered again
    when its command was late repeats its messages unchanged), in rosbags' own
    CDR: a node process serialises through rclpy, which may pad the end."""
    store = typestore()
    out: dict[str, list] = {}
    seen = set()
    for topic, _, data in messages:
        key = (topic, codecs.header_stamp_ns(data))
        if key not in seen:
            seen.add(key)
            msgtype = types[topic]
            out.setdefault(topic, []).append(
                bytes(store.serialize_cdr(store.deserialize_cdr(data, msgtype), msgtype)))
    return out


def check_prefix_of(messages: list[tuple[str, int, bytes]], reference: Path) -> None:
    """Each topic's messages are the first ones of the same topic in ``reference``."""
    types = {topic: msgtype for topic, (msgtype, _) in bag_info(reference)["topics"].items()}
    full = by_topic(mcap_reads_whole(reference / "bag.mcap"), types)
    for topic, items in by_topic(messages, types).items():
        assert len(items) > 0 and items == full[topic][:len(items)], topic


# --- a recorded bag, cut at chosen bytes ----------------------------------------------


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The full run, in this process: its bag is cut, and the killed runs are
    compared with it (same seed, same bytes)."""
    out = tmp_path_factory.mktemp("reference") / "run"
    plan = plan_run(SCENARIO, seed=SEED, duration_s=DURATION_S)
    outcome = graph.run(plan, out, progress=False)
    assert outcome.ended is None and not outcome.interrupted
    bag = out / "bag"
    assert not (bag / RESERVE_NAME).exists()  # the room kept to close it is given back
    return bag


def cut_offsets(path: Path) -> dict[str, int]:
    """Byte offsets to cut the file at, from the mcap library's summary of it."""
    with path.open("rb") as stream:
        summary = make_reader(stream).get_summary()
    with path.open("rb") as stream:
        footer = list(StreamReader(stream).records)[-1]
    assert isinstance(footer, Footer)
    chunks = sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)
    assert len(chunks) >= 4
    first, second, last = chunks[0], chunks[1], chunks[-1]
    first_end = first.chunk_start_offset + first.chunk_length
    size = path.stat().st_size
    return {
        "after the header": first.chunk_start_offset,
        "in the first chunk": first.chunk_start_offset + first.chunk_length // 2,
        "at the end of the first chunk": first_end,
        "in its message indexes": first_end + first.message_index_length // 2,
        "after its message indexes": second.chunk_start_offset,
        "in the second chunk's header": second.chunk_start_offset + 20,
        "in the last chunk": last.chunk_start_offset + last.chunk_length - 1,
        "after the data": last.chunk_start_offset + last.chunk_length
        + last.message_index_length,
        "in the summary": footer.summary_start + 100,
        "in the footer": size - 10,
    }


def cut_copy(bag: Path, folder: Path, at: int) -> Path:
    """A bag folder holding ``bag``'s file cut at byte ``at``, no metadata.yaml."""
    folder.mkdir()
    with (bag / "bag.mcap").open("rb") as source:
        (folder / "bag.mcap").write_bytes(source.read(at))
    return folder


def test_a_bag_cut_anywhere_is_repaired_to_the_messages_of_its_whole_chunks(reference,
                                                                             tmp_path):
    original = mcap_reads_whole(reference / "bag.mcap")
    recovered = {}
    for k, (where, at) in enumerate(cut_offsets(reference / "bag.mcap").items()):
        folder = cut_copy(reference, tmp_path / f"cut{k}", at)
        cut = (folder / "bag.mcap").read_bytes()
        expected = whole_chunk_messages(folder / "bag.mcap")
        assert expected == original[:len(expected)], where  # a prefix, bytes equal
        assert mcap_refuses(folder / "bag.mcap") and rosbags_refuses(folder), where
        report = repair_bag(folder)
        check_repaired(folder, expected, report)
        assert report.dropped_bytes == len(cut) - scan_mcap(
            folder / "bag.mcap.broken").good_end
        assert (folder / "bag.mcap.broken").read_bytes() == cut, where  # kept untouched
        recovered[where] = report.messages
    # The cuts lose what they should, no more: nothing before the first chunk,
    # one chunk's worth short of the end in the last one, all of it after the data.
    assert recovered["after the header"] == recovered["in the first chunk"] == 0
    first = recovered["at the end of the first chunk"]
    assert 2000 < first == recovered["in its message indexes"] == recovered[
        "after its message indexes"] == recovered["in the second chunk's header"]
    assert recovered["after the data"] == recovered["in the summary"] == recovered[
        "in the footer"] == len(original)
    assert len(original) - 2 * first < recovered["in the last chunk"] < len(original)


def test_a_bag_cut_after_its_data_gets_back_the_metadata_the_recorder_wrote(reference,
                                                                            tmp_path):
    at = cut_offsets(reference / "bag.mcap")["after the data"]
    folder = cut_copy(reference, tmp_path / "cut", at)
    repair_bag(folder, in_place=True)
    assert not (folder / "bag.mcap.broken").exists()
    written = yaml.safe_load((reference / "metadata.yaml").read_text())
    assert yaml.safe_load((folder / "metadata.yaml").read_text()) == written
    # The offered QoS of each topic (reliable; the path transient local) made it.
    profiles = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
                for t in written["rosbag2_bagfile_information"]["topics_with_message_count"]}
    assert profiles["/quad/path"][0]["durability"] == "transient_local"
    assert profiles["/clock"][0]["durability"] == "volatile"
    assert {p[0]["reliability"] for p in profiles.values()} == {"reliable"}
    assert mcap_reads_whole(folder / "bag.mcap") == mcap_reads_whole(reference / "bag.mcap")


def run_cli(*argv: str) -> tuple[int, str, str]:
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = cli.main(list(argv))
    return code, stdout.getvalue(), stderr.getvalue()


def test_quad_ros_bag_repair_reports_what_it_recovered_and_refuses_what_it_cannot(
        reference, tmp_path):
    at = cut_offsets(reference / "bag.mcap")["in the last chunk"]
    folder = cut_copy(reference, tmp_path / "cut", at)
    (folder / RESERVE_NAME).write_bytes(bytes(1000))  # what a killed writer leaves
    code, out, err = run_cli("bag", "repair", str(folder))
    assert code == 0, err
    first = out.splitlines()[0]
    count = len(rosbags_reads(folder))
    dropped = at - scan_mcap(folder / "bag.mcap.broken").good_end
    # Every topic the run records has its connection at the start of the bag: the
    # repaired bag has them all, those of the run's plan.
    topics = len(plan_run(SCENARIO, seed=SEED, duration_s=DURATION_S).topics())
    assert topics == len(bag_info(reference)["topics"]) == len(bag_info(folder)["topics"])
    assert first == (f"recovered {count} messages on {topics} topics "
                     f"({dropped} bytes dropped at the end)")
    assert 0 < dropped < 2 * 2**20  # less than the chunk that was cut
    assert sorted(p.name for p in folder.iterdir()) == ["bag.mcap", "bag.mcap.broken",
                                                        "metadata.yaml"]
    # Complete now: a second repair is refused, and so are folders without a bag.
    code, out, err = run_cli("bag", "repair", str(folder))
    assert (code, out) == (1, "") and err.count("\n") == 1 and "nothing to repair" in err
    (tmp_path / "empty").mkdir()
    for target, reason in ((tmp_path / "empty", "holds no .mcap file"),
                           (tmp_path / "missing", "is not a folder")):
        code, out, err = run_cli("bag", "repair", str(target))
        assert (code, out) == (2, "") and err.count("\n") == 1 and reason in err
    (tmp_path / "empty" / "bag.mcap").write_bytes(b"not an mcap file")
    code, _, err = run_cli("bag", "repair", str(tmp_path / "empty"))
    assert code == 2 and "is not an MCAP file" in err


def test_a_finalised_file_without_metadata_gets_its_metadata_only(reference, tmp_path):
    folder = tmp_path / "bag"
    folder.mkdir()
    shutil.copy(reference / "bag.mcap", folder / "bag.mcap")
    before = (folder / "bag.mcap").read_bytes()
    code, out, err = run_cli("bag", "repair", str(folder))
    assert code == 0, err
    assert (folder / "bag.mcap").read_bytes() == before
    assert bag_info(folder) == bag_info(reference)


def test_a_cut_bag_of_zstd_chunks_is_repaired_too(tmp_path):
    path = tmp_path / "zstd"
    with BagWriter(path, compression="zstd") as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for i in range(120_000):
            bag.write("/clock", i, b"\x00\x01\x00\x00" + i.to_bytes(8, "little"))  # Clock CDR
    original = mcap_reads_whole(path / "zstd.mcap")
    chunks = scan_mcap(path / "zstd.mcap").chunks
    assert len(chunks) >= 3 and {c.compression for c in chunks} == {"zstd"}
    folder = tmp_path / "cut"
    folder.mkdir()
    at = chunks[2].start + chunks[2].length // 2
    (folder / "zstd.mcap").write_bytes((path / "zstd.mcap").read_bytes()[:at])
    expected = whole_chunk_messages(folder / "zstd.mcap")
    report = repair_bag(folder)
    assert 0 < report.messages == len(expected) and expected == original[:len(expected)]
    assert mcap_reads_whole(folder / "zstd.mcap") == expected
    assert sorted(rosbags_reads(folder)) == sorted(expected)


# --- a run killed with SIGKILL --------------------------------------------------------


def file_size(path: Path) -> int:
    """The size of ``path`` in bytes, 0 while it is not there."""
    try:
        return path.stat().st_size
    except FileNotFoundError:
        return 0


def node_processes_of(out: Path) -> list[int]:
    """Node processes started for the run in ``out`` (their --params-file is in it)."""
    marker = str(out / "params.yaml").encode()
    pids = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            with contextlib.suppress(OSError):
                if marker in (entry / "cmdline").read_bytes():
                    pids.append(int(entry.name))
    return pids


@pytest.fixture(scope="module", params=["in_process", "processes"])
def killed(request, tmp_path_factory):
    """``quad-ros run`` killed with SIGKILL once its bag passed KILL_AT_BYTES, on a
    ROS domain of its own."""
    from domain_coordinator import domain_id

    out = tmp_path_factory.mktemp(f"killed_{request.param}") / "run"
    options = ["--processes"] if request.param == "processes" else []
    with domain_id() as domain:
        child = subprocess.Popen(
            [sys.executable, "-m", "quad_ros.cli", "run", SCENARIO, "--seed", str(SEED),
             "--duration", str(DURATION_S), "--out", str(out), "--quiet", "--no-plots",
             *options], cwd=ROOT, env=subprocess_env(domain), stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        try:
            bag_file = out / "bag" / "bag.mcap"
            wait_for(lambda: file_size(bag_file) >= KILL_AT_BYTES,
                     f"{bag_file} of {KILL_AT_BYTES} bytes", 120, child)
            size = file_size(bag_file)
            child.send_signal(signal.SIGKILL)
            child.wait(timeout=30)
        finally:
            if child.poll() is None:
                child.kill()
                child.wait()
        # The node processes end with the bringup (SIGTERM on its death): wait for
        # them, so nothing of this run outlives the fixture.
        assert not wait_for_exit(node_processes_of(out), timeout_s=30.0)
    return {"bag": out / "bag", "size_at_kill": size, "mode": request.param,
            "code": child.returncode}


def test_sigkill_leaves_every_whole_chunk_and_repair_recovers_them_all(killed, reference):
    bag = killed["bag"]
    assert killed["code"] == -signal.SIGKILL
    assert not (bag / "metadata.yaml").exists()
    assert mcap_refuses(bag / "bag.mcap") and rosbags_refuses(bag)
    expected = whole_chunk_messages(bag / "bag.mcap")
    report = repair_bag(bag)
    check_repaired(bag, expected, report)
    # What was on disk when the kill came is there: at most the chunk being
    # written (1 MiB) and its indexes are cut.
    assert scan_mcap(bag / "bag.mcap.broken").good_end > killed["size_at_kill"] - 2**20 - 2**14
    assert report.messages > 6000
    # The same messages as the full run of the same seed, each topic a prefix of it.
    check_prefix_of(expected, reference)
    print(f"\n{killed['mode']}: killed at {killed['size_at_kill']} bytes; "
          f"{report.line()}; t = {report.end_ns * 1e-9:.2f} s")


# --- a run that fills its disk -------------------------------------------------------


@pytest.fixture
def small_disk(tmp_path):
    """A 2 MiB filesystem of its own (tmpfs), unmounted afterwards."""
    disk = tmp_path / "disk"
    disk.mkdir()
    if os.geteuid() != 0:
        pytest.skip("mounting a small tmpfs needs root")
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=2M", "tmpfs", str(disk)],
                          capture_output=True, text=True)
    if done.returncode != 0:
        pytest.skip(f"mounting a small tmpfs is not permitted here: {done.stderr.strip()}")
    try:
        yield disk
    finally:
        subprocess.run(["umount", str(disk)], check=True)


def test_a_full_disk_ends_the_run_early_with_one_line_and_a_closed_bag(small_disk, reference):
    out = small_disk / "run"
    done = subprocess.run(
        [sys.executable, "-m", "quad_ros.cli", "run", SCENARIO, "--seed", str(SEED),
         "--duration", str(DURATION_S), "--out", str(out), "--quiet"],
        cwd=ROOT, env=subprocess_env(), stdin=subprocess.DEVNULL, capture_output=True,
        text=True, timeout=240)
    assert done.returncode == 1, done.stderr[-3000:]
    assert "Traceback" not in done.stderr
    ended = [line for line in done.stderr.splitlines() if line.startswith("quad-ros:")]
    assert len(ended) == 1, ended
    prefix = "quad-ros: run ended early: the recorder stopped: no space left on device "
    assert ended[0].startswith(prefix + "(bag closed at t = "), ended
    # The recorder says it once too, in its closing line.
    assert done.stderr.count("no space left on device") == 2
    assert done.stderr.count("[recorder]: recording stopped: no space left on device") == 1
    # The bag is closed with what fit, readable as it is (no repair needed).
    bag = out / "bag"
    assert sorted(p.name for p in bag.iterdir()) == ["bag.mcap", "metadata.yaml"]
    info = bag_info(bag)
    messages = read_bag(bag)
    assert info["message_count"] == len(messages) > 2000
    end_s = max(m.timestamp_ns for m in messages) * 1e-9
    assert ended[0] == prefix + f"(bag closed at t = {end_s:.1f} s)"
    assert 1.0 < end_s < DURATION_S - 1
    check_prefix_of(mcap_reads_whole(bag / "bag.mcap"), reference)
    # metrics.json fits in what the bag gave back, with the reason.
    figures = json.loads((out / "metrics.json").read_text())
    assert figures["ended"] == ended[0].removeprefix("quad-ros: run ended early: ")
    assert figures["message_counts"] == {t: c for t, (_, c) in info["topics"].items()}
    print(f"\nfull disk: {ended[0]}; {len(messages)} messages in the bag")
