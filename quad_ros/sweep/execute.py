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

"""``quad-ros sweep``: one scenario over many seeds and parameter values, on Dask.

Each seed and each combination of the ``--set`` values is one run: the core
loop with ``--core``, else the node graph. The runs are Dask tasks on a
``distributed`` cluster: a :class:`distributed.LocalCluster` of one
single-threaded worker process per core by default (``--workers N``), or the
cluster of a running scheduler (``--scheduler tcp://host:8786``), whose
workers need quad_ros installed. Nothing else changes with the cluster: the
command submits a bounded window of tasks (twice the cluster's threads) and
tops it up as runs finish, so 10 000 seeds are never 10 000 results held at
once, and each result is written and folded into the statistics on arrival.

Isolation: a graph run is a child process of the worker, on a ROS domain of
its own (reserved with ``domain_coordinator``, claimed by the run as every
``quad-ros run`` claims its domain) and localhost discovery, so any number
run side by side on one host, and a worker thread never has to own rclpy or
signal handlers.

Outputs, in ``--out DIR``::

    sweep.json           what the sweep runs (scenario, profile, mode, duration)
    runs/<values>/seed-<n>/
        metrics.json     the run's figures (as ``quad-ros run`` writes them)
        consistency.npz  its NEES per block over time (and NIS per sensor)
        bag/, params.yaml    graph runs only
    runs.csv             one row per run: its seed, the --set values, every figure
    summary.json         per figure: mean, std, p5/p50/p95, worst (overall, per
                         --set value, per combination), and the ANEES against
                         its χ² bounds per combination
    consistency.npz      the ANEES (ANIS) over time with its bounds, per combination
    plots/               histograms, figures against each --set parameter, ANEES

Resumable: a run whose ``metrics.json`` and ``consistency.npz`` are in its
folder is not run again (its figures are read back), so a sweep stopped
half-way, or grown by more seeds or values, runs only what is missing. The
files of a run are written series first, metrics last, each whole or not at
all. A folder holding a sweep of another scenario, profile, mode or duration
is refused.
"""

from __future__ import annotations

import itertools
import json
import logging
import os
import sys
import time
import uuid
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping

from distributed import Client, LocalCluster, as_completed
from tqdm import tqdm

from quad_ros.run.folder import OutputFolderError
from quad_ros.sweep.consistency import Consistency, series_from_arrays
from quad_ros.sweep.runs import (finished, flatten_figures, read_run, run_one, write_atomically,
                                 write_run)
from quad_ros.sweep.spec import IDENTITY, Job, SweepSpec, check_combinations, combinations
from quad_ros.sweep.summary import summarise, write_outputs


#: Files of a sweep and of each of its runs.
SWEEP_FILE = "sweep.json"
RUNS_DIR = "runs"

#: Tasks in flight per thread of the cluster: enough to keep every worker busy
#: while results travel, few enough that the client holds little.
TASKS_PER_THREAD = 2


def prepare_sweep_folder(out: Path, spec: SweepSpec) -> None:
    """Make ``out`` and write ``sweep.json``; refuse a folder of another sweep."""
    identity = spec.identity()
    path = out / SWEEP_FILE
    try:
        if path.exists():
            earlier = json.loads(path.read_text())
            differ = [f"{k} {earlier.get(k)!r} (now {identity[k]!r})" for k in IDENTITY
                      if earlier.get(k) != identity[k]]
            if differ:
                raise OutputFolderError(f"{out} holds a sweep with another {', '.join(differ)}: "
                                        f"choose another --out")
        elif out.exists() and any(out.iterdir()):
            raise OutputFolderError(f"{out} is not empty and holds no sweep: choose another --out")
        out.mkdir(parents=True, exist_ok=True)
        document = {**identity, "seeds": spec.seeds,
                    "settings": {s.key: s.values for s in spec.settings}}
        text = json.dumps(document, indent=2) + "\n"
        write_atomically(path, lambda file: file.write(text.encode()))
    except (OSError, ValueError) as error:
        if isinstance(error, OutputFolderError):
            raise
        raise OutputFolderError(f"cannot write the sweep to {out}: "
                                f"{getattr(error, 'strerror', None) or error}") from None


@dataclass
class SweepOutcome:
    """What a sweep did."""

    rows: list[dict[str, Any]]
    summary: dict[str, Any]
    executed: int
    skipped: int
    failed: int
    wall_time_s: float


def dask_client(workers: int | None, scheduler: str | None):
    """A Dask client and the cluster made for it: on the scheduler at ``scheduler``
    (no cluster made), else on a new local cluster of ``workers`` single-threaded
    processes (default: one per core)."""
    if scheduler:
        try:
            return Client(scheduler, timeout="20s"), None
        except (OSError, TimeoutError) as error:
            raise OSError(f"cannot reach the Dask scheduler at {scheduler}: {error}") from None
    cluster = LocalCluster(n_workers=workers or os.cpu_count() or 1, threads_per_worker=1,
                           processes=True, dashboard_address=":0",  # any free port
                           silence_logs=logging.ERROR)
    return Client(cluster), cluster


def run_sweep(spec: SweepSpec, out: Path, *, client=None, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              plots: bool = True) -> SweepOutcome:
    """Run every job of ``spec`` not finished in ``out`` and write the outputs.

    ``client``: a ``distributed.Client`` to use (else one is made from
    ``workers`` or ``scheduler``, and closed at the end).
    """
    combos = combinations(spec.settings)
    check_combinations(spec, combos)
    prepare_sweep_folder(out, spec)
    jobs = spec.jobs(combos)
    runs_dir = out / RUNS_DIR
    todo = [job for job in jobs if not finished(runs_dir / job.key)]
    skipped = len(jobs) - len(todo)

    consistency = {combo.slug: Consistency(combo.period_s) for combo in combos}
    rows: dict[str, dict[str, Any]] = {}

    def record(job: Job, figures: Mapping[str, Any] | None, series: Mapping[str, Any] | None,
               error: str | None = None) -> None:
        row: dict[str, Any] = {"run": job.key, "seed": job.seed, **job.combination.labels}
        if figures is None:
            row.update(status="failed", error=error)
        else:
            row.update(status="ended" if figures.get("ended") else "ok", error=None)
            row.update(flatten_figures(figures))
            if row["status"] == "ok":
                consistency[job.combination.slug].add_run(series_from_arrays(series))
        rows[job.key] = row

    waiting = {job.key for job in todo}
    for job in jobs:
        if job.key not in waiting:
            record(job, *read_run(runs_dir / job.key))

    started = time.perf_counter()
    failed, busy_s, cluster_size, cpu = 0, 0.0, None, []
    if todo:
        own = client is None
        cluster = None
        if own:
            client, cluster = dask_client(workers, scheduler)
        try:
            cluster_size = workers_of(client)
            failed, busy_s = _execute(client, spec, todo, runs_dir, record, progress, cpu)
        finally:
            if own:
                client.close()
            if cluster is not None:
                cluster.close()
    wall = time.perf_counter() - started
    ordered = [rows[job.key] for job in jobs]
    summary = summarise(spec, combos, ordered, consistency)
    # The rate counts from the first task submitted to the last result: a local
    # cluster's start (seconds) is left out, so short sweeps measure the runs.
    summary.update(executed=len(todo), skipped=skipped, failed=failed, throughput={
        "runs": len(todo), "wall_time_s": wall, "running_s": busy_s,
        "cluster": cluster_size,
        "runs_per_min": 60.0 * len(todo) / busy_s if todo and busy_s > 0 else None,
        # CPU per run, and the cores the runs had on average: runs/min is about
        # 60 x cores / cpu_s_per_run, whatever limits the cores.
        "cpu_s_per_run": sum(cpu) / len(cpu) if cpu else None,
        "cores_used": sum(cpu) / busy_s if cpu and busy_s > 0 else None})
    write_outputs(out, spec, combos, ordered, summary, consistency, plots)
    return SweepOutcome(ordered, summary, len(todo), skipped, failed, wall)


def _execute(client, spec: SweepSpec, todo: list[Job], runs_dir: Path, record,
             progress: bool, cpu: list[float]) -> tuple[int, float]:
    """Run ``todo`` on the cluster, a bounded window in flight; each result is written
    and recorded as it arrives, its CPU time appended to ``cpu``. Returns the number
    of runs that failed and the wall time from the first submission to the last
    result, s."""
    def window() -> int:  # workers may join or leave a running cluster
        return TASKS_PER_THREAD * max(1, sum(client.nthreads().values()))

    token = uuid.uuid4().hex[:8]
    pending = iter(todo)
    in_flight: dict[str, Job] = {}
    finished_runs = as_completed()

    def submit(job: Job) -> None:
        payload = {"scenario": spec.scenario, "profile": spec.profile, "seed": job.seed,
                   "overrides": job.combination.overrides, "core": spec.core,
                   "duration_s": spec.duration_s, "folder": str((runs_dir / job.key).resolve())}
        future = client.submit(run_one, payload, key=f"quad-ros-{token}-{job.key}", pure=False)
        in_flight[future.key] = job
        finished_runs.add(future)

    started = time.perf_counter()
    for job in itertools.islice(pending, window()):
        submit(job)
    failed = 0
    bar = tqdm(total=len(todo), unit="run", desc=f"sweep {spec.scenario}",
               disable=not progress, file=sys.stderr, smoothing=0.05, dynamic_ncols=True)
    try:
        for future in finished_runs:
            job = in_flight.pop(future.key)
            try:
                result = future.result()
            except Exception as error:  # noqa: BLE001  (any run's failure is one row)
                failed += 1
                message = str(error).splitlines()[0] if str(error) else type(error).__name__
                record(job, None, None, f"{type(error).__name__}: {message}")
            else:
                write_run(runs_dir / job.key, result["figures"], result["series"])
                record(job, result["figures"], result["series"])
                cpu.append(result["cpu_s"])
            future.release()
            for following in itertools.islice(pending, max(0, window() - len(in_flight))):
                submit(following)
            bar.update(1)
            if failed:
                bar.set_postfix(failed=failed)
    finally:
        bar.close()
        for future_key in list(in_flight):
            client.cancel([future_key])
    return failed, time.perf_counter() - started


def workers_of(client) -> dict[str, int]:
    """The cluster's workers and threads: ``{"workers": n, "threads": m}``."""
    threads = client.nthreads()
    return {"workers": len(threads), "threads": int(sum(threads.values()))}

