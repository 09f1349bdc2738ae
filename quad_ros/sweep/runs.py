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

"""One run of a sweep, in a worker: the core loop in the worker, the graph in a child process."""

from __future__ import annotations

import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Mapping

import numpy as np
from domain_coordinator import domain_id

from quad_ros import signals
from quad_ros.core.closed_loop import simulate
from quad_ros.run.metrics_file import write_metrics
from quad_ros.run.outputs import core_figures, graph_figures, read_flights
from quad_ros.run.plan import plan_run
from quad_ros.sweep.consistency import Series, nees_of_run, series_to_arrays


METRICS_FILE = "metrics.json"
SERIES_FILE = "consistency.npz"


class RunFailed(RuntimeError):
    """A run of the sweep did not complete; the message is one line."""


def run_one(job: Mapping[str, Any]) -> dict[str, Any]:
    """Run one seed of one combination; the Dask task. Pure in its arguments:

    ``job``: ``scenario``, ``profile``, ``seed``, ``overrides`` (``{section: {key:
    value}}``), ``core`` (bool), ``duration_s`` (or ``None``) and ``folder`` (the
    run's folder as the worker sees it: graph runs write their bag there).

    Returns ``{"figures": metrics.json's content, "series": the NEES (and NIS)
    series as :func:`~quad_ros.sweep.consistency.series_to_arrays` arrays,
    "cpu_s": the CPU time the run took}``.
    """
    def cpu_s() -> float:
        # The worker's own CPU, and its children's (a graph run's process) once waited for.
        own = resource.getrusage(resource.RUSAGE_SELF)
        children = resource.getrusage(resource.RUSAGE_CHILDREN)
        return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime

    before = cpu_s()
    result = _run_core(job) if job["core"] else _run_graph(job)
    # A worker running several tasks at once counts their CPU together: exact with
    # the local cluster's single-threaded workers, approximate elsewhere.
    result["cpu_s"] = cpu_s() - before
    return result


def _run_core(job: Mapping[str, Any]) -> dict[str, Any]:
    plan = plan_run(job["scenario"], seed=job["seed"], profile=job["profile"],
                    duration_s=job["duration_s"], overrides=job["overrides"])
    result = simulate(plan.sections, seed=plan.seed, duration_s=plan.duration_s)
    figures = core_figures(plan, result, job["profile"])
    return {"figures": figures, "series": series_to_arrays(run_series(result))}


def run_series(result: Any) -> dict[str, Any]:
    """The consistency series of a run: NEES per block over every tick, and the NIS
    of each fusion channel where the run carries them (the core loop's
    ``result.extra["nis"]``: ``{channel: (dof, time_s, values)}``; the graph's
    estimator does not publish its innovations)."""
    series = nees_of_run(result.time_s, result.state, result.estimate, result.covariance)
    for channel, (dof, time_s, values) in sorted(result.extra.get("nis", {}).items()):
        series[f"nis.{channel}"] = Series(int(dof), time_s, values)
    return series


def _run_graph(job: Mapping[str, Any]) -> dict[str, Any]:
    """The graph in a child process on a ROS domain of its own; its figures are read
    back from the run's folder."""
    folder = Path(job["folder"])
    if folder.exists():  # an unfinished earlier attempt: its run starts over
        shutil.rmtree(folder)
    folder.parent.mkdir(parents=True, exist_ok=True)
    # domain_id() retries its reservation on an OSError raised inside the block:
    # nothing may escape it but the outcome.
    outcome: subprocess.CompletedProcess | BaseException
    with domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain),
                   ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        try:
            outcome = subprocess.run(
                [sys.executable, "-m", "quad_ros.sweep.runs", "--run-one"],
                input=json.dumps(dict(job)), env=env, capture_output=True, text=True,
                preexec_fn=signals.die_with(os.getpid()), check=False)
        except BaseException as error:  # noqa: BLE001  (re-raised below, outside the block)
            outcome = error
    if isinstance(outcome, BaseException):
        raise outcome
    if outcome.returncode != 0:
        lines = [line for line in outcome.stderr.splitlines() if line.strip()]
        raise RunFailed(f"seed {job['seed']}: the graph run exited with code "
                        f"{outcome.returncode}: {lines[-1] if lines else 'no message'}")
    figures = json.loads((folder / METRICS_FILE).read_text())
    with np.load(folder / SERIES_FILE) as arrays:
        series = {name: arrays[name] for name in arrays.files}
    return {"figures": figures, "series": series}


def child_main() -> int:
    """``python -m quad_ros.sweep.runs --run-one``: one graph run of the job on stdin, in
    this process's ROS domain; writes the run's figures and series to its folder."""
    signals.install()
    job = json.loads(sys.stdin.read())
    # The graph: only a graph run's own process loads rclpy, never a worker.
    from quad_ros.run.graph import run  # noqa: PLC0415 (rclpy)

    plan = plan_run(job["scenario"], seed=job["seed"], profile=job["profile"],
                    duration_s=job["duration_s"], overrides=job["overrides"])
    folder = Path(job["folder"])
    outcome = run(plan, folder, progress=False)
    # One pass of the bag, as quad-ros run reads it, keeping every tick for the NEES.
    flights = read_flights(plan, folder, wall_time_s=outcome.wall_time_s,
                           keep_s=[(0.0, plan.duration_s + 1.0)])
    figures = graph_figures(plan, outcome, flights, {
        "profile": job["profile"], "mode": "in_process (bus)", "lockstep": True, "without": [],
        "ros_domain_id": int(os.environ.get("ROS_DOMAIN_ID", "0"))})
    every = SimpleNamespace(**flights[plan.namespace].kept)
    series = nees_of_run(every.time_s, every.state, every.estimate, every.covariance)
    write_run(folder, figures, series_to_arrays(series))
    return 0


def write_atomically(path: Path, write) -> None:
    """``write(file)`` into a temporary file beside ``path``, then renamed onto it."""
    handle, temporary = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.")
    try:
        with os.fdopen(handle, "wb") as file:
            write(file)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def write_run(folder: Path, figures: Mapping[str, Any], series: Mapping[str, Any]) -> None:
    """A finished run's files: the series, then ``metrics.json`` (the mark of a
    finished run)."""
    folder.mkdir(parents=True, exist_ok=True)
    write_atomically(folder / SERIES_FILE, lambda file: np.savez_compressed(file, **series))
    write_metrics(folder / METRICS_FILE, figures)  # as quad-ros run writes it, atomically


def finished(folder: Path) -> bool:
    """The run in ``folder`` completed: both files are there and it was not ended early."""
    try:
        figures = json.loads((folder / METRICS_FILE).read_text())
    except (OSError, ValueError):
        return False
    return (folder / SERIES_FILE).is_file() and not figures.get("ended")


def read_run(folder: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The figures and series arrays of a finished run."""
    figures = json.loads((folder / METRICS_FILE).read_text())
    with np.load(folder / SERIES_FILE) as arrays:
        series = {name: arrays[name] for name in arrays.files}
    return figures, series


def flatten_figures(figures: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """metrics.json as one flat row: nested mappings as ``a.b``, lists as ``a.0``, ``a.1``."""
    row: dict[str, Any] = {}
    for key, value in figures.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            row.update(flatten_figures(value, name + "."))
        elif isinstance(value, (list, tuple)):
            row.update(flatten_figures({str(i): v for i, v in enumerate(value)}, name + "."))
        else:
            row[name] = value
    return row


if __name__ == "__main__" and sys.argv[1:] == ["--run-one"]:
    sys.exit(child_main())
