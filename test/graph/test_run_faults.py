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

"""What ends or refuses a run from outside: a node killed, the bringup killed, a
signal during start-up, a second graph on the domain, an output folder that
cannot take the run (docs/faults.md); and that a run says how it ended: one cut
short is never reported complete, a node that exits before the end is a death,
the watchdog names the node that did not answer, a signal after the flight
still leaves metrics.json, and a second sim clock is refused
(docs/interface.md, "Outputs")."""

from __future__ import annotations

import json
import os
import queue
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

from quad_ros import cli, signals
from quad_ros.cli import run as cli_run
from quad_ros.nodes.recorder import Recorder
from quad_ros.ros.domain import DomainBusy, DomainClaim, domain_id
from quad_ros.run import outputs
from quad_ros.run.in_process import InProcessRun
from quad_ros.run.phases import expected_endpoints
from quad_ros.run.plan import plan_run
from quad_ros.run.processes import ProcessesRun
from quad_ros.run.ticks import TickWatch

from helpers import NS, ROOT, check_readable_bag, stamp_ns, subprocess_env, wait_for_exit
from hostile import Outsider


class Bringup:
    """``quad-ros run`` in its own process, its stderr read line by line as it comes."""

    def __init__(self, out: Path, *args: str, scenario: str = "mission_noisy") -> None:
        self.out = out
        self.lines: queue.Queue[str] = queue.Queue()
        self.stderr: list[str] = []
        self.child = subprocess.Popen(
            [sys.executable, "-m", "quad_ros.cli", "run", scenario, "--out", str(out),
             "--quiet", "--no-plots", *args],
            cwd=ROOT, env=subprocess_env(), stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
            stderr=subprocess.PIPE, text=True,
            # As from a terminal, whatever the test runner's own SIGINT disposition is.
            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        for line in self.child.stderr:
            self.lines.put(line)

    def wait_for_line(self, text: str, timeout_s: float = 120.0) -> float:
        """Block until a stderr line holds ``text``; the wall time it was read."""
        deadline = time.perf_counter() + timeout_s
        while True:
            remaining = deadline - time.perf_counter()
            assert remaining > 0 and self.child.poll() is None or not self.lines.empty(), \
                f"no line with {text!r}: {''.join(self.stderr)[-2000:]}"
            try:
                line = self.lines.get(timeout=min(max(remaining, 0.01), 0.5))
            except queue.Empty:
                continue
            self.stderr.append(line)
            if text in line:
                return time.perf_counter()

    def finish(self, timeout_s: float = 60.0) -> tuple[int, str]:
        """Wait for the end; its exit code and all of its stderr."""
        try:
            self.child.wait(timeout=timeout_s)
        finally:
            if self.child.poll() is None:
                self.child.kill()
                self.child.wait()
        self._reader.join(timeout=10)
        while not self.lines.empty():
            self.stderr.append(self.lines.get())
        return self.child.returncode, "".join(self.stderr)

    def node_pids(self) -> dict[str, int]:
        """The node processes of this run by role (their command line names the role)."""
        found = {}
        children = Path(f"/proc/{self.child.pid}/task/{self.child.pid}/children")
        for pid in children.read_text().split():
            try:
                cmdline = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if "quad_ros.nodes." in cmdline:
                role = cmdline.split("quad_ros.nodes.")[1].split(" ")[0]
                found[f"{role}:{pid}"] = int(pid)
        return found


def alive(pid: int) -> bool:
    """Whether process ``pid`` exists and is not a zombie."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


def one_line(stderr: str, prefix: str) -> str:
    """The only line of ``stderr`` starting with ``prefix`` (and no traceback)."""
    assert "Traceback" not in stderr and "[FATAL]" not in stderr, stderr[-3000:]
    lines = [line for line in stderr.splitlines() if line.startswith(prefix)]
    assert len(lines) == 1, stderr[-3000:]
    return lines[0]


# --- a node dies, the bringup dies ---------------------------------------------------------


def test_a_killed_node_ends_the_run_naming_it_with_metrics_and_a_readable_bag(tmp_path):
    run = Bringup(tmp_path / "out", "--processes")
    run.wait_for_line("[quad.plant]: started")
    nodes = run.node_pids()
    estimator = [pid for name, pid in nodes.items() if name.startswith("estimator:")]
    assert len(estimator) == 1
    os.kill(estimator[0], signal.SIGKILL)
    killed = time.perf_counter()
    seen = run.wait_for_line("run ended early")
    code, stderr = run.finish()
    line = one_line(stderr, "quad-ros: run ended early")
    assert line == f"quad-ros: run ended early: node {NS}/estimator exited with code -9"
    assert code == 1
    figures = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert figures["ended"] == f"node {NS}/estimator exited with code -9"
    check_readable_bag(tmp_path / "out" / "bag")
    assert not [name for name, pid in nodes.items() if alive(pid)]
    # Reported, not asserted: speed is measured by the bench, not by tests.
    print(f"run ended {seen - killed:.2f} s after the estimator was killed")


@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM])
def test_no_node_process_outlives_the_bringup_whatever_signal_ends_it(tmp_path, signum):
    run = Bringup(tmp_path / "out", "--processes")
    run.wait_for_line("[quad.plant]: started")
    nodes = run.node_pids()
    assert len(nodes) == len(plan_run("mission_noisy").roles)  # a process per node
    run.child.send_signal(signum)
    run.finish()
    left = wait_for_exit(nodes.values(), timeout_s=30.0)
    assert not left, [name for name, pid in nodes.items() if pid in left]


# --- signals during start-up -----------------------------------------------------------------

#: When during start-up the signal comes: the stderr line that marks the moment.
STARTUP_MOMENTS = {
    "rclpy imported, nodes being made": "[quad.plant]: nonlinear model",
    "graph connecting": "[recorder]: recording",
}


@pytest.mark.parametrize("processes", [False, True], ids=["one process", "processes"])
@pytest.mark.parametrize("moment", list(STARTUP_MOMENTS))
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_during_start_up_exits_130_or_143_with_one_line(tmp_path, processes, moment,
                                                                 signum):
    run = Bringup(tmp_path / "out", *(["--processes"] if processes else []), scenario="hover")
    run.wait_for_line(STARTUP_MOMENTS[moment])
    run.child.send_signal(signum)
    code, stderr = run.finish()
    assert code == 128 + signum, stderr[-3000:]
    assert "Traceback" not in stderr and "[FATAL]" not in stderr, stderr[-3000:]
    assert "Exception" not in stderr, stderr[-3000:]


def test_a_signal_before_the_run_says_so_in_one_line(tmp_path, capfd):
    def stop(*_args):
        os.kill(os.getpid(), signal.SIGTERM)

    # The signal comes while the scenario is being loaded, before any node exists.
    original = cli_run.Path
    try:
        cli_run.Path = lambda *a: (stop(), original(*a))[1]
        code = cli.main(["run", "hover", "--out", str(tmp_path / "out"), "--quiet"])
    finally:
        cli_run.Path = original
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
    captured = capfd.readouterr()
    assert code == 143
    assert captured.err.strip() == "quad-ros: stopped by SIGTERM"


# --- one graph per domain ---------------------------------------------------------------------


def test_a_second_run_on_the_domain_is_refused_before_it_writes_anything(tmp_path, capfd):
    first = Bringup(tmp_path / "first", "--realtime", "--duration", "60", scenario="hover")
    try:
        first.wait_for_line("[quad.plant]: started")
        second = tmp_path / "second"
        code = cli.main(["run", "hover", "--out", str(second), "--quiet", "--no-plots"])
        captured = capfd.readouterr()
    finally:
        first.child.send_signal(signal.SIGINT)
        first.finish()
    line = one_line(captured.err, "quad-ros: error:")
    assert code == 2
    assert f"(process {first.child.pid}) runs on ROS domain {domain_id()}" in line
    assert "ROS_DOMAIN_ID=" in line
    assert not second.exists()


def test_the_domain_is_free_again_once_its_run_is_gone():
    with DomainClaim(domain=231) as claim:
        with pytest.raises(DomainBusy, match=f"process {os.getpid()}"):
            DomainClaim(domain=231)
        assert claim.domain == 231
    DomainClaim(domain=231).release()  # released: claimed again at once


def test_a_killed_run_leaves_its_domain_free(tmp_path):
    holder = subprocess.Popen(
        [sys.executable, "-c", "import sys; from quad_ros.ros.domain import DomainClaim; "
         "c = DomainClaim(domain=230); print('held', flush=True); sys.stdin.read()"],
        cwd=ROOT, env=subprocess_env(), stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "held\n"
        with pytest.raises(DomainBusy, match=f"process {holder.pid}"):
            DomainClaim(domain=230)
    finally:
        holder.kill()
        holder.wait()
    DomainClaim(domain=230).release()


# --- output folders ---------------------------------------------------------------------------


def refused_run(out: Path, capfd) -> str:
    code = cli.main(["run", "hover", "--out", str(out), "--quiet", "--no-plots",
                     "--duration", "1"])
    captured = capfd.readouterr()
    assert code == 2
    return one_line(captured.err, "quad-ros: error:")


def test_an_earlier_runs_folder_is_refused_and_left_untouched(tmp_path, capfd):
    out = tmp_path / "run"
    out.mkdir()
    (out / "params.yaml").write_text("# an earlier run's parameters\n")
    (out / "metrics.json").write_text("{}\n")
    before = {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()}
    line = refused_run(out, capfd)
    assert "holds a run already" in line and "--out" in line
    assert {p.name: (p.read_bytes(), p.stat().st_mtime_ns) for p in out.iterdir()} == before


def test_an_output_folder_under_a_file_is_refused_in_one_line(tmp_path, capfd):
    (tmp_path / "file").write_text("")
    assert refused_run(tmp_path / "file" / "run", capfd).endswith("Not a directory")


def test_an_output_folder_name_too_long_is_refused_in_one_line(tmp_path, capfd):
    assert refused_run(tmp_path / ("r" * 300), capfd).endswith("File name too long")


def test_a_read_only_output_folder_is_refused_in_one_line(tmp_path, capfd):
    folder = tmp_path / "ro"
    folder.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "ro,size=1M", "tmpfs", str(folder)],
                             capture_output=True)
    if mounted.returncode != 0:
        pytest.skip("a read-only file system cannot be mounted here (needs root)")
    try:
        assert refused_run(folder / "run", capfd).endswith("Read-only file system")
        assert list(folder.iterdir()) == []
    finally:
        subprocess.run(["umount", str(folder)], check=True)


# --- how a run says it ended -------------------------------------------------------------

PERIOD_NS = 10_000_000  # the control period of the shipped profiles, 100 Hz


def node_pid(run: Bringup, role: str) -> int:
    """The process of one node of the run, by its role (a sensor's runs ``mains.<role>``)."""
    children = Path(f"/proc/{run.child.pid}/task/{run.child.pid}/children").read_text()
    found = [int(pid) for pid in children.split()
             if any(f"{entry}" in Path(f"/proc/{pid}/cmdline").read_bytes().decode()
                    for entry in (f"quad_ros.nodes.{role} ", f"mains.{role}("))]
    assert len(found) == 1, (role, found)
    return found[0]


def figures_of(out: Path) -> dict:
    return json.loads((out / "metrics.json").read_text())


def contiguous_ticks_s(bag: Path, topic: str) -> float:
    """The last tick of ``topic`` in the bag reached from tick 0 with none missing, s."""
    from quad_ros.bag.reader import read_bag  # noqa: PLC0415

    stamps = {stamp_ns(record.message) for record in read_bag(bag, topics=[topic])}
    tick = 0
    while (tick + 1) * PERIOD_NS in stamps:
        tick += 1
    return tick * PERIOD_NS * 1e-9


# --- what the bringup takes for progress -------------------------------------------------


def test_outside_stamps_neither_move_the_run_on_nor_end_it():
    ticks = TickWatch(f"{NS}/ground_truth/odom", PERIOD_NS)
    final_ns = 400 * PERIOD_NS
    for topic in ("/clock", f"{NS}/ground_truth/odom", f"{NS}/rotor_cmd"):
        ticks.on_stamp(topic, final_ns)  # seven of these cut a run at t = 5.01 s
    assert ticks.reached_ns == -1
    for tick in range(3):
        ticks.on_stamp(f"{NS}/ground_truth/odom", tick * PERIOD_NS)
        ticks.on_stamp(f"{NS}/rotor_cmd", tick * PERIOD_NS)
    assert ticks.reached_ns == 2 * PERIOD_NS
    assert not ticks.complete(["/clock", f"{NS}/rotor_cmd"], final_ns)
    ticks.on_stamp(f"{NS}/ground_truth/odom", 200 * PERIOD_NS)  # a jump: not the plant's
    assert ticks.reached_ns == 2 * PERIOD_NS


def test_the_watchdog_names_the_node_that_stopped_answering_the_offers():
    # The gps's fix of the tick reached the bringup, not the estimator, and then the
    # gps stopped: the plant offers the tick again and again; the IMU, gyro and baro
    # answer each offer, the gps no more, and the estimator never.
    plan = plan_run("mission_noisy", duration_s=10.0)
    run = InProcessRun(plan, Path("params.yaml"), Path("bag"))
    stamp = 10 * PERIOD_NS  # a tick the gps (10 Hz) is due at
    lead = f"{NS}/ground_truth/odom"
    for tick in range(10):
        run.ticks.on_stamp(lead, tick * PERIOD_NS, wall_s=tick * 0.01)
    topics = [topic for _, role, topic in plan.tick_outputs(stamp) if role != "estimator"]
    assert f"{NS}/gps/fix" in topics
    for offer in range(6):
        wall = 1.0 + 0.25 * offer
        for topic in topics:
            if offer == 0 or topic != f"{NS}/gps/fix":
                run.ticks.on_stamp(topic, stamp, wall_s=wall + 0.001)
    assert run.silent_node() == f"{NS}/gps"
    # Every output in, and no next tick: the plant did not go on.
    run.ticks.on_stamp(f"{NS}/gps/fix", stamp, wall_s=3.0)
    for _, _, topic in plan.tick_outputs(stamp):
        run.ticks.on_stamp(topic, stamp, wall_s=3.0)
    assert run.silent_node() == f"{NS}/plant"


def test_a_node_that_stopped_reporting_is_named_before_the_outputs_it_holds_up(tmp_path):
    # The gps stopped (SIGSTOP) at a tick it is not due at, and the estimator, whose
    # shared-memory port the gps held, gets nothing more: its estimate is the first
    # output missing, but the gps is the node that stopped (no /diagnostics report).
    plan = plan_run("mission_noisy", duration_s=10.0)
    run = ProcessesRun(plan, tmp_path / "params.yaml", tmp_path / "bag")
    stamp = PERIOD_NS  # tick 1: the IMU and gyro are due, the gps is not
    run.ticks.on_stamp(f"{NS}/ground_truth/odom", 0)
    for _, role, topic in plan.tick_outputs(stamp):
        if role != "estimator":
            run.ticks.on_stamp(topic, stamp)
    assert f"{NS}/gps/fix" not in [t for _, _, t in plan.tick_outputs(stamp)]
    assert run.silent_node() == f"{NS}/estimator"
    now = time.perf_counter()
    run.reported_wall_s = {name: now for name in plan.node_names()}
    run.reported_wall_s[f"{NS}/gps"] = now - 10.0
    assert run.silent_node() == f"{NS}/gps"


class Exited:
    """A node process that has exited with ``code``."""

    def __init__(self, code: int) -> None:
        self.code = code

    def poll(self) -> int:
        return self.code


def test_a_plant_that_exits_with_0_before_the_end_is_a_node_death(tmp_path, monkeypatch):
    plan = plan_run("hover", duration_s=10.0)
    run = ProcessesRun(plan, tmp_path / "params.yaml", tmp_path / "bag")
    run.children = {f"{NS}/plant": Exited(0)}
    for tick in range(3):
        run.ticks.on_stamp(f"{NS}/ground_truth/odom", tick * PERIOD_NS)
    assert run.dead_node(started=True) is None  # what it sent may still be on its way
    monkeypatch.setattr("quad_ros.run.processes.EXIT_GRACE_S", 0.0)
    assert run.dead_node(started=True) == (
        f"node {NS}/plant exited with code 0 at t = 0.020 s, before the scenario's end")
    run.final_reports.add(f"{NS}/plant")  # it said "scenario complete": done
    assert run.dead_node(started=True) is None


# --- a run cut short says so ------------------------------------------------------------


def wait_for_sim_time(outsider: Outsider, t_s: float, child: subprocess.Popen) -> None:
    """Block until ``/clock``, as the outsider's own reader gets it, reaches ``t_s``."""
    from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415
    from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: PLC0415
    from rosgraph_msgs.msg import Clock  # noqa: PLC0415

    latest = [-1]
    subscription = outsider.node.create_subscription(
        Clock, "/clock", lambda m: latest.__setitem__(0, m.clock.sec * 10**9 + m.clock.nanosec),
        QoSProfile(depth=1, reliability=ReliabilityPolicy.BEST_EFFORT))
    executor = SingleThreadedExecutor(context=outsider.context)
    executor.add_node(outsider.node)
    deadline = time.monotonic() + 60.0
    try:
        while latest[0] < t_s * 1e9:
            assert child.poll() is None and time.monotonic() < deadline, \
                f"/clock at {latest[0] * 1e-9:.2f} s, not {t_s} s"
            executor.spin_once(timeout_sec=0.05)
    finally:
        executor.remove_node(outsider.node)
        executor.shutdown(timeout_sec=0)
        outsider.node.destroy_subscription(subscription)


@pytest.mark.parametrize("processes", [False, True], ids=["one process", "processes"])
def test_outside_messages_stamped_at_the_final_tick_do_not_pass_for_the_end(tmp_path,
                                                                            processes):
    from quad_ros.ros.message_types import import_message_type  # noqa: PLC0415

    # In real time, so that the messages surely come while the run flies, and long
    # enough that a bringup they fooled stops it well before the end.
    duration_s = 8.0
    plan = plan_run("hover", duration_s=duration_s, realtime=True)
    out = tmp_path / "out"
    readers = {topic: subs + 1 for topic, (_, subs) in expected_endpoints(plan).items()}
    with Outsider("intruder") as outsider:
        run = Bringup(out, "--realtime", "--duration", str(duration_s), "--watchdog", "5",
                      *(["--processes"] if processes else []), scenario="hover")
        messages = {}
        for topic in plan.final_topics():
            message = import_message_type(plan.topics()[topic])()
            stamp = message.header.stamp if hasattr(message, "header") else message.clock
            stamp.sec, stamp.nanosec = divmod(plan.final_stamp_ns, 1_000_000_000)
            messages[topic] = message
        # The outsider joins once the plant flies and its ticks have reached the
        # readers, as the graph's readers follow the writer they met first on a topic
        # (docs/interface.md, "Time and lockstep").
        run.wait_for_line("[quad.plant]: started")
        wait_for_sim_time(outsider, 0.3, run.child)
        for topic, message in messages.items():
            outsider.wait_for_readers(topic, type(message), readers=readers[topic],
                                      timeout_s=120.0)
            outsider.send(topic, message)
        outsider.wait_for_acks()
        code, stderr = run.finish(timeout_s=120.0)
    stdout = run.child.stdout.read()
    figures = figures_of(out)
    print(f"exit code {code}, ended: {figures['ended']}")  # which of the two ends it was
    if f"scenario complete at t = {duration_s:.3f} s" in stderr:  # the plant flew it all
        assert code == 0 and figures["ended"] is None, stderr[-3000:]
        assert figures["sim_time_s"] == pytest.approx(duration_s)
        assert contiguous_ticks_s(out / "bag", f"{NS}/ground_truth/odom") == pytest.approx(
            duration_s)
        return
    line = one_line(stderr, "quad-ros: run ended early: ")
    assert code == 1, stderr[-3000:]
    assert figures["ended"] and figures["ended"] in line
    assert figures["sim_time_s"] < duration_s
    assert figures["sim_time_s"] == pytest.approx(
        contiguous_ticks_s(out / "bag", f"{NS}/ground_truth/odom"), abs=0.025)
    assert stdout.startswith(f"partial run: ended at t = {figures['sim_time_s']:.2f} s: "
                             f"{figures['ended']}\n"), stdout


# --- a node that ends before the scenario ---------------------------------------------


def test_a_plant_ended_by_sigterm_ends_the_run_as_a_node_death(tmp_path):
    out = tmp_path / "out"
    run = Bringup(out, "--processes", "--duration", "60", "--watchdog", "10", scenario="hover")
    run.wait_for_line("[quad.plant]: started")
    os.kill(node_pid(run, "plant"), signal.SIGTERM)
    code, stderr = run.finish()
    line = one_line(stderr, "quad-ros: run ended early: ")
    assert line == f"quad-ros: run ended early: node {NS}/plant exited with code 143"
    assert code == 1
    figures = figures_of(out)
    assert figures["ended"] == f"node {NS}/plant exited with code 143"
    assert figures["sim_time_s"] < 60.0
    assert run.child.stdout.read().startswith(
        f"partial run: ended at t = {figures['sim_time_s']:.2f} s: {figures['ended']}\n")
    check_readable_bag(out / "bag")


def test_the_watchdog_names_the_stopped_gps_whatever_stamps_its_topic_carries(tmp_path):
    # The gps is stopped (SIGSTOP); a fix stamped far ahead comes on its topic from
    # outside (the estimator keeps it for that tick). The estimator waits for the
    # gps's fix of the next tick it is due at: the gps is the one that did not answer.
    from sensor_msgs.msg import NavSatFix  # noqa: PLC0415

    out = tmp_path / "out"
    run = Bringup(out, "--processes", "--duration", "10", "--watchdog", "5",
                  scenario="mission_noisy")
    gps = None
    try:
        with Outsider("ahead") as outsider:
            run.wait_for_line("[quad.plant]: started")
            gps = node_pid(run, "gps")
            os.kill(gps, signal.SIGSTOP)
            fix = NavSatFix()
            fix.header.stamp.sec = 50
            outsider.wait_for_readers(f"{NS}/gps/fix", NavSatFix, readers=2)
            outsider.send(f"{NS}/gps/fix", fix)
            outsider.wait_for_acks()
            code, stderr = run.finish(timeout_s=120.0)
    finally:
        if gps is not None and run.child.poll() is None:
            os.kill(gps, signal.SIGCONT)
    line = one_line(stderr, "quad-ros: run ended early: ")
    assert line.endswith(f"node {NS}/gps did not answer"), line
    assert code == 1
    assert figures_of(out)["ended"] == line.removeprefix("quad-ros: run ended early: ")


@pytest.mark.parametrize("processes", [False, True], ids=["one process", "processes"])
def test_in_real_time_a_node_stopped_for_half_a_second_catches_up(tmp_path, processes):
    """In real time the plant waits for no one: the whole run (one process) or its
    estimator (``--processes``) stopped for half a second wakes to some fifty ticks
    of backlog, far past the tick window, and a burst of catch-up ticks. Each node
    acts on each tick it can, without an input it lost, passing over the ticks all of
    whose inputs it lost: every per-tick stream goes on to the scenario's end."""
    from quad_ros.bag.reader import read_bag  # noqa: PLC0415

    out = tmp_path / "out"
    duration_s = 6.0
    run = Bringup(out, "--realtime", "--duration", str(duration_s),
                  *(["--processes"] if processes else []))
    stopped = None
    try:
        run.wait_for_line("[quad.plant]: started")
        stopped = node_pid(run, "estimator") if processes else run.child.pid
        os.kill(stopped, signal.SIGSTOP)
        time.sleep(0.5)  # the fault itself: how long the process stays stopped
        os.kill(stopped, signal.SIGCONT)
        stopped = None
        code, stderr = run.finish(timeout_s=120.0)
    finally:
        if stopped is not None:
            os.kill(stopped, signal.SIGCONT)
    assert code == 0, stderr[-3000:]
    assert "Traceback" not in stderr
    figures = figures_of(out)
    print({name: {k: v for k, v in counts.items() if "tick" in k}
           for name, counts in figures["node_counts"].items()})
    assert figures["ended"] is None and figures["sim_time_s"] == pytest.approx(duration_s)
    last: dict[str, int] = {}
    for record in read_bag(out / "bag", topics=[f"{NS}/estimate/odom", f"{NS}/rotor_cmd",
                                                f"{NS}/imu/data", f"{NS}/reference"]):
        last[record.topic] = max(last.get(record.topic, -1), stamp_ns(record.message))
    end_ns = round(duration_s * 1e9)
    assert all(stamp >= end_ns - 2 * PERIOD_NS for stamp in last.values()), last
    assert len(last) == 4, last


# --- a signal after the flight --------------------------------------------------------


def signal_in(monkeypatch, owner, name: str, signum: int) -> None:
    """Send ``signum`` to this process as ``owner.name`` is called (once)."""
    original = getattr(owner, name)
    sent = []

    def patched(*args, **kwargs):
        if not sent:
            sent.append(signum)
            os.kill(os.getpid(), signum)
        return original(*args, **kwargs)

    monkeypatch.setattr(owner, name, patched)


def run_here(out: Path, *args: str) -> int:
    """``quad-ros run hover`` in this process; the signal handlers restored after."""
    try:
        return cli.main(["run", "hover", "--out", str(out), "--quiet", "--no-plots", *args])
    finally:
        signals.install()  # no signal left pending for the next test
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


#: Where a signal comes once the flight is over: the bag being closed, and each step
#: from the closed bag to metrics.json.
AFTER_THE_FLIGHT = {
    "the bag closing": (Recorder, "close"),
    "the bag read back": (outputs, "read_flights"),
    "the figures": (outputs, "graph_figures"),
    "metrics.json written": (outputs, "write_outputs"),
}


@pytest.mark.parametrize("moment", list(AFTER_THE_FLIGHT))
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_after_the_flight_exits_with_it_and_leaves_metrics(tmp_path, monkeypatch,
                                                                    capfd, moment, signum):
    signal_in(monkeypatch, *AFTER_THE_FLIGHT[moment], signum)
    code = run_here(tmp_path / "out", "--duration", "1")
    captured = capfd.readouterr()
    assert code == 128 + signum, captured.err[-3000:]
    assert "Traceback" not in captured.err
    figures = figures_of(tmp_path / "out")
    assert figures["sim_time_s"] == pytest.approx(1.0)  # the flight was complete
    assert figures["ended"] is None and figures["tracking_rmse_m"] is not None


def test_a_signal_while_the_bag_of_a_watchdog_end_closes_exits_130(tmp_path, monkeypatch,
                                                                  capfd):
    from sensor_msgs.msg import JointState  # noqa: PLC0415

    signal_in(monkeypatch, Recorder, "close", signal.SIGINT)
    # The controller left out, its place taken by a publisher that never sends.
    with Outsider("silent_controller") as outsider:
        outsider.publisher(f"{NS}/rotor_cmd", JointState)
        code = run_here(tmp_path / "out", "--duration", "1", "--without", "controller",
                        "--watchdog", "1")
    captured = capfd.readouterr()
    assert code == 130, captured.err[-3000:]
    figures = figures_of(tmp_path / "out")
    assert figures["ended"] == ("no progress for 1 s at t = 0.000 s: node /quad/controller "
                                "(left out: --without) did not answer")
    assert figures["interrupted"] is True and figures["sim_time_s"] == 0.0


# --- one sim clock per domain ---------------------------------------------------------


def test_a_plant_started_by_hand_on_the_domain_of_a_running_graph_refuses(tmp_path):
    run = Bringup(tmp_path / "out", "--processes", "--realtime", "--duration", "60",
                  scenario="hover")
    try:
        run.wait_for_line("[quad.plant]: started")
        started = time.perf_counter()
        second = subprocess.run(
            [sys.executable, "-c",
             "import sys; from quad_ros.nodes.plant import main; sys.exit(main())"],
            cwd=ROOT, env=subprocess_env(), stdin=subprocess.DEVNULL, capture_output=True,
            text=True, timeout=60)
        print(f"refused in {time.perf_counter() - started:.2f} s")
    finally:
        run.child.send_signal(signal.SIGINT)
        code, stderr = run.finish()
    assert second.returncode == 2, second.stderr[-2000:]
    line = one_line(second.stderr, "plant: error: ")
    assert line.startswith(f"plant: error: a quad_ros graph (process {run.child.pid}) runs "
                           f"on ROS domain {domain_id()}: ")
    assert "ROS_DOMAIN_ID" in line
    assert code == 130, stderr[-2000:]  # the running graph went on until Ctrl-C


def test_a_second_sim_clock_appearing_while_a_graph_runs_is_refused_in_one_line(tmp_path):
    from rosgraph_msgs.msg import Clock  # noqa: PLC0415

    run = Bringup(tmp_path / "out", "--realtime", "--duration", "60", scenario="hover")
    try:
        with Outsider("second_clock") as outsider:
            run.wait_for_line("[quad.plant]: started")
            outsider.publisher("/clock", Clock)
            run.wait_for_line("quad-ros: refused another sim clock", timeout_s=30.0)
    finally:
        run.child.send_signal(signal.SIGINT)
        code, stderr = run.finish()
    line = one_line(stderr, "quad-ros: refused another sim clock")
    assert line == (f"quad-ros: refused another sim clock on ROS domain {domain_id()}: "
                    "/second_clock publishes /clock; this run keeps to its own plant's ticks "
                    "(give each graph its own ROS_DOMAIN_ID)")
    assert code == 130
