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

"""Every bound of the command line: one line on stderr, exit code 2, and no folder written.

``--watchdog`` (finite, > 0), ``--workers`` (the cores, or the scheduler's
workers), ``--seeds`` and the runs of a sweep (counted, never listed, before
the bound), ``--scheduler`` and ``--dashboard`` addresses, and parameter files
of the wrong form given to ``quad-ros run --profile``, ``quad-ros sweep
--profile``, ``--set`` or a node's ``--params-file``. The local cluster's
scheduler, workers and HTTP server listen on 127.0.0.1, with no dashboard
unless ``--dashboard`` asks (read from the cluster, not a port scan).
"""

from __future__ import annotations

import contextlib
import io
import signal
from pathlib import Path

import pytest

from quad_ros import cli
from quad_ros.cli.arguments import available_cores
from quad_ros.core.params.getters import ParameterError
from quad_ros.sweep.spec import MAX_RUNS, parse_setting, seed_ranges

SWEEP = ("sweep", "hover", "--core", "--duration", "1", "--quiet", "--no-plots")


def quad_ros(*argv: str) -> tuple[int, str, str]:
    """``quad-ros ARGV`` in this process: exit code, stdout, stderr."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = cli.main(list(argv))
    return code, out.getvalue(), err.getvalue()


def refused(out: Path, *argv: str) -> str:
    """Run ``quad-ros ARGV --out OUT``; check it is refused in one line, exit code 2,
    with ``out`` not made; return the line."""
    code, stdout, stderr = quad_ros(*argv, "--out", str(out))
    assert code == 2, (code, stderr)
    assert stdout == "" and stderr.count("\n") == 1, stderr
    assert "Traceback" not in stderr
    assert not out.exists(), f"{out} was written"
    return stderr.strip()


@pytest.mark.parametrize("seconds", ["0", "-1", "nan", "inf", "-inf", "soon"])
def test_a_watchdog_that_is_not_a_finite_positive_time_is_refused(tmp_path, seconds):
    line = refused(tmp_path / "run", "run", "hover", f"--watchdog={seconds}")
    assert line.startswith("quad-ros run: error: argument --watchdog:"), line
    assert repr(seconds) in line


@pytest.mark.parametrize("command", [SWEEP, ("report", "--quick")])
def test_more_workers_than_cores_is_refused(tmp_path, command):
    cores = available_cores()
    line = refused(tmp_path / "out", *command, "--workers", str(cores + 1))
    assert f"--workers {cores + 1}: this machine gives at most {cores} cores" in line, line
    assert f"at most {cores} workers" in line


@pytest.mark.parametrize("command", [SWEEP, ("report", "--quick")])
def test_no_workers_is_refused(tmp_path, command):
    line = refused(tmp_path / "out", *command, "--workers", "0")
    assert "argument --workers: must be at least 1, got 0" in line, line


def test_seeds_past_the_bound_are_counted_not_listed(tmp_path):
    # 10^11 seeds: refused from the ranges' count (a list of them would not fit
    # in memory, so the line itself shows none was made).
    line = refused(tmp_path / "out", *SWEEP, "--seeds", "0-99999999999")
    assert "--seeds 0-99999999999: 100000000000 seeds, at most 100 000 in one sweep" in line


def test_seed_ranges_merge_and_a_seed_is_a_64_bit_integer(tmp_path):
    assert seed_ranges("0-9,5-20,30") == [range(0, 21), range(30, 31)]
    assert len(seed_ranges(f"0-{MAX_RUNS - 1}")[0]) == MAX_RUNS
    line = refused(tmp_path / "out", *SWEEP, "--seeds", "9" * 5000)
    assert "a seed is at most 9223372036854775807" in line, line


def test_runs_past_the_bound_are_refused_before_any_combination_is_made(tmp_path):
    line = refused(tmp_path / "out", *SWEEP, "--seeds", f"0-{MAX_RUNS - 1}",
                   "--set", "estimator.use_specific_force=true,false")
    assert f"{MAX_RUNS} seeds x 2 values = {2 * MAX_RUNS} runs, at most 100 000" in line, line


@pytest.mark.parametrize("address, says", [
    ("garbage://x:y", "the scheme must be one of tcp://, tls://, ws://, wss://, inproc://, ucx://"),
    ("tcp://host:0", "port 0 is not in 1-65535"),
    ("tcp://host:70000", "port 70000 is not in 1-65535"),
    ("tcp://:8786", "expected tcp://host:port"),
    ("tcp://host", "expected tcp://host:port"),
    ("tcp://ho st:8786", "expected tcp://host:port"),
    ("inproc://", "expected inproc://host/pid/n"),
])
def test_a_scheduler_address_of_no_dask_form_is_refused(tmp_path, address, says):
    line = refused(tmp_path / "out", *SWEEP, "--scheduler", address)
    assert line.startswith("quad-ros sweep: error: argument --scheduler:") and says in line, line


@pytest.mark.parametrize("address", ["8787", "host:", "127.0.0.1:99999", "http://h:1"])
def test_a_dashboard_address_of_no_host_port_form_is_refused(tmp_path, address):
    line = refused(tmp_path / "out", *SWEEP, "--dashboard", address)
    assert line.startswith("quad-ros sweep: error: argument --dashboard:"), line


# --- the local cluster: what it listens on, and a scheduler's size -------------------


@pytest.fixture(scope="module")
def local():
    """A client on a local cluster as a sweep makes it (one worker, no --dashboard)."""
    from quad_ros.sweep.execute import dask_client  # noqa: PLC0415 (Dask: only here)

    client, cluster = dask_client(None, None, runs=1)
    try:
        yield client, cluster
    finally:
        client.close()
        cluster.close()


def test_the_local_cluster_listens_on_loopback_with_no_dashboard(local):
    client, cluster = local
    assert len(client.nthreads()) == 1  # never more workers than runs
    info = client.scheduler_info()
    assert info["address"].startswith("tcp://127.0.0.1:")
    assert all(address.startswith("tcp://127.0.0.1:") for address in info["workers"])
    # The scheduler's HTTP server (the dashboard's, when there is one) always runs:
    # here on 127.0.0.1 only.
    assert cluster.scheduler.http_server.address == "127.0.0.1"
    assert set(info["services"]) == {"dashboard"}  # the scheduler's only HTTP service


def test_a_local_worker_leaves_ctrl_c_to_the_command(local):
    # A terminal's Ctrl-C reaches the workers too: they ignore it, and the command
    # stops them (test_sweep.py: test_ctrl_c_ends_a_sweep_and_its_workers).
    client, _ = local
    assert set(client.run(signal.getsignal, signal.SIGINT).values()) == {signal.SIG_IGN}


def test_a_dashboard_is_served_where_it_is_asked(monkeypatch):
    from quad_ros.sweep import execute  # noqa: PLC0415 (Dask: only here)

    made = {}

    class Recorded:  # the cluster and client, as the sweep asks for them
        dashboard_link = "http://127.0.0.1:8787/status"

        def __init__(self, *args, **kwargs):
            made.setdefault(type(self).__name__, kwargs)

    monkeypatch.setattr(execute, "LocalCluster", type("LocalCluster", (Recorded,), {}))
    monkeypatch.setattr(execute, "Client", type("Client", (Recorded,), {}))
    with execute.local_dashboard("127.0.0.1:8787"), \
            contextlib.redirect_stderr(io.StringIO()) as err:
        execute.dask_client(1, None, runs=1)
    cluster = made["LocalCluster"]
    assert cluster["host"] == "127.0.0.1" and cluster["dashboard_address"] == "127.0.0.1:8787"
    assert cluster["scheduler_kwargs"] == {"dashboard": True}
    assert err.getvalue() == "quad-ros: Dask dashboard at http://127.0.0.1:8787/status\n"


def test_more_workers_than_the_scheduler_has_is_refused(tmp_path, local):
    _, cluster = local
    line = refused(tmp_path / "out", *SWEEP, "--seeds", "0-1", "--scheduler",
                   cluster.scheduler_address, "--workers", "2")
    assert f"--workers 2: the scheduler at {cluster.scheduler_address} has 1 workers" in line


def test_a_dashboard_with_a_scheduler_is_refused(tmp_path, local):
    _, cluster = local
    line = refused(tmp_path / "out", *SWEEP, "--scheduler", cluster.scheduler_address,
                   "--dashboard", "127.0.0.1:0")
    assert "--dashboard is for the local cluster" in line, line


# --- parameter files given to the commands ---------------------------------------------


BAD_FILES = {
    "not UTF-8": ("/**:\n  ros__parameters:\n    a: \xff\n".encode("latin-1"), "is not UTF-8"),
    "an alias": (b"/**:\n  ros__parameters:\n    a: &x 1.0\n    b: *x\n", "an anchor (&x)"),
    "no ros__parameters": (b"/**:\n  a: 1\n", "has no ros__parameters"),
    "too long an array": (b"/**:\n  ros__parameters:\n    initial_state: ["
                          + b"0.0, " * 20_000 + b"0.0]\n", "an array of more than 10000"),
}


@pytest.fixture(params=BAD_FILES)
def bad_file(request, tmp_path) -> tuple[Path, str]:
    content, says = BAD_FILES[request.param]
    path = tmp_path / "profile.yaml"
    path.write_bytes(content)
    return path, says


@pytest.mark.parametrize("command", [("run", "hover"), SWEEP])
def test_a_profile_not_of_the_ros_form_is_refused_before_anything_is_written(
        tmp_path, bad_file, command):
    path, says = bad_file
    line = refused(tmp_path / "out", *command, "--profile", str(path))
    assert line.startswith(f"quad-ros: error: parameter file {path}") and says in line, line


def test_a_node_refuses_such_a_params_file_in_one_line(bad_file):
    from quad_ros.nodes.base import check_command_line  # noqa: PLC0415 (rclpy: only here)

    path, says = bad_file
    with pytest.raises(ParameterError, match=f"parameter file {path}") as error:
        check_command_line("plant", ["plant", "--ros-args", "--params-file", str(path)])
    assert says in str(error.value) and "\n" not in str(error.value)


@pytest.mark.parametrize("value, says", [
    ("&a 0.3", "an anchor (&a)"), ("!!binary aGk=", "a tag"),
    ("[" + "0.3," * 10_001 + "0.3]", "an array of more than 10000 elements"),
])
def test_a_set_value_is_read_as_a_parameter_file_is(value, says):
    with pytest.raises(ParameterError, match="--set vehicle.mass_kg: the value") as error:
        parse_setting(f"vehicle.mass_kg={value}")
    assert says in str(error.value)
