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

import argparse
import hashlib
import itertools
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

#: Files of a sweep and of each of its runs.
SWEEP_FILE = "sweep.json"
RUNS_DIR = "runs"
METRICS_FILE = "metrics.json"
SERIES_FILE = "consistency.npz"
ROWS_FILE = "runs.csv"
SUMMARY_FILE = "summary.json"
PLOTS_DIR = "plots"

#: What a sweep folder is tied to: a rerun must agree on each.
IDENTITY = ("scenario", "profile", "mode", "duration_s")

#: Tasks in flight per thread of the cluster: enough to keep every worker busy
#: while results travel, few enough that the client holds little.
TASKS_PER_THREAD = 2

#: Parameters a sweep sets itself.
RESERVED = {"run_seed": "the seeds come from --seeds",
            "scenario.duration_s": "the duration comes from --duration",
            "scenario.name": "the scenario is the command's argument"}

#: Numbers of a row that say which run it is, not how it went: no statistics of them.
NOT_FIGURES = ("seed", "ros_domain_id")

#: Longest readable folder name for a combination of values.
MAX_SLUG = 96


# --- the grid --------------------------------------------------------------------------


def parse_seeds(text: str) -> list[int]:
    """``0-99``, ``3``, ``0,5,7`` or ``0-9,20-29`` as a sorted list of distinct seeds."""
    from quad_ros.core.params.getters import ParameterError  # noqa: PLC0415

    seeds: set[int] = set()
    for part in text.split(","):
        match = re.fullmatch(r"\s*(\d+)\s*(?:-\s*(\d+)\s*)?", part)
        if not match:
            raise ParameterError(f"--seeds {text}: expected seeds such as 0-99 or 0,5,7")
        first = int(match.group(1))
        last = int(match.group(2)) if match.group(2) is not None else first
        if last < first:
            raise ParameterError(f"--seeds {text}: {part.strip()} runs backwards")
        seeds.update(range(first, last + 1))
    return sorted(seeds)


def split_values(text: str) -> list[str]:
    """Split ``V1,V2,…`` at the commas outside brackets and quotes, so a list
    value stays whole: ``[1, 2],[3, 4]`` is two values."""
    values, depth, quote, start = [], 0, "", 0
    for i, char in enumerate(text):
        if quote:
            quote = "" if char == quote else quote
        elif char in "'\"":
            quote = char
        elif char in "[{":
            depth += 1
        elif char in "]}":
            depth -= 1
        elif char == "," and depth == 0:
            values.append(text[start:i])
            start = i + 1
    values.append(text[start:])
    return [value.strip() for value in values]


@dataclass
class Setting:
    """One ``--set KEY=V1,V2``: the parameter ``name`` of ``section`` and its values."""

    key: str
    section: str
    name: str
    values: list[Any]

    def label(self, value: Any) -> str:
        """A value as it is written in ``runs.csv``, ``summary.json`` and folder names."""
        return json.dumps(value, separators=(",", ":"))


def _known_sections() -> dict[str, dict[str, Any]]:
    from quad_ros.core.params.files import config_path, load_parameter_file  # noqa: PLC0415

    return load_parameter_file(config_path("default"))


def _as_declared(value: Any, default: Any) -> Any:
    """An integer given for a floating-point parameter as a float, as the parameter
    is declared (ROS would refuse ``5`` for a double)."""
    if isinstance(default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if isinstance(default, list) and isinstance(value, list) and any(
            isinstance(d, float) for d in default):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    return value


def parse_setting(text: str, known: Mapping[str, Mapping[str, Any]] | None = None) -> Setting:
    """``KEY=V1,V2,…`` as a :class:`Setting`.

    ``KEY`` is ``node.param`` for a node's parameter (``estimator.use_specific_force``,
    ``plant.wind.enabled``) or a parameter of the shared ``/**`` section
    (``vehicle.mass_kg``, ``gps_rate_hz``). Values are read as a ROS parameter
    file reads them (``true``, ``0.5``, ``[1.0, 2.0]``). An unknown key is one
    line naming the closest known one.
    """
    from quad_ros.core.params.getters import ParameterError  # noqa: PLC0415
    from quad_ros.core.params.files import ParameterLoader  # noqa: PLC0415
    from quad_ros.core.params.known_keys import check_known_keys  # noqa: PLC0415

    import yaml  # noqa: PLC0415

    known = known if known is not None else _known_sections()
    key, sep, rest = text.partition("=")
    key = key.strip()
    if not sep or not key or not rest.strip():
        raise ParameterError(f"--set {text}: expected KEY=V1,V2,... (e.g. "
                             f"estimator.use_specific_force=true,false)")
    nodes = {section.rsplit("/", 1)[-1] for section in known if section != "/**"}
    head, _, tail = key.partition(".")
    section, name = (f"/**/{head}", tail) if head in nodes and tail else ("/**", key)
    if name in RESERVED:
        raise ParameterError(f"--set {key}: {RESERVED[name]}")
    values = []
    for raw in split_values(rest):
        try:
            value = yaml.load(raw, Loader=ParameterLoader)  # noqa: S506 (a safe loader)
        except yaml.YAMLError:
            raise ParameterError(f"--set {key}: cannot read the value {raw!r}") from None
        if value is None:
            raise ParameterError(f"--set {key}: an empty value in {rest!r}")
        values.append(value)
    try:
        check_known_keys({section: {name: values[0]}}, known, source="--set")
    except ParameterError as error:
        raise ParameterError(f"--set {key}: {error}") from None
    default = known.get(section, {}).get(name, known.get("/**", {}).get(name))
    values = [_as_declared(value, default) for value in values]
    labels = [json.dumps(value, sort_keys=True) for value in values]
    if len(set(labels)) != len(labels):
        raise ParameterError(f"--set {key}: a value is given twice in {rest!r}")
    return Setting(key, section, name, values)


def combination_slug(values: Mapping[str, str]) -> str:
    """The folder name of a combination of ``--set`` values (labels by key): readable,
    with a hash of the exact text where characters were dropped or it was too long."""
    if not values:
        return "base"
    text = "_".join(f"{key}={label}" for key, label in values.items())
    slug = re.sub(r"[^A-Za-z0-9._=,+-]", "", text)
    if slug != text or len(slug) > MAX_SLUG:
        digest = hashlib.sha1(text.encode()).hexdigest()[:10]
        slug = f"{slug[:MAX_SLUG - 11]}-{digest}"
    return slug


@dataclass
class Combination:
    """One combination of the ``--set`` values: the run's parameter overrides."""

    labels: dict[str, str]
    overrides: dict[str, dict[str, Any]]
    slug: str
    #: The control period of the runs (the time step of the ANEES), s.
    period_s: float = 0.0


def combinations(settings: list[Setting]) -> list[Combination]:
    """Every combination of the settings' values, the first setting varying slowest."""
    result = []
    for chosen in itertools.product(*(s.values for s in settings)):
        labels, overrides = {}, {}
        for setting, value in zip(settings, chosen):
            labels[setting.key] = setting.label(value)
            overrides.setdefault(setting.section, {})[setting.name] = value
        result.append(Combination(labels, overrides, combination_slug(labels)))
    return result


@dataclass
class Job:
    """One run of the sweep."""

    seed: int
    combination: Combination

    @property
    def key(self) -> str:
        """The run's folder, relative to ``DIR/runs``."""
        return f"{self.combination.slug}/seed-{self.seed}"


@dataclass
class SweepSpec:
    """What ``quad-ros sweep`` runs."""

    scenario: str
    seeds: list[int]
    settings: list[Setting] = field(default_factory=list)
    profile: str = "default"
    core: bool = False
    duration_s: float | None = None

    @property
    def mode(self) -> str:
        return "core" if self.core else "graph"

    def identity(self) -> dict[str, Any]:
        """What a sweep folder is tied to (see :data:`IDENTITY`)."""
        return {"scenario": self.scenario, "profile": self.profile, "mode": self.mode,
                "duration_s": self.duration_s}

    def jobs(self, combos: list[Combination]) -> list[Job]:
        """Seed by seed, every combination: a sweep stopped early covers them all alike."""
        return [Job(seed, combo) for seed in self.seeds for combo in combos]


def check_combinations(spec: SweepSpec, combos: list[Combination]) -> None:
    """Build every combination's run as the core loop starts it (one tick), so a bad
    value is refused in one line before anything runs; sets each control period."""
    from quad_ros.core.params.getters import ParameterError  # noqa: PLC0415
    from quad_ros.core.closed_loop import simulate  # noqa: PLC0415
    from quad_ros.graph import plan_run  # noqa: PLC0415

    for combo in combos:
        try:
            plan = plan_run(spec.scenario, seed=spec.seeds[0], profile=spec.profile,
                            duration_s=spec.duration_s, overrides=combo.overrides)
            simulate(plan.sections, seed=plan.seed, duration_s=0.0)
        except (ParameterError, ValueError) as error:
            where = ", ".join(f"{k}={v}" for k, v in combo.labels.items())
            raise ParameterError(f"--set {where}: {error}" if where else str(error)) from None
        combo.period_s = plan.control_period_s


# --- one run (on a worker) -------------------------------------------------------------


class RunFailed(RuntimeError):
    """A run of the sweep did not complete; the message is one line."""


def run_one(job: Mapping[str, Any]) -> dict[str, Any]:
    """Run one seed of one combination; the Dask task. Pure in its arguments:

    ``job``: ``scenario``, ``profile``, ``seed``, ``overrides`` (``{section: {key:
    value}}``), ``core`` (bool), ``duration_s`` (or ``None``) and ``folder`` (the
    run's folder as the worker sees it: graph runs write their bag there).

    Returns ``{"figures": metrics.json's content, "series": the NEES (and NIS)
    series as :func:`~quad_ros.analysis.consistency.series_to_arrays` arrays,
    "cpu_s": the CPU time the run took}``.
    """
    import resource  # noqa: PLC0415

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
    from quad_ros.analysis.consistency import series_to_arrays  # noqa: PLC0415
    from quad_ros.cli import core_figures  # noqa: PLC0415
    from quad_ros.core.closed_loop import simulate  # noqa: PLC0415
    from quad_ros.graph import plan_run  # noqa: PLC0415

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
    from quad_ros.analysis.consistency import Series, nees_of_run  # noqa: PLC0415

    series = nees_of_run(result.time_s, result.state, result.estimate, result.covariance)
    for channel, (dof, time_s, values) in sorted(result.extra.get("nis", {}).items()):
        series[f"nis.{channel}"] = Series(int(dof), time_s, values)
    return series


def _run_graph(job: Mapping[str, Any]) -> dict[str, Any]:
    """The graph in a child process on a ROS domain of its own; its figures are read
    back from the run's folder."""
    import numpy as np  # noqa: PLC0415
    from domain_coordinator import domain_id  # noqa: PLC0415

    from quad_ros.graph import _die_with  # noqa: PLC0415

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
                [sys.executable, "-m", "quad_ros.sweep", "--run-one"],
                input=json.dumps(dict(job)), env=env, capture_output=True, text=True,
                preexec_fn=_die_with(os.getpid()), check=False)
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


def _child_main() -> int:
    """``python -m quad_ros.sweep --run-one``: one graph run of the job on stdin, in
    this process's ROS domain; writes the run's figures and series to its folder."""
    from quad_ros import stop  # noqa: PLC0415

    stop.install()
    job = json.loads(sys.stdin.read())
    from types import SimpleNamespace  # noqa: PLC0415

    from quad_ros.analysis.consistency import nees_of_run, series_to_arrays  # noqa: PLC0415
    from quad_ros.cli import _metrics  # noqa: PLC0415
    from quad_ros.core.vehicle.params import VehicleParams  # noqa: PLC0415
    from quad_ros.core.params.files import node_parameters  # noqa: PLC0415
    from quad_ros.graph import plan_run, run  # noqa: PLC0415
    from quad_ros.run_metrics import read_run  # noqa: PLC0415

    plan = plan_run(job["scenario"], seed=job["seed"], profile=job["profile"],
                    duration_s=job["duration_s"], overrides=job["overrides"])
    folder = Path(job["folder"])
    outcome = run(plan, folder, progress=False)
    vehicle = VehicleParams.from_params(node_parameters(plan.sections, "plant"))
    # One pass of the bag, as quad-ros run reads it, keeping every tick for the NEES.
    recorded = read_run(folder / "bag", scenario=plan.scenario, seed=plan.seed,
                        vehicle=vehicle, namespace=plan.namespace,
                        wall_time_s=outcome.wall_time_s,
                        keep_s=[(0.0, plan.duration_s + 1.0)])
    figures = _metrics(recorded, outcome, {
        "scenario": plan.scenario, "seed": plan.seed, "profile": job["profile"],
        "mode": "in_process (bus)", "lockstep": True, "without": [],
        "message_counts": recorded.extra["message_counts"],
        "ros_domain_id": int(os.environ.get("ROS_DOMAIN_ID", "0"))}, sections=plan.sections)
    every = SimpleNamespace(**recorded.kept)
    series = nees_of_run(every.time_s, every.state, every.estimate, every.covariance)
    write_run(folder, figures, series_to_arrays(series))
    return 0


# --- the run folders -------------------------------------------------------------------


def _write_atomically(path: Path, write) -> None:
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
    import numpy as np  # noqa: PLC0415

    folder.mkdir(parents=True, exist_ok=True)
    _write_atomically(folder / SERIES_FILE, lambda file: np.savez_compressed(file, **series))
    text = json.dumps(figures, indent=2) + "\n"
    _write_atomically(folder / METRICS_FILE, lambda file: file.write(text.encode()))


def finished(folder: Path) -> bool:
    """The run in ``folder`` completed: both files are there and it was not ended early."""
    try:
        figures = json.loads((folder / METRICS_FILE).read_text())
    except (OSError, ValueError):
        return False
    return (folder / SERIES_FILE).is_file() and not figures.get("ended")


def read_run(folder: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """The figures and series arrays of a finished run."""
    import numpy as np  # noqa: PLC0415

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


def prepare_sweep_folder(out: Path, spec: SweepSpec) -> None:
    """Make ``out`` and write ``sweep.json``; refuse a folder of another sweep."""
    from quad_ros.run_folder import OutputFolderError  # noqa: PLC0415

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
        _write_atomically(path, lambda file: file.write(text.encode()))
    except (OSError, ValueError) as error:
        if isinstance(error, OutputFolderError):
            raise
        raise OutputFolderError(f"cannot write the sweep to {out}: "
                                f"{getattr(error, 'strerror', None) or error}") from None


# --- the sweep (on the client) ---------------------------------------------------------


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
    import logging  # noqa: PLC0415

    from distributed import Client, LocalCluster  # noqa: PLC0415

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
    from quad_ros.analysis.consistency import Consistency, series_from_arrays  # noqa: PLC0415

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
    from distributed import as_completed  # noqa: PLC0415
    from tqdm import tqdm  # noqa: PLC0415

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


# --- outputs ---------------------------------------------------------------------------


def summarise(spec: SweepSpec, combos: list[Combination], rows: list[dict[str, Any]],
              consistency: Mapping[str, Any]) -> dict[str, Any]:
    """``summary.json``: statistics of every figure over the runs that completed,
    overall, per value of each ``--set`` parameter and per combination, with the
    ANEES of each combination against its χ² bounds."""
    from quad_ros.analysis.statistics import describe_rows, numeric_columns  # noqa: PLC0415

    ok = [row for row in rows if row["status"] == "ok"]
    columns = numeric_columns(ok, exclude=[*NOT_FIGURES, *(s.key for s in spec.settings)])
    by_parameter = {}
    for setting in spec.settings:
        by_parameter[setting.key] = {
            setting.label(value): describe_rows(
                [row for row in ok if row[setting.key] == setting.label(value)], columns)
            for value in setting.values}
    by_combination = []
    for combo in combos:
        mine = [row for row in ok if all(row[k] == v for k, v in combo.labels.items())]
        by_combination.append({"values": combo.labels, "folder": combo.slug, "runs": len(mine),
                               "metrics": describe_rows(mine, columns),
                               "consistency": consistency[combo.slug].summary()})
    return {
        **spec.identity(),
        "seeds": {"count": len(spec.seeds), "first": spec.seeds[0], "last": spec.seeds[-1]},
        "settings": {s.key: [s.label(v) for v in s.values] for s in spec.settings},
        "runs": len(rows),
        "ok": len(ok),
        "ended": sum(row["status"] == "ended" for row in rows),
        "metrics": describe_rows(ok, columns),
        "by_parameter": by_parameter,
        "combinations": by_combination,
    }


def _cell(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value)
    return str(value)


def write_rows(path: Path, rows: list[dict[str, Any]], first: list[str]) -> None:
    """``runs.csv``: one row per run, ``first`` columns first, then every figure in the
    order first seen; an empty cell where a run has no value."""
    import csv  # noqa: PLC0415
    import io  # noqa: PLC0415

    columns = list(first)
    for row in rows:
        columns.extend(name for name in row if name not in columns)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(columns)
    for row in rows:
        writer.writerow([_cell(row.get(name)) for name in columns])
    _write_atomically(path, lambda file: file.write(buffer.getvalue().encode()))


def write_outputs(out: Path, spec: SweepSpec, combos: list[Combination],
                  rows: list[dict[str, Any]], summary: dict[str, Any],
                  consistency: Mapping[str, Any], plots: bool) -> None:
    """``runs.csv``, ``summary.json``, ``consistency.npz`` and ``plots/``."""
    import numpy as np  # noqa: PLC0415

    write_rows(out / ROWS_FILE, rows, ["run", "seed", *(s.key for s in spec.settings),
                                       "status", "error"])
    text = json.dumps(summary, indent=2, allow_nan=False, default=_no_nan) + "\n"
    _write_atomically(out / SUMMARY_FILE, lambda file: file.write(text.encode()))
    arrays = {}
    for combo in combos:
        arrays.update(consistency[combo.slug].arrays(prefix=f"{combo.slug}/"))
    _write_atomically(out / SERIES_FILE, lambda file: np.savez(file, **arrays))
    if plots:
        from quad_ros.analysis.figures import write_sweep_plots  # noqa: PLC0415

        write_sweep_plots(out / PLOTS_DIR, spec.settings, combos, rows, consistency)


def _no_nan(value: Any) -> Any:
    raise TypeError(f"not JSON: {value!r}")


def _print_summary(outcome: SweepOutcome, out: Path) -> None:
    summary = outcome.summary
    throughput = summary["throughput"]
    rate = ""
    if throughput["runs_per_min"]:
        rate = f", {throughput['runs_per_min']:.1f} runs/min"
    if throughput["cpu_s_per_run"] is not None:
        rate += (f" ({throughput['cpu_s_per_run']:.1f} CPU s a run, "
                 f"{throughput['cores_used']:.2f} cores busy)")
    print(f"{summary['scenario']} ({summary['mode']}): {summary['runs']} runs, "
          f"{outcome.executed} run now, {outcome.skipped} finished before, "
          f"{outcome.failed} failed, {summary['ended']} ended early; "
          f"{outcome.wall_time_s:.1f} s{rate}")
    for combo in summary["combinations"]:
        name = ", ".join(f"{k}={v}" for k, v in combo["values"].items()) or "all runs"
        print(f"  {name} ({combo['runs']} runs):")
        for key in ("tracking_rmse_m", "tracking_p95_m", "estimation_rmse_m",
                    "estimation_nees_mean", "landing_error_m"):
            stats = combo["metrics"].get(key)
            if stats and stats.get("count"):
                print(f"    {key}: mean {stats['mean']:.3f}, std {stats['std']:.3f}, "
                      f"p95 {stats['p95']:.3f}, worst {stats['worst']:.3f}")
        for name_, block in combo["consistency"].items():
            if block["steps"]:
                low, high = block["band"]
                print(f"    A{name_.split('.')[0].upper()} {name_.split('.', 1)[1]} "
                      f"({block['dof']} dof): {block['inside_pct']:.1f} % of steps inside "
                      f"[{low:.2f}, {high:.2f}], {block['below_pct']:.1f} % below, "
                      f"{block['above_pct']:.1f} % above")
    print(f"wrote {out}")


def add_sweep_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Options of ``quad-ros sweep``."""
    parser.description = "Run a scenario over many seeds and parameter values on Dask."
    parser.add_argument("scenario", help="a scenario of config/scenarios/ (mission_noisy, ...)")
    parser.add_argument("--seeds", default="0-9", help="seeds: 0-99, 0,5,7 or 0-9,20-29 "
                                                        "(default 0-9)")
    parser.add_argument("--set", action="append", default=[], dest="settings",
                        metavar="KEY=V1,V2",
                        help="run every value of a parameter: node.param (estimator.filter"
                             "=kf,ekf) or a shared one (vehicle.mass_kg=0.3,0.35); "
                             "may be repeated: every combination runs")
    parser.add_argument("--workers", type=int, default=None,
                        help="worker processes of the local cluster (default: one per core)")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="a running Dask scheduler (tcp://host:8786) instead of a local "
                             "cluster; its workers need quad_ros installed (graph runs leave "
                             "their bags under the same DIR path on the worker's host)")
    parser.add_argument("--core", action="store_true",
                        help="run the no-ROS closed loop of the core instead of the graph")
    parser.add_argument("--profile", default="default", help="parameter profile: default or seed")
    parser.add_argument("--duration", type=float, default=None, help="sim seconds per run")
    parser.add_argument("--out", required=True, help="output folder (a rerun resumes it)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    return parser


def cli_sweep(args: argparse.Namespace) -> int:
    """``quad-ros sweep``: exit 0 when every run completed, 1 when some failed."""
    from quad_ros.core.params.getters import ParameterError  # noqa: PLC0415

    if args.workers is not None and args.workers < 1:
        raise ParameterError(f"--workers must be at least 1, got {args.workers}")
    if args.duration is not None and not (math.isfinite(args.duration) and args.duration > 0):
        raise ParameterError(f"--duration must be > 0, got {args.duration}")
    known = _known_sections()
    settings = [parse_setting(text, known) for text in args.settings]
    keys = [s.key for s in settings]
    if len(set(keys)) != len(keys):
        raise ParameterError(f"--set: a parameter is given twice ({', '.join(keys)})")
    spec = SweepSpec(args.scenario, parse_seeds(args.seeds), settings, profile=args.profile,
                     core=args.core, duration_s=args.duration)
    out = Path(args.out)
    outcome = run_sweep(spec, out, workers=args.workers, scheduler=args.scheduler,
                        progress=not args.quiet, plots=not args.no_plots)
    _print_summary(outcome, out)
    return 1 if outcome.failed or outcome.summary["ended"] else 0


if __name__ == "__main__" and sys.argv[1:] == ["--run-one"]:
    sys.exit(_child_main())
