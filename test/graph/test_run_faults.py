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
cannot take the run (docs/faults.md)."""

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

from quad_ros import cli
from quad_ros.cli import run as cli_run
from quad_ros.ros.domain import DomainBusy, DomainClaim, domain_id
from quad_ros.run.plan import plan_run

from helpers import NS, ROOT, check_readable_bag, subprocess_env, wait_for_exit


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
