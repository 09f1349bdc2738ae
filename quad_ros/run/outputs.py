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

"""A run's figures and outputs: ``metrics.json``, its plots, and the lines a run prints.

A graph run's figures come from its bag, read back in one pass
(:func:`read_flights`), a core run's from its :class:`SimulationResult`; both
go through :func:`run_figures`, so ``quad-ros run``, ``quad-ros run --core``,
``quad-ros metrics`` and every run of ``quad-ros sweep`` write the same
``metrics.json``.
"""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace
from typing import Any, Mapping

from quad_ros.core.metrics.faults import fault_figures, fault_spans
from quad_ros.core.params.files import node_parameters
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.run.metrics_file import METRICS_FILE, write_metrics
from quad_ros.run.recorded import RecordedRun, read_run


def run_figures(result, outcome=None, extra: dict[str, Any] | None = None,
                sections: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The figures of ``metrics.json``: the flight's (``result``, or none when nothing
    was flown), those of the scenario's fault windows (with ``sections``), how the run
    ended (a graph run's ``outcome``), then ``extra``."""
    flown = result is not None and len(result.time_s) > 0
    figures = result.metrics() if flown else {}
    if sections is not None and flown:  # the faults of the scenario, and the estimate through them
        # A run read from its bag keeps every tick of the fault windows apart.
        kept = getattr(result, "kept", None)
        figures.update(fault_figures(sections, SimpleNamespace(**kept) if kept else result))
    if outcome is not None:
        figures["sim_time_s"] = outcome.sim_time_s
        figures["wall_time_s"] = outcome.wall_time_s
        figures["real_time_factor"] = (outcome.sim_time_s / outcome.wall_time_s
                                       if outcome.wall_time_s > 0 else None)
        figures["interrupted"] = outcome.interrupted
        figures["ended"] = outcome.ended
        figures["rejected_commands"] = outcome.rejected_commands
        figures["node_counts"] = outcome.node_counts
    figures.update(extra or {})
    return figures


def read_flights(plan, folder: Path, *, wall_time_s: float = 0.0,
                 keep_s: list[tuple[float, float]] | None = None,
                 plot_ticks: int | None = None) -> dict[str, RecordedRun]:
    """Each vehicle's flight read back from the run's bag (``folder/bag``), in one pass
    and bounded memory; every tick of the spans ``keep_s`` is kept (by default the
    scenario's fault windows). A vehicle that flew nothing is left out, with a line."""
    vehicle = VehicleParams.from_params(node_parameters(plan.sections, "plant"))
    keep_s = fault_spans(plan.sections) if keep_s is None else keep_s
    options = {} if plot_ticks is None else {"plot_ticks": plot_ticks}
    flights = {}
    for namespace in plan.namespaces:
        try:
            flights[namespace] = read_run(folder / "bag", scenario=plan.scenario,
                                          seed=plan.seed, vehicle=vehicle, namespace=namespace,
                                          wall_time_s=wall_time_s, keep_s=keep_s, **options)
        except (ValueError, OSError) as error:  # nothing flown before the end
            print(f"quad-ros: no figures for {namespace}: {error}", file=sys.stderr)
    return flights


def graph_figures(plan, outcome, flights: Mapping[str, RecordedRun],
                  extra: dict[str, Any]) -> dict[str, Any]:
    """``metrics.json`` of a graph run: the first vehicle's figures, how the run ended,
    ``extra``, and with several vehicles each one's figures under ``vehicles``."""
    result = flights.get(plan.namespace)
    figures = run_figures(result, outcome, {
        "scenario": plan.scenario, "seed": plan.seed, **extra,
        "message_counts": result.extra["message_counts"] if result else outcome.message_counts},
        sections=plan.sections)
    if len(flights) > 1:
        figures["vehicles"] = {namespace: run_figures(flight, outcome, sections=plan.sections)
                               for namespace, flight in flights.items()}
    return figures


def core_figures(plan, result, profile: str) -> dict[str, Any]:
    """``metrics.json`` of a run of the core loop (``quad-ros run --core``, ``quad-ros
    sweep --core``)."""
    extra: dict[str, Any] = {"profile": profile, "mode": "core"}
    if "estimator_counts" in result.extra:
        # What the estimator node counts in a graph run: the same checks and gates.
        extra["node_counts"] = {f"{plan.namespace}/estimator": result.extra["estimator_counts"]}
    return run_figures(result, extra=extra, sections=plan.sections)


def write_outputs(out: Path, figures: dict[str, Any], result, plots: bool) -> None:
    """``metrics.json`` (always valid JSON: :mod:`quad_ros.run.metrics_file`), and the
    plots of a flight when ``plots``."""
    write_metrics(out / METRICS_FILE, figures)
    if plots:
        write_plots_of(out, result)


def write_plots_of(out: Path, result) -> None:
    """The plots of a flight (none for a flight of less than two ticks)."""
    if result is not None and len(result.time_s) > 1:
        from quad_ros.run.plots import write_plots  # noqa: PLC0415  (matplotlib is slow to import)
        write_plots(result, out / "plots")


def print_summary(figures: dict[str, Any], out: Path) -> None:
    """The lines a run prints at its end: that it is partial when it ended early, its
    speed, headline figures and faults."""
    if figures.get("ended"):
        print(f"partial run: ended at t = {figures['sim_time_s']:.2f} s: {figures['ended']}")
    rtf = figures.get("real_time_factor")
    print(f"{figures.get('scenario')} (seed {figures.get('seed')}): "
          f"{figures['sim_time_s']:.1f} s sim in "
          f"{figures['wall_time_s']:.2f} s wall, real-time factor "
          f"{'-' if rtf is None else f'{rtf:.1f}'}")
    for key in ("tracking_rmse_m", "within_0_15m_pct", "tracking_p95_m", "estimation_rmse_m",
                "estimation_nees_mean", "landing_error_m", "touchdown_speed_mps"):
        value = figures.get(key)
        print(f"  {key}: {'-' if value is None else f'{value:.3f}'}")
    for sensor, kinds in figures.get("faults", {}).items():
        for kind, f in kinds.items():
            line = f"  {sensor} {kind} [{f['window_s'][0]:g}, {f['window_s'][1]:g}) s"
            if f.get("max_error_m") is not None:
                recovery = f["recovery_s"]
                line += (f": max error {f['max_error_m']:.3f} m, 3-sigma band "
                         f"{'holds' if f['inside_3sigma'] else 'misses'} the truth "
                         f"(worst {f['max_sigma_ratio']:.2f} sigma), "
                         + ("not back under 0.2 m within 5 s" if recovery is None
                            else f"back under 0.2 m {recovery:.2f} s after"))
            print(line)
    print(f"wrote {out}")
