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
single-threaded worker process per core by default (``--workers N``, at most
the cores and the runs), listening on 127.0.0.1 only, its dashboard off
unless ``--dashboard ADDR``; or the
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

import asyncio
import itertools
import json
import logging
import signal
import sys
import time
import uuid
from contextlib import contextmanager
from contextvars import ContextVar
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Iterator, Mapping

from distributed import Client, LocalCluster, as_completed
from tqdm import tqdm

from quad_ros.cli.arguments import available_cores, check_local_workers
from quad_ros.core.params.getters import ParameterError
from quad_ros.run.folder import OutputFolderError
from quad_ros.sweep.consistency import Consistency, series_from_arrays
from quad_ros.sweep.runs import (finished, flatten_figures, read_run, run_one, write_atomically,
                                 write_run)
from quad_ros.sweep.spec import (IDENTITY, Job, SweepSpec, check_combinations, check_run_count,
                                 combinations)
from quad_ros.sweep.summary import summarise, write_outputs


#: Files of a sweep and of each of its runs.
SWEEP_FILE = "sweep.json"
RUNS_DIR = "runs"

#: Tasks in flight per thread of the cluster: enough to keep every worker busy
#: while results travel, few enough that the client holds little.
TASKS_PER_THREAD = 2


def check_sweep_folder(out: Path, spec: SweepSpec) -> None:
    """Refuse ``out`` if it holds another sweep or other files; reads only."""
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
    except (OSError, ValueError) as error:
        if isinstance(error, OutputFolderError):
            raise
        raise OutputFolderError(f"cannot read the sweep in {out}: "
                                f"{getattr(error, 'strerror', None) or error}") from None


def prepare_sweep_folder(out: Path, spec: SweepSpec) -> None:
    """Make ``out`` and write ``sweep.json``; refuse a folder of another sweep."""
    check_sweep_folder(out, spec)
    try:
        out.mkdir(parents=True, exist_ok=True)
        document = {**spec.identity(), "seeds": spec.seeds,
                    "settings": {s.key: s.values for s in spec.settings}}
        text = json.dumps(document, indent=2) + "\n"
        write_atomically(out / SWEEP_FILE, lambda file: file.write(text.encode()))
    except (OSError, ValueError) as error:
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


#: Where the local cluster's dashboard listens (``--dashboard``): ``None``, none at
#: all, so a sweep opens no port beyond 127.0.0.1 unless asked. A context value,
#: so that a command (``quad-ros report``) sets it for every cluster it makes.
DASHBOARD: ContextVar[str | None] = ContextVar("quad_ros_dashboard", default=None)


def dask_setup(worker: Any) -> None:
    """Run in each local worker process as it starts (Dask's preload of this module).

    Ctrl-C in a terminal reaches the whole process group, the workers too; the
    command stops its workers itself (:func:`_stop_workers`), so a worker
    ignores SIGINT rather than die of it with a traceback. A graph run the
    worker starts sets its own handlers (``quad_ros.signals.install``).
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)


#: Where the scheduler's HTTP server listens when there is no dashboard.
LOOPBACK_ANY_PORT = "127.0.0.1:0"


@contextmanager
def local_dashboard(address: str | None) -> Iterator[None]:
    """Within this block, local clusters serve their dashboard at ``address``."""
    token = DASHBOARD.set(address)
    try:
        yield
    finally:
        DASHBOARD.reset(token)


def dask_client(workers: int | None, scheduler: str | None, *, runs: int | None = None):
    """A Dask client and the cluster made for it: on the scheduler at ``scheduler``
    (no cluster made; ``workers``, if given, must not exceed its workers), else on
    a new local cluster of ``workers`` single-threaded processes (default: one per
    core), never more than ``runs``. The local cluster's scheduler, workers and
    nannies listen on 127.0.0.1; its dashboard only where :data:`DASHBOARD` says."""
    if scheduler:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as error:
            raise OSError(f"cannot reach the Dask scheduler at {scheduler}: "
                          f"{str(error).splitlines()[0] if str(error) else error!r}") from None
        count = len(client.nthreads())
        if workers is not None and workers > count:
            client.close()
            raise ParameterError(f"--workers {workers}: the scheduler at {scheduler} has "
                                 f"{count} workers")
        return client, None
    check_local_workers(workers)
    count = workers or available_cores()
    if runs is not None:
        count = max(1, min(count, runs))  # a worker with no run to do only costs its start
    dashboard = DASHBOARD.get()
    # The scheduler always starts its HTTP server (the dashboard's, and JSON pages
    # of the workers and their memory): with no --dashboard it serves no dashboard,
    # on a free port of 127.0.0.1 (Dask's default, 8787, may be another's).
    cluster = LocalCluster(n_workers=count, threads_per_worker=1, processes=True,
                           host="127.0.0.1", dashboard_address=dashboard or LOOPBACK_ANY_PORT,
                           scheduler_kwargs={"dashboard": dashboard is not None},
                           preload=[__name__],  # dask_setup below, in each worker
                           silence_logs=logging.ERROR)
    client = Client(cluster)
    if dashboard is not None:
        print(f"quad-ros: Dask dashboard at {client.dashboard_link}", file=sys.stderr)
    return client, cluster


def run_sweep(spec: SweepSpec, out: Path, *, client=None, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True,
              plots: bool = True) -> SweepOutcome:
    """Run every job of ``spec`` not finished in ``out`` and write the outputs.

    ``client``: a ``distributed.Client`` to use (else one is made from
    ``workers`` or ``scheduler``, and closed at the end).
    """
    # Everything is checked before the folder is written: the runs' count, their
    # parameters, the folder, and the cluster (its size against --workers).
    check_run_count(len(spec.seeds), spec.settings)
    combos = combinations(spec.settings)
    check_combinations(spec, combos)
    check_sweep_folder(out, spec)
    jobs = spec.jobs(combos)
    runs_dir = out / RUNS_DIR
    todo = [job for job in jobs if not finished(runs_dir / job.key)]
    skipped = len(jobs) - len(todo)
    own = client is None and bool(todo)
    cluster = None
    if own:
        client, cluster = dask_client(workers, scheduler, runs=len(todo))
    try:
        prepare_sweep_folder(out, spec)
    except BaseException:
        _close(client if own else None, cluster)
        raise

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
        try:
            cluster_size = workers_of(client)
            limit = workers if own and scheduler else None
            failed, busy_s = _execute(client, spec, todo, runs_dir, record, progress, cpu,
                                      limit)
        except KeyboardInterrupt:  # Ctrl-C, SIGTERM: no waiting for the runs under way
            if cluster is not None:
                _stop_workers(cluster)
            raise
        finally:
            _close(client if own else None, cluster)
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


def _close(client, cluster) -> None:
    """Close a client and its local cluster (either may be ``None``): the workers
    end, and with them any graph run they hold (its processes die with them)."""
    if client is not None:
        client.close()
    if cluster is not None:
        cluster.close()


#: On Ctrl-C, how long a local worker is given to end its run before it is killed
#: (its graph run ends with it: the run's processes die with their parent), s.
STOP_WORKER_S = 1.0


def _stop_workers(cluster) -> None:
    """Stop a local cluster's worker processes at once: a closing cluster would
    give a worker busy with a run 4 s before it kills it."""
    async def stop() -> None:
        await asyncio.gather(*(nanny.close(timeout=STOP_WORKER_S, reason="quad-ros-interrupted")
                               for nanny in cluster.workers.values() if hasattr(nanny, "close")),
                             return_exceptions=True)
    try:
        cluster.sync(stop)
    except Exception:  # noqa: BLE001 (the cluster's close that follows stops them anyway)
        pass


def _execute(client, spec: SweepSpec, todo: list[Job], runs_dir: Path, record,
             progress: bool, cpu: list[float], limit: int | None = None) -> tuple[int, float]:
    """Run ``todo`` on the cluster, a bounded window in flight (at most ``limit``
    runs, if given: ``--workers`` of a scheduler's cluster); each result is written
    and recorded as it arrives, its CPU time appended to ``cpu``. Returns the number
    of runs that failed and the wall time from the first submission to the last
    result, s."""
    def window() -> int:  # workers may join or leave a running cluster
        size = TASKS_PER_THREAD * max(1, sum(client.nthreads().values()))
        return min(size, limit) if limit else size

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

