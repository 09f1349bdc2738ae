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


"""Figures that survive anything on the wire or on disk.

A short run's bag is written again with messages added (bytes that do not
decode, a sequence length of 2³² − 1, a second message for a stamp, stamps
off the tick grid or outside the run, NaNs, a singular covariance, a command
of three rotors), and ``quad-ros metrics`` must give the figures of the
undamaged bag to 1e-9, count exactly what it left out, and print valid JSON.
Bags that cannot be read (cut, garbage, empty, bit-flipped) give one line and
exit code 2. ``metrics.json`` is valid JSON whoever writes it, and a run that
an outside publisher sends truncated bytes to keeps its figures and counts.
"""

from __future__ import annotations

import contextlib
import copy
import io
import json
import math
import random
import shutil
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader

from quad_ros import cli
from quad_ros.bag.format import typestore
from quad_ros.bag.writer import BagWriter
from quad_ros.run import graph, outputs
from quad_ros.run.outputs import write_outputs
from quad_ros.run.plan import plan_run
from quad_ros.sweep.runs import write_run

from helpers import ROOT, subprocess_env
from hostile import Outsider

#: The run every bag here is made from: 3 s of the noisy mission (with estimator).
SCENARIO, SEED, DURATION_S = "mission_noisy", 0, 3.0
#: The tick at which messages are added.
TICK = 100
TRUTH, ESTIMATE, COMMAND = "/quad/ground_truth/odom", "/quad/estimate/odom", "/quad/rotor_cmd"
#: What is counted, not measured: left out of the comparison of figures.
COUNTS = ("message_counts", "undecodable_messages", "skipped_messages", "null_reasons")


def refuse(constant: str):
    raise AssertionError(f"not JSON: {constant}")


def strict_json(text: str) -> dict:
    """``text`` parsed as JSON, which has no NaN or Infinity."""
    return json.loads(text, parse_constant=refuse)


def run_cli(*argv: str) -> tuple[int, str, str]:
    stdout, stderr = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(stdout), contextlib.redirect_stderr(stderr):
        code = cli.main(list(argv))
    return code, stdout.getvalue(), stderr.getvalue()


def measured(run: Path) -> dict:
    """``quad-ros metrics RUN``: exit code 0, nothing on stderr, valid JSON."""
    code, out, err = run_cli("metrics", str(run))
    assert (code, err) == (0, ""), err
    return strict_json(out)


def refused(run: Path) -> str:
    """``quad-ros metrics RUN`` refuses the run: exit code 2, one line, no JSON."""
    code, out, err = run_cli("metrics", str(run))
    assert (code, out) == (2, ""), (code, out, err)
    assert err.count("\n") == 1 and err.startswith("quad-ros metrics: error: "), err
    return err


def check_same_figures(figures: dict, expected: dict, unless: tuple[str, ...] = ()) -> None:
    """Every figure of ``expected`` (its counts aside) equal in ``figures`` to 1e-9."""
    assert figures.keys() - {"null_reasons"} == expected.keys() - {"null_reasons"}
    for key, value in expected.items():
        if key in COUNTS or key in unless:
            continue
        if isinstance(value, float):
            assert figures[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
        elif isinstance(value, list):
            assert figures[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key
        else:
            assert figures[key] == value, key


# --- the run, and bags made from it -----------------------------------------------------


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """The run's folder (bag/, params.yaml, metrics.json), as ``quad-ros run`` leaves it."""
    out = tmp_path_factory.mktemp("figures") / "run"
    plan = plan_run(SCENARIO, seed=SEED, duration_s=DURATION_S)
    outcome = graph.run(plan, out, progress=False)
    assert outcome.ended is None and not outcome.interrupted
    flights = outputs.read_flights(plan, out, wall_time_s=outcome.wall_time_s)
    figures = outputs.graph_figures(plan, outcome, flights, {})
    outputs.write_outputs(out, figures, flights[plan.namespace], plots=False)
    return out


@pytest.fixture(scope="module")
def recorded(reference) -> list[tuple[str, str, int, bytes]]:
    """(topic, type, log time ns, CDR bytes) of every message of the run, in log-time order."""
    with Reader(reference / "bag") as reader:
        return [(c.topic, c.msgtype, t, bytes(d)) for c, t, d in reader.messages()]


def bag_topics(bag: Path) -> dict[str, str]:
    """The type of each topic of a bag, those recorded empty included."""
    with Reader(bag) as reader:
        return {c.topic: c.msgtype for c in reader.connections}


@pytest.fixture(scope="module")
def undamaged(reference) -> dict:
    return measured(reference)


def message_at(recorded, topic: str, tick: int = TICK) -> tuple[str, int, bytes]:
    """(type, log time, bytes) of the first message of ``topic`` stamped with ``tick``."""
    stamp = round(tick * 0.01 * 1e9)
    for name, msgtype, log_ns, data in recorded:
        if name == topic and log_ns == stamp:
            return msgtype, log_ns, data
    raise AssertionError(f"no {topic} at tick {tick}")


def edited(msgtype: str, data: bytes, edit) -> bytes:
    """The bytes of the message ``data`` once ``edit(message)`` changed it."""
    store = typestore()
    msg = copy.deepcopy(store.deserialize_cdr(data, msgtype))
    edit(msg)
    return bytes(store.serialize_cdr(msg, msgtype))


def restamped(msgtype: str, data: bytes, stamp_ns: int) -> bytes:
    def stamp(msg):
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
    return edited(msgtype, data, stamp)


def moved(msgtype: str, data: bytes, dx_m: float) -> bytes:
    def move(msg):
        msg.pose.pose.position.x += dx_m
    return edited(msgtype, data, move)


def with_first_sequence_length(data: bytes, length: int) -> bytes:
    """A JointState's bytes with the length of its first sequence (``name``) set."""
    (frame_bytes,) = struct.unpack_from("<I", data, 16 - 4)
    end = 16 + frame_bytes  # after the header's frame_id; CDR aligns past the 4 encapsulation bytes
    at = end + (-(end - 4) % 4)
    return data[:at] + struct.pack("<I", length) + data[at + 4:]


def rebuilt(reference: Path, recorded, folder: Path,
            extra: list[tuple[str, int, bytes]]) -> Path:
    """A run folder whose bag holds the run's messages and ``extra`` ((topic, log time,
    bytes)), in log-time order, written by the project's bag writer."""
    folder.mkdir()
    shutil.copy(reference / "params.yaml", folder / "params.yaml")
    types = bag_topics(reference / "bag")
    messages = [(t, log_ns, data) for t, _, log_ns, data in recorded] + list(extra)
    messages.sort(key=lambda m: m[1])  # stable: one added at a message's log time goes after it
    with BagWriter(folder / "bag") as bag:
        for topic, msgtype in types.items():
            bag.add_topic(topic, msgtype)
        for topic, log_ns, data in messages:
            bag.write(topic, log_ns, data)
    return folder


def test_the_bag_written_again_gives_the_run_s_own_figures(reference, recorded, undamaged,
                                                           tmp_path):
    written = strict_json((reference / "metrics.json").read_text())
    check_same_figures(undamaged, {k: v for k, v in written.items() if k in undamaged})
    again = measured(rebuilt(reference, recorded, tmp_path / "again", []))
    check_same_figures(again, undamaged)
    assert again["message_counts"] == undamaged["message_counts"]
    assert again["undecodable_messages"] == undamaged["undecodable_messages"] == {}


# --- messages that are not the graph's --------------------------------------------------


def added(recorded, case: str) -> tuple[list, dict, dict]:
    """The messages a case adds to the bag, and what they add to ``undecodable_messages``
    ({topic: n}) and to ``skipped_messages`` ({topic: {reason: n}})."""
    truth_type, t, truth = message_at(recorded, TRUTH)
    estimate_type, _, estimate = message_at(recorded, ESTIMATE)
    command_type, _, command = message_at(recorded, COMMAND)
    final_ns = round(DURATION_S * 1e9)
    if case == "truncated estimate, first of its stamp":
        return [(ESTIMATE, t - 1, estimate[:len(estimate) // 2])], {ESTIMATE: 1}, {}
    if case == "truncated rotor_cmd, first of its stamp":
        return [(COMMAND, t - 1, command[:len(command) // 2])], {COMMAND: 1}, {}
    if case == "rotor_cmd with a sequence length of 2**32 - 1":
        return [(COMMAND, t - 1, with_first_sequence_length(command, 0xFFFFFFFF))], \
            {COMMAND: 1}, {}
    if case == "a second ground truth for a stamp":
        return [(TRUTH, t + 1, moved(truth_type, truth, 1.0))], {}, \
            {TRUTH: {"repeated_stamp": 1}}
    if case == "a stamp off the tick grid":
        return [(TRUTH, t - 1, restamped(truth_type, moved(truth_type, truth, 1.0), t + 1))], \
            {}, {TRUTH: {"off_tick_grid": 1}}
    if case == "stamps outside the run":
        return [(TRUTH, final_ns + 10_000_000, restamped(truth_type, truth, final_ns + 10**7)),
                (ESTIMATE, t - 1, restamped(estimate_type, estimate, 100 * 10**9))], {}, \
            {TRUTH: {"outside_run": 1}, ESTIMATE: {"outside_run": 1}}
    if case == "NaN values, first of their stamp":
        def nan_position(msg):
            msg.pose.pose.position.z = math.nan

        def nan_covariance(msg):
            msg.pose.covariance[0] = math.nan
        return [(TRUTH, t - 1, edited(truth_type, truth, nan_position)),
                (ESTIMATE, t - 1, edited(estimate_type, estimate, nan_covariance))], {}, \
            {TRUTH: {"non_finite": 1}, ESTIMATE: {"non_finite": 1}}
    if case == "a command of three rotors, first of its stamp":
        def three(msg):
            msg.name, msg.velocity = msg.name[:3], msg.velocity[:3]
        return [(COMMAND, t - 1, edited(command_type, command, three))], {}, \
            {COMMAND: {"malformed": 1}}
    raise AssertionError(case)


CASES = ("truncated estimate, first of its stamp", "truncated rotor_cmd, first of its stamp",
         "rotor_cmd with a sequence length of 2**32 - 1", "a second ground truth for a stamp",
         "a stamp off the tick grid", "stamps outside the run",
         "NaN values, first of their stamp", "a command of three rotors, first of its stamp")


def with_counts(undamaged: dict, undecodable: dict, skipped: dict) -> tuple[dict, dict]:
    """The undamaged bag's counts with a case's added."""
    out_undecodable = dict(undamaged["undecodable_messages"])
    for topic, n in undecodable.items():
        out_undecodable[topic] = out_undecodable.get(topic, 0) + n
    out_skipped = copy.deepcopy(undamaged["skipped_messages"])
    for topic, reasons in skipped.items():
        for reason, n in reasons.items():
            out_skipped.setdefault(topic, {})[reason] = (
                out_skipped.get(topic, {}).get(reason, 0) + n)
    return out_undecodable, out_skipped


@pytest.mark.parametrize("case", CASES)
def test_a_message_that_is_not_the_graph_s_is_left_out_and_counted(reference, recorded,
                                                                   undamaged, tmp_path, case):
    extra, undecodable, skipped = added(recorded, case)
    figures = measured(rebuilt(reference, recorded, tmp_path / "run", extra))
    check_same_figures(figures, undamaged)
    assert "null_reasons" not in figures
    assert (figures["undecodable_messages"], figures["skipped_messages"]) == with_counts(
        undamaged, undecodable, skipped)
    for topic in {t for t, *_ in extra}:
        assert figures["message_counts"][topic] == undamaged["message_counts"][topic] + sum(
            1 for name, *_ in extra if name == topic), topic


def test_of_two_messages_for_a_stamp_the_first_is_the_one_acted_on(reference, recorded,
                                                                   undamaged, tmp_path):
    """As every node acts on the first message of each stamp: an outside ground truth
    1 m off, before the plant's, is the tick's; the plant's is counted."""
    truth_type, t, truth = message_at(recorded, TRUTH)
    extra = [(TRUTH, t - 1, moved(truth_type, truth, 1.0))]
    figures = measured(rebuilt(reference, recorded, tmp_path / "run", extra))
    assert figures["tracking_max_error_m"] > 0.9 > undamaged["tracking_max_error_m"]
    check_same_figures(figures, undamaged, unless=(
        "tracking_rmse_m", "tracking_max_error_m", "tracking_p95_m", "within_0_15m_pct",
        "estimation_rmse_m", "velocity_estimation_rmse_mps", "estimation_nees_mean",
        "nees_inside_pct"))
    assert figures["skipped_messages"] == with_counts(
        undamaged, {}, {TRUTH: {"repeated_stamp": 1}})[1]


def test_a_singular_covariance_nulls_the_nees_alone_with_its_reason(reference, recorded,
                                                                    undamaged, tmp_path):
    """An estimate with a zero covariance, first of its stamp, is the tick's: its NEES
    has no value, so the NEES figures are null with the reason; every other figure stands."""
    estimate_type, t, estimate = message_at(recorded, ESTIMATE)

    def zero(msg):
        msg.pose.covariance[:] = 0.0
        msg.twist.covariance[:] = 0.0
    extra = [(ESTIMATE, t - 1, edited(estimate_type, estimate, zero))]
    figures = measured(rebuilt(reference, recorded, tmp_path / "run", extra))
    nees = ("estimation_nees_mean", "nees_inside_pct")
    assert undamaged["estimation_nees_mean"] is not None
    assert [figures[key] for key in nees] == [None, None]
    ticks = round(DURATION_S / 0.01) + 1
    assert figures["null_reasons"] == dict.fromkeys(
        nees, f"singular covariance at 1 of {ticks} samples")
    check_same_figures(figures, undamaged, unless=nees)
    assert figures["skipped_messages"] == with_counts(
        undamaged, {}, {ESTIMATE: {"repeated_stamp": 1}})[1]


# --- bags that cannot be read -----------------------------------------------------------


def copied(reference: Path, folder: Path, mcap: bytes | None, metadata: bool = True) -> Path:
    """A run folder with the run's params.yaml and a bag of ``mcap`` (no file: None)."""
    (folder / "bag").mkdir(parents=True)
    shutil.copy(reference / "params.yaml", folder / "params.yaml")
    if mcap is not None:
        (folder / "bag" / "bag.mcap").write_bytes(mcap)
    if metadata:
        shutil.copy(reference / "bag" / "metadata.yaml", folder / "bag" / "metadata.yaml")
    return folder


def summary_start(path: Path) -> int:
    with path.open("rb") as stream:
        reader = make_reader(stream)
        summary = reader.get_summary()
    return max(c.chunk_start_offset + c.chunk_length for c in summary.chunk_indexes)


def test_a_bag_cut_short_is_refused_in_one_line_that_points_to_the_repair(reference, undamaged,
                                                                          tmp_path):
    mcap = (reference / "bag" / "bag.mcap").read_bytes()
    for name, cut_at, metadata in (("killed", len(mcap) // 2, False),
                                   ("after its data", summary_start(reference / "bag" / "bag.mcap")
                                    + 100, False),
                                   ("with its metadata", len(mcap) - 10, True)):
        run = copied(reference, tmp_path / name.replace(" ", "_"), mcap[:cut_at], metadata)
        err = refused(run)
        assert "cut short" in err and f"quad-ros bag repair {run / 'bag'}" in err, (name, err)
    # The repair it points to gives the run's figures back.
    run = tmp_path / "after_its_data"
    assert run_cli("bag", "repair", str(run / "bag"))[0] == 0
    check_same_figures(measured(run), undamaged)


@pytest.mark.parametrize("what, bag, says", [
    ("random bytes", "garbage", "is not an MCAP file"),
    ("an empty file", "empty", "is empty"),
    ("a bag folder without a file", "no file", "holds no .mcap file"),
    ("no bag folder", "no folder", "is not a folder"),
])
def test_a_bag_that_is_no_bag_is_refused_in_one_line(reference, tmp_path, what, bag, says):
    mcap = {"garbage": random.Random(1).randbytes(200_000), "empty": b""}.get(bag)
    run = copied(reference, tmp_path / "run", mcap)
    if bag == "no folder":
        shutil.rmtree(run / "bag")
    assert says in refused(run), what


def test_a_flipped_bit_in_a_record_length_is_refused_in_one_line(reference, tmp_path):
    path = reference / "bag" / "bag.mcap"
    with path.open("rb") as stream:
        chunk = make_reader(stream).get_summary().chunk_indexes[0].chunk_start_offset
    mcap = bytearray(path.read_bytes())
    # A chunk: opcode, length (8), start and end times (8 + 8), size (8), CRC (4), its
    # compression's name (4 + n bytes), its records' length (8), then its records.
    (name,) = struct.unpack_from("<I", mcap, chunk + 1 + 8 + 28)
    record = chunk + 1 + 8 + 28 + 4 + name + 8
    mcap[record + 8] ^= 0x80  # the top byte of the first record's length (little endian)
    assert "is damaged" in refused(copied(reference, tmp_path / "run", bytes(mcap)))


def test_random_bit_flips_give_valid_json_or_one_line_never_a_traceback(reference, undamaged,
                                                                        tmp_path):
    """No CRC guards the chunks (rosbags writes none), so a flip in a value changes it
    unseen; whatever a flip hits, the answer is figures or one line."""
    mcap = (reference / "bag" / "bag.mcap").read_bytes()
    rng = random.Random(3)
    outcomes = {0: 0, 2: 0}
    for k in range(12):
        flipped = bytearray(mcap)
        flipped[rng.randrange(len(mcap))] ^= 1 << rng.randrange(8)
        run = copied(reference, tmp_path / f"flip{k}", bytes(flipped))
        code, out, err = run_cli("metrics", str(run))
        assert code in outcomes, (code, err)
        outcomes[code] += 1
        if code == 0:
            assert "tracking_rmse_m" in strict_json(out)
        else:
            assert out == "" and err.count("\n") == 1, err
    assert outcomes[0] > 0


# --- metrics.json, whoever writes it ------------------------------------------------------


def test_every_writer_of_metrics_json_writes_nulls_with_reasons_for_non_finite_figures(tmp_path):
    figures = {"scenario": "hover", "tracking_rmse_m": math.nan, "estimation_rmse_m": 0.25,
               "final_position_m": [0.0, math.inf, np.float64(5.0)],
               "vehicles": {"/quad1": {"landing_error_m": -math.inf}},
               "null_reasons": {"estimation_nees_mean": "singular covariance at 1 of 9 samples"}}
    (tmp_path / "run").mkdir()
    write_outputs(tmp_path / "run", figures, None, plots=False)
    write_run(tmp_path / "sweep", figures, {"nees": np.zeros(3)})
    run_text = (tmp_path / "run" / "metrics.json").read_text()
    assert (tmp_path / "sweep" / "metrics.json").read_text() == run_text
    written = strict_json(run_text)
    assert written["tracking_rmse_m"] is None and written["estimation_rmse_m"] == 0.25
    assert written["final_position_m"] == [0.0, None, 5.0]
    assert written["vehicles"]["/quad1"]["landing_error_m"] is None
    assert written["null_reasons"] == {
        "estimation_nees_mean": "singular covariance at 1 of 9 samples",
        "tracking_rmse_m": "non-finite: nan", "final_position_m.1": "non-finite: inf",
        "vehicles./quad1.landing_error_m": "non-finite: -inf"}
    assert math.isnan(figures["tracking_rmse_m"])  # the caller's figures are left as they were


# --- a live run that an outside publisher sends truncated bytes to ------------------------


def undecodable_in(bag: Path, topic: str) -> int:
    """Messages of ``topic`` in the bag that rosbags cannot decode."""
    store, bad = typestore(), 0
    with Reader(bag) as reader:
        for connection, _, data in reader.messages(
                [c for c in reader.connections if c.topic == topic]):
            try:
                store.deserialize_cdr(data, connection.msgtype)
            except Exception:  # noqa: BLE001  (the decoder's errors: the count is the point)
                bad += 1
    return bad


def test_truncated_messages_sent_during_a_run_leave_its_figures_and_counts(
        reference, recorded, undamaged, tmp_path):
    from sensor_msgs.msg import JointState  # noqa: PLC0415
    from nav_msgs.msg import Odometry  # noqa: PLC0415

    out = tmp_path / "run"
    command = message_at(recorded, COMMAND)[2]
    estimate = message_at(recorded, ESTIMATE)[2]
    child = subprocess.Popen(
        [sys.executable, "-m", "quad_ros.cli", "run", SCENARIO, "--seed", str(SEED),
         "--duration", str(DURATION_S), "--out", str(out), "--quiet", "--no-plots"],
        cwd=ROOT, env=subprocess_env(), stdin=subprocess.DEVNULL,
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        with Outsider("truncator") as outsider:
            # Sent from the run's start to its end: some while it flies, whatever the
            # machine's pace (those before the run's recorder has matched are lost).
            deadline = time.monotonic() + 300.0
            while child.poll() is None:
                assert time.monotonic() < deadline, "the run did not end within 300 s"
                outsider.send_raw(COMMAND, JointState, command[:len(command) // 2])
                outsider.send_raw(ESTIMATE, Odometry, estimate[:len(estimate) // 3])
                with contextlib.suppress(subprocess.TimeoutExpired):
                    child.wait(timeout=0.02)
        _, err = child.communicate(timeout=60)
    finally:
        if child.poll() is None:
            child.kill()
            child.wait()
    assert child.returncode == 0, err
    assert outsider.sent[COMMAND] > 0
    figures = strict_json((out / "metrics.json").read_text())
    check_same_figures({k: v for k, v in figures.items() if k in undamaged}, undamaged)
    # What the bag holds of them (all, or none once the recorder keeps the graph's
    # own publishers' messages only) is what the figures left out.
    for topic in (COMMAND, ESTIMATE):
        assert figures["undecodable_messages"].get(topic, 0) == undecodable_in(out / "bag", topic)
    print(f"\nsent {outsider.sent}; left out as undecodable {figures['undecodable_messages']}")
