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

"""``quad-ros report``: the four studies of the source (Q1–Q4), reproduced through the graph.

:func:`write_report` flies every run a study needs through the node graph, in
this process (:func:`quad_ros.graph.run`), reads each back from its bag
(:func:`quad_ros.run_metrics.result_from_bag`) and writes ``report.md`` with
its PNG figures in ``figures/``: plain Markdown, relative image links, readable
on GitHub. Figures that :mod:`quad_ros.plots` draws are reused; the few drawn
here are the ones it has no counterpart for (analytic overlays, linear against
nonlinear, eigenvalues, NEES, the source's formulas against the corrected ones).
A handful of numbers are computed offline with the core, and the report says so:
the source's operating point γ = 0, the controller designs and the filter costs.

``quick=True`` shortens every run to a few seconds and skips the ``seed``-profile
table, but still writes every section and figure (for tests).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import statistics
import subprocess
import sys
import tempfile
import time
import timeit
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Iterable, Sequence

import numpy as np

from . import plots
from .core.metrics import TRACKING_BAND_M
from .core.params import ParameterError, VehicleParams, node_parameters, scenario_names

#: Name of the Markdown file, and of the folder of its figures, inside the output folder.
REPORT_FILE = "report.md"
FIGURE_FOLDER = "figures"
#: Sim seconds of every run in quick mode (free fall keeps its own 3 s).
QUICK_DURATION_S = 4.0
#: The large error on γ1 of Q2 (the small one, 0.01, is the scenario's own).
LARGE_ERROR = 0.5
#: The source's control period (its ``c2d(sysa, 0.1, 'zoh')``), s.
SEED_CONTROL_PERIOD_S = 0.1
#: Pose and twist index sets of the 12-state vector, as an Odometry carries them.
POSE_INDEX = np.array([0, 1, 2, 6, 7, 8])
TWIST_INDEX = np.array([3, 4, 5, 9, 10, 11])

#: Columns of the metrics tables: (metrics.json key, heading, format).
METRIC_COLUMNS = (
    ("tracking_rmse_m", "tracking RMSE [m]", "{:.3f}"),
    ("tracking_p95_m", "p95 [m]", "{:.3f}"),
    ("within_0_15m_pct", f"within {TRACKING_BAND_M:g} m [%]", "{:.1f}"),
    ("estimation_rmse_m", "estimation RMSE [m]", "{:.3f}"),
    ("estimation_nees_mean", "NEES mean", "{:.2f}"),
    ("landing_error_m", "landing error [m]", "{:.3f}"),
    ("touchdown_speed_mps", "touchdown speed [m/s]", "{:.3f}"),
    ("input_saturation_pct", "saturation [%]", "{:.1f}"),
    ("real_time_factor", "real-time factor", "{:.1f}"),
)


# --- runs through the graph -------------------------------------------------------------


@dataclass
class Flight:
    """One run of the graph, read back from its bag.

    Attributes
    ----------
    label : str
        Row name (the scenario, or the scenario and what was changed).
    profile : str
        ``default`` or ``seed``.
    plan : RunPlan
    result : SimulationResult
        Time series rebuilt from the bag.
    metrics : dict
        The figures of ``metrics.json`` for this run.
    twin : (N, 12) array or None
        The linear twin's state at the same ticks (``linear_vs_nonlinear`` only).
    """

    label: str
    profile: str
    plan: Any
    result: Any
    metrics: dict[str, Any]
    twin: np.ndarray | None = None

    @property
    def vehicle(self) -> VehicleParams:
        return self.result.vehicle


def _stamps_ns(time_s: np.ndarray) -> np.ndarray:
    return np.rint(np.asarray(time_s) * 1e9).astype(np.int64)


def _odometry_states(bag: Path, topic: str) -> dict[int, np.ndarray]:
    """Stamp (ns) -> 12-state vector of every Odometry recorded on ``topic``."""
    from .bag import read_bag  # noqa: PLC0415
    from .run_metrics import state_of  # noqa: PLC0415

    states = {}
    for record in read_bag(bag):
        if record.topic == topic:
            stamp = record.message.header.stamp
            states[int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)] = state_of(record.message)
    return states


class Runner:
    """Flies scenarios through the graph, in this process, into a scratch folder."""

    def __init__(self, work: Path, seed: int, quick: bool,
                 log: Callable[[str], None] | None = None) -> None:
        self.work, self.seed, self.quick = work, seed, quick
        self.log = log or (lambda line: None)
        self.count = 0

    def fly(self, scenario: str, *, label: str | None = None, profile: str = "default",
            change: Callable[[dict[str, dict[str, Any]]], None] | None = None) -> Flight:
        """Run ``scenario`` (its sections changed by ``change``) and read it back."""
        from .graph import plan_run, run  # noqa: PLC0415
        from .run_metrics import result_from_bag  # noqa: PLC0415

        label = label or scenario
        plan = plan_run(scenario, seed=self.seed, profile=profile)
        if self.quick:
            plan = plan_run(scenario, seed=self.seed, profile=profile,
                            duration_s=min(plan.duration_s, QUICK_DURATION_S))
        if change is not None:
            change(plan.sections)
        self.count += 1
        out = self.work / f"{self.count:02d}-{profile}-{scenario}"
        self.log(f"{label} ({profile} profile, {plan.duration_s:g} s sim)")
        outcome = run(plan, out, progress=False)
        if outcome.interrupted:
            raise KeyboardInterrupt
        vehicle = VehicleParams.from_params(node_parameters(plan.sections, "plant"))
        result = result_from_bag(out / "bag", scenario=label, seed=plan.seed, vehicle=vehicle,
                                 namespace=plan.namespace, wall_time_s=outcome.wall_time_s)
        figures = result.metrics()
        figures.update(sim_time_s=outcome.sim_time_s, wall_time_s=outcome.wall_time_s,
                       real_time_factor=(outcome.sim_time_s / outcome.wall_time_s
                                         if outcome.wall_time_s > 0 else None),
                       profile=profile, message_counts=result.extra["message_counts"])
        twin = None
        if plan.linear_twin:
            states = _odometry_states(out / "bag", f"{plan.namespace}/linear/ground_truth/odom")
            twin = np.array([states[s] for s in _stamps_ns(result.time_s)])
        return Flight(label=label, profile=profile, plan=plan, result=result, metrics=figures,
                      twin=twin)


def _set(section: str, key: str, value: Any) -> Callable[[dict], None]:
    def change(sections: dict[str, dict[str, Any]]) -> None:
        sections.setdefault(section, {})[key] = value
    return change


# --- numbers ----------------------------------------------------------------------------


def free_fall_analytic(t_s: np.ndarray, z0_m: float, vehicle: VehicleParams) -> np.ndarray:
    """z(t) of a fall from rest with linear drag.

    ``z(t) = z0 − (mg/k_d)t + (m²g/k_d²)(1 − e^(−k_d t/m))``, the solution of
    ``z̈ = −g − (k_d/m)ż`` with ``z(0) = z0``, ``ż(0) = 0``; shape of ``t_s``.
    """
    m, g, kd = vehicle.mass_kg, vehicle.gravity_mps2, vehicle.linear_drag_nspm
    t = np.asarray(t_s, dtype=float)
    return z0_m - (m * g / kd) * t + (m * m * g / (kd * kd)) * (1.0 - np.exp(-kd * t / m))


def yaw_acceleration(gamma: Sequence[float], vehicle: VehicleParams) -> float:
    """ψ̈ = b(γ1 − γ2 + γ3 − γ4)/I_zz of a level vehicle at rest, rad/s²."""
    g1, g2, g3, g4 = gamma
    return vehicle.yaw_torque_coefficient * (g1 - g2 + g3 - g4) / vehicle.inertia_kgm2[2]


def nees_series(state: np.ndarray, estimate: np.ndarray, covariance: np.ndarray,
                index: np.ndarray) -> np.ndarray:
    """Per-sample ``eᵀP⁻¹e`` over the states ``index`` (yaw error wrapped), shape (N,)."""
    error = np.asarray(estimate) - np.asarray(state)
    error[:, 6:9] = (error[:, 6:9] + np.pi) % (2 * np.pi) - np.pi
    e = error[:, index]
    P = np.asarray(covariance)[:, index][:, :, index]
    return np.einsum("ni,ni->n", e, np.linalg.solve(P, e[:, :, None])[:, :, 0])


def chi2_band(dof: int, probability: float = 0.95) -> tuple[float, float]:
    """Two-sided per-sample χ² interval holding ``probability`` of a consistent filter's NEES."""
    from scipy.stats import chi2  # noqa: PLC0415

    tail = (1.0 - probability) / 2.0
    return float(chi2.ppf(tail, dof)), float(chi2.ppf(1.0 - tail, dof))


def seed_operating_point(vehicle: VehicleParams, x0: Sequence[float], dt_s: float,
                         ticks: int) -> dict[str, Any]:
    """The source's linear model, linearised at γ = 0 and used as ``ẋ = A x + B γ``.

    Offline, with the core: :func:`quad_ros.core.linearize.jacobians` at the hover
    state with γ = 0, no ``f(x0, u0)`` offset (the source treats the point as an
    equilibrium), driven by the hover inputs; and the hover-trim linear model of
    this project for comparison. Both are exact ZOH recursions (constant input).
    """
    from .core.design import discretize, reachability_rank  # noqa: PLC0415
    from .core.linearize import hover_trim, jacobians, linear_dynamics  # noqa: PLC0415

    x0 = np.asarray(x0, dtype=float)
    _, u_hover = hover_trim(vehicle)
    A0, B0 = jacobians(vehicle, x0, np.zeros(4))
    Ad0, Bd0 = discretize(A0, B0, dt_s)
    hover = linear_dynamics(vehicle)
    Ah, Bh = hover.A, hover.B
    offset = np.asarray(hover(np.zeros(12), np.zeros(4)), dtype=float)  # f(x0,u0) − A x0 − B u0
    Adh, Bdh = discretize(Ah, np.column_stack([Bh, offset]), dt_s)
    seed = np.empty((ticks, 12))
    trim = np.empty((ticks, 12))
    seed[0] = trim[0] = x0
    u_aug = np.append(u_hover, 1.0)
    for k in range(1, ticks):
        seed[k] = Ad0 @ seed[k - 1] + Bd0 @ u_hover
        trim[k] = Adh @ trim[k - 1] + Bdh @ u_aug
    Ad, Bd = discretize(*jacobians(vehicle, *hover_trim(vehicle)), dt_s)
    return {"time_s": np.arange(ticks) * dt_s, "seed": seed, "trim": trim,
            "rank_seed": reachability_rank(Ad0, Bd0), "rank_hover": reachability_rank(Ad, Bd),
            "tilt_block_seed": A0[3:6, 6:9], "tilt_block_hover": Ah[3:6, 6:9]}


def designs(vehicle: VehicleParams, controller: dict[str, Any], dt_s: float) -> dict[str, Any]:
    """LQR and pole-placement designs at ``dt_s`` (a failed design: its one-line reason)."""
    from .core.design import design_from_params  # noqa: PLC0415

    out: dict[str, Any] = {}
    for method in ("lqr", "place"):
        try:
            out[method] = design_from_params(vehicle, {**controller, "method": method}, dt_s)
        except ParameterError as error:
            out[method] = str(error)
    return out


def filter_costs_isolated(vehicle: VehicleParams, estimator: dict[str, Any], dt_s: float,
                          quick: bool) -> dict[str, dict[str, float]]:
    """:func:`filter_costs` in a fresh Python process with BLAS limited to one thread.

    A 12×12 product gains nothing from BLAS threads, and when the machine is busy
    their hand-offs cost milliseconds per call: one thread measures the filters,
    not the scheduler. A fresh process also leaves the graph runs' state out.
    """
    from .graph import PACKAGE_ROOT  # noqa: PLC0415

    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1", MKL_NUM_THREADS="1")
    payload = json.dumps({"vehicle": dataclasses.asdict(vehicle), "estimator": estimator,
                          "dt_s": dt_s, "quick": quick})
    code = (f"import sys; sys.path.insert(0, {str(PACKAGE_ROOT)!r}); "
            "from quad_ros.report import _filter_costs_main; _filter_costs_main()")
    done = subprocess.run([sys.executable, "-c", code], input=payload, capture_output=True,
                          text=True, env=env, timeout=900, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"filter micro-benchmark failed: {done.stderr.strip()[-500:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _filter_costs_main() -> None:
    """Entry of :func:`filter_costs_isolated`'s process: JSON arguments in, JSON costs out."""
    args = json.loads(sys.stdin.read())
    fields = args["vehicle"]
    fields["inertia_kgm2"] = tuple(fields["inertia_kgm2"])
    costs = filter_costs(VehicleParams(**fields), args["estimator"], args["dt_s"], args["quick"])
    print(json.dumps(costs))


def filter_costs(vehicle: VehicleParams, estimator: dict[str, Any], dt_s: float,
                 quick: bool) -> dict[str, dict[str, float]]:
    """Median wall time per call, µs, of each step of the core filters (micro-benchmark).

    Each figure is the median over ``repeat`` batches of the time per call in a
    batch of ``number`` calls, on a state near hover (slightly tilted and moving,
    so the EKF's Jacobians are generic).
    """
    from .core.estimation import (extended_kalman_filter_from_params,  # noqa: PLC0415
                                  kalman_filter_from_params)

    number, repeat = (20, 3) if quick else (300, 9)
    x0 = [0.0, 0.0, 5.0, 0.2, -0.1, 0.05, 0.02, -0.01, 0.1, 0.01, 0.0, -0.01]
    gamma = [vehicle.hover_gamma + d for d in (0.01, -0.01, 0.005, 0.0)]
    r3 = np.diag([0.25, 0.25, 0.25])
    costs: dict[str, dict[str, float]] = {}
    for name, build in (("kf", kalman_filter_from_params),
                        ("ekf", extended_kalman_filter_from_params)):
        f = build(vehicle, estimator, dt_s, x0)
        steps = {
            "predict": lambda: f.predict(gamma),
            "update_position": lambda: f.update_position([0.1, -0.1, 5.1], r3),
            "update_attitude": lambda: f.update_attitude([0.02, -0.01, 0.1], r3 * 4e-4),
            "update_specific_force": lambda: f.update_specific_force([0.1, 0.0, 9.8], gamma,
                                                                     r3 * 0.01),
            "update_rates": lambda: f.update_rates([0.01, 0.0, -0.01], r3 * 1e-4),
        }
        costs[name] = {}
        for step, call in steps.items():
            f.reset(x0, np.eye(12) * 0.1)
            batches = timeit.repeat(call, number=number, repeat=repeat)
            costs[name][step] = statistics.median(batches) / number * 1e6
    return costs


# --- formatting -------------------------------------------------------------------------


def _fmt(value: Any, pattern: str = "{:.3f}") -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return "–"
    return pattern.format(value)


def _sci(value: float) -> str:
    return f"{value:.1e}" if value != 0.0 else "0"


def _table(headings: Sequence[str], rows: Iterable[Sequence[str]],
           align: str | None = None) -> list[str]:
    align = align or "l" + "r" * (len(headings) - 1)
    rule = ["---:" if a == "r" else ":---" for a in align]
    lines = ["| " + " | ".join(h.replace("|", "\\|") for h in headings) + " |",
             "| " + " | ".join(rule) + " |"]
    lines += ["| " + " | ".join(cell.replace("|", "\\|") for cell in row) + " |"
              for row in rows]
    return lines + [""]


def metrics_table(flights: Sequence[Flight]) -> list[str]:
    """Markdown table of the metrics.json figures of each flight."""
    rows = [[f"`{f.label}`", *(_fmt(f.metrics.get(key), pattern)
                               for key, _, pattern in METRIC_COLUMNS)] for f in flights]
    return _table(["scenario", *(heading for _, heading, _ in METRIC_COLUMNS)], rows)


# --- figures drawn here (what quad_ros.plots has no counterpart for) ------------------


def free_fall_figure(result, analytic_m: np.ndarray, valid: np.ndarray):
    """Flown z against the analytic curve, and the error while airborne."""
    fig, (top, bottom) = plots._rows(2, (10, 7))
    t = result.time_s
    top.plot(t, result.state[:, 2], color="tab:blue", lw=2.2, label="flown z (graph, RK4 1 kHz)")
    shown = analytic_m >= 0.0
    top.plot(t[shown], analytic_m[shown], "--", color="black", lw=1.2,
             label="analytic z0 − (mg/k_d)t + (m²g/k_d²)(1 − e^(−k_d t/m))")
    top.axhline(0.0, color="0.4", lw=1.0)
    top.set_ylabel("height z [m]")
    error = np.abs(result.state[valid, 2] - analytic_m[valid])
    bottom.semilogy(t[valid], np.maximum(error, 1e-17), ".", color="tab:red", ms=3,
                    label="|z − z_analytic| while airborne (0 drawn at 1e-17)")
    bottom.set_ylim(1e-17, 1e-3)
    bottom.set_ylabel("error [m]")
    bottom.set_xlabel("time [s]")
    plots._finish(fig, [top, bottom], plots._title(
        result, f"free fall against the analytic solution (max error {error.max():.1e} m)"))
    return fig


def yaw_spin_figure(result, psi_ddot: float):
    """ψ against t²/2 (a line of slope ψ̈), the height, and the error to ψ̈t²/2."""
    fig = plots._figure((12, 5))
    left, mid, right = fig.subplots(1, 3, squeeze=True)
    t = result.time_s
    psi = np.unwrap(result.state[:, 8])
    half_t2 = 0.5 * t * t
    left.plot(half_t2, psi, color="tab:blue", lw=2.2, label="flown ψ (unwrapped)")
    left.plot(half_t2, psi_ddot * half_t2, "--", color="black", lw=1.2,
              label=f"ψ̈·t²/2, ψ̈ = {psi_ddot:g} rad/s²")
    left.set_xlabel("t²/2 [s²]")
    left.set_ylabel("yaw ψ [rad]")
    left.set_title("ψ against t²/2")
    mid.plot(t, result.state[:, 2], color="tab:blue", lw=1.5, label="z")
    z0 = result.state[0, 2]
    mid.set_ylim(z0 - 0.5, z0 + 0.5)
    mid.set_xlabel("time [s]")
    mid.set_ylabel("height z [m]")
    mid.set_title("height (constant)")
    right.plot(t, psi - psi_ddot * half_t2, color="tab:red", lw=1.0, label="ψ − ψ̈t²/2")
    right.set_xlabel("time [s]")
    right.set_ylabel("error [rad]")
    right.set_title("error to the analytic yaw")
    plots._finish(fig, [left, mid, right], plots._title(result, "yaw spin at constant altitude"))
    return fig


def body_frames_figure(results: Sequence[Any], frames: int = 12):
    """Q1 in 3D: each run's path with its body axes drawn at ``frames`` instants."""
    from .core.frames import rotation_matrix  # noqa: PLC0415

    fig = plots._figure((15, 5.6))
    for column, result in enumerate(results):
        ax = fig.add_subplot(1, len(results), column + 1, projection="3d")
        p = result.state[:, 0:3]
        ax.plot(*p.T, color="0.3", lw=1.2, label="path")
        for k in np.linspace(0, len(p) - 1, frames).astype(int):
            R = np.array(rotation_matrix(*result.state[k, 6:9]))
            for axis, colour in enumerate(plots.AXIS_COLOURS):
                ax.quiver(*p[k], *(0.6 * R[:, axis]), color=colour, lw=1.2,
                          arrow_length_ratio=0.15)
        ax.scatter(*p[0], color="tab:green", s=40, depthshade=False, label="start")
        ax.scatter(*p[-1], color="tab:red", marker="X", s=50, depthshade=False, label="end")
        plots._equal_3d(ax, np.vstack([p, p + 0.7, p - 0.7]), min_half_span_m=1.0)
        ax.set_box_aspect((1.0, 1.0, 1.0), zoom=0.85)
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_zlabel("z [m]")
        ax.set_title(f"{result.scenario}, {result.time_s[-1]:g} s")
        if column == 0:
            ax.legend(loc="upper left", fontsize="small")
    fig.suptitle("Q1 in 3D, world ENU: body axes x (red, forward), y (green, left), "
                 "z (blue, up) at evenly spaced instants")
    return fig


def linear_vs_nonlinear_figure(flights: Sequence[Flight]):
    """Nonlinear plant and its linear twin, same commands: one column per error on γ1."""
    fig = plots._figure((13, 8.5))
    grid = fig.subplots(2, len(flights), sharex=True, squeeze=False)
    for column, flight in enumerate(flights):
        t, nl, lin = flight.result.time_s, flight.result.state, flight.twin
        for axis, colour in enumerate(plots.AXIS_COLOURS):
            name = plots.AXES[axis]
            grid[0, column].plot(t, nl[:, axis], color=colour, lw=1.8, label=f"{name} nonlinear")
            grid[0, column].plot(t, lin[:, axis], "--", color=colour, lw=1.4,
                                 label=f"{name} linear")
            angle = ("φ", "θ", "ψ")[axis]
            grid[1, column].plot(t, np.unwrap(nl[:, 6 + axis]), color=colour, lw=1.8,
                                 label=f"{angle} nonlinear")
            grid[1, column].plot(t, lin[:, 6 + axis], "--", color=colour, lw=1.4,
                                 label=f"{angle} linear")
        error = flight.plan.sections["/**/controller"]["open_loop_offset"][0]
        grid[0, column].set_title(f"hover inputs, γ1 + {error:g}")
        grid[0, column].set_ylabel("position [m]")
        grid[1, column].set_ylabel("Euler angle, ZYX [rad]")
        grid[1, column].set_xlabel("time [s]")
    plots._finish(fig, list(grid.flat),
                  "Q2: nonlinear plant (solid) and linear twin at hover (dashed), same commands",
                  legend_columns=3)
    return fig


def divergence_figure(flights: Sequence[Flight]):
    """Distance between the nonlinear and linear states against time, log scale."""
    fig, (top, bottom) = plots._rows(2, (10, 7))
    colours = ("tab:blue", "tab:red", "tab:green")
    for flight, colour in zip(flights, colours):
        t, nl, lin = flight.result.time_s, flight.result.state, flight.twin
        error = flight.plan.sections["/**/controller"]["open_loop_offset"][0]
        dp = np.linalg.norm(nl[:, 0:3] - lin[:, 0:3], axis=1)
        dangle = (nl[:, 6:9] - lin[:, 6:9] + np.pi) % (2 * np.pi) - np.pi
        da = np.linalg.norm(dangle, axis=1)
        top.semilogy(t[1:], np.maximum(dp[1:], 1e-16), color=colour, lw=1.5,
                     label=f"γ1 + {error:g}")
        bottom.semilogy(t[1:], np.maximum(da[1:], 1e-16), color=colour, lw=1.5,
                        label=f"γ1 + {error:g}")
    top.set_ylabel("|p_nonlinear − p_linear| [m]")
    bottom.set_ylabel("|Θ_nonlinear − Θ_linear| [rad]")
    bottom.set_xlabel("time [s]")
    plots._finish(fig, [top, bottom], "Q2: divergence of the linear model from the nonlinear one")
    return fig


def operating_point_figure(hover, offline: dict[str, Any]):
    """Height under hover inputs: the true hover (graph) against the source's γ = 0 model."""
    fig, (ax,) = plots._rows(1, (10, 5))
    t = offline["time_s"]
    ax.plot(hover.time_s, hover.state[:, 2], color="tab:blue", lw=3.0,
            label="nonlinear plant (graph run `hover`)")
    ax.plot(t, offline["trim"][:, 2], "--", color="black", lw=1.3,
            label="linearised at hover, γ = mg/(4k) (offline)")
    ax.plot(t, offline["seed"][:, 2], color="tab:red", lw=1.8,
            label="the source's model: linearised at γ = 0, ẋ = A x + B γ (offline)")
    ax.set_ylim(bottom=0.0)
    ax.set_ylabel("height z [m]")
    ax.set_xlabel("time [s]")
    plots._finish(fig, [ax],
                  "hover inputs γ_i = mg/(4k) from rest at 5 m: what each model predicts")
    return fig


def eigenvalue_figure(design_set: dict[str, Any]):
    """Closed-loop eigenvalues of each design in the z-plane: the unit circle and a zoom at 1."""
    fig = plots._figure((13, 6))
    whole, zoom = fig.subplots(1, 2, squeeze=True)
    circle = np.exp(1j * np.linspace(0, 2 * np.pi, 721))
    styles = {"lqr": ("tab:blue", "o", "LQR (dlqr)"), "place": ("tab:red", "x", "pole placement")}
    points = []
    for ax in (whole, zoom):
        ax.plot(circle.real, circle.imag, color="0.3", lw=1.0, label="unit circle |z| = 1")
        ax.axhline(0.0, color="0.7", lw=0.6)
        ax.axvline(0.0, color="0.7", lw=0.6)
        for method, design in design_set.items():
            if isinstance(design, str):
                continue
            colour, marker, name = styles[method]
            ev = design.eigenvalues
            points.append(ev)
            ax.scatter(ev.real, ev.imag, color=colour, marker=marker, s=45, zorder=3,
                       label=f"{name}, max |z| = {np.max(np.abs(ev)):.4f}")
    whole.set_aspect("equal")
    whole.set_xlim(-1.1, 1.1)
    whole.set_ylim(-1.1, 1.1)
    whole.set_title("z-plane")
    if points:
        ev = np.concatenate(points)
        low = min(float(ev.real.min()), 0.98) - 0.01
        half = max(float(np.abs(ev.imag).max()), 0.01) * 1.4
        zoom.set_xlim(low, 1.005)
        zoom.set_ylim(-half, half)
    zoom.set_title("zoom near z = 1")
    zoom.set_xlabel("Re z")
    whole.set_xlabel("Re z")
    whole.set_ylabel("Im z")
    dt = next((d.dt_s for d in design_set.values() if not isinstance(d, str)), float("nan"))
    plots._finish(fig, [whole, zoom], f"Q3: closed-loop eigenvalues of Ad − Bd K at {dt:g} s",
                  legend_axes=[whole])
    return fig


def nees_figure(result, pose: np.ndarray, twist: np.ndarray, band: tuple[float, float]):
    """Per-sample NEES of pose and twist (6 dof each) with the 95 % χ² band, log scale."""
    fig, rows = plots._rows(2, (10, 7.5))
    t = result.time_s
    period = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    window = max(1, int(round(1.0 / period)))
    for ax, values, name in zip(rows, (pose, twist), ("pose (p, Θ)", "twist (ṗ, ω)")):
        inside = 100.0 * np.mean((values >= band[0]) & (values <= band[1]))
        ax.fill_between(t, band[0], band[1], color="tab:green", alpha=0.2, lw=0,
                        label=f"95 % χ² band, 6 dof [{band[0]:.2f}, {band[1]:.2f}]")
        ax.semilogy(t, values, color="0.35", lw=0.5,
                    label=f"NEES per sample ({inside:.0f} % inside)")
        kernel = np.ones(window)
        smooth = (np.convolve(values, kernel, mode="same")
                  / np.convolve(np.ones_like(values), kernel, mode="same"))
        ax.semilogy(t, smooth, color="black", lw=1.5,
                    label=f"1 s moving mean (mean {values.mean():.2f})")
        ax.axhline(6.0, color="tab:green", ls="--", lw=1.0, label="expected 6")
        ax.set_ylabel(f"NEES, {name}")
    rows[-1].set_xlabel("time [s]")
    plots._finish(fig, rows, plots._title(result, "NEES of the estimate against truth"),
                  legend_columns=2, legend_location="upper right")
    return fig


def wind_force_figure(vehicle: VehicleParams, wind_mps: float = 1.0):
    """Wind force along x against the vehicle's speed: the source's formula and ½ρC_D A|v_r|v_r."""
    fig, (ax,) = plots._rows(1, (10, 5))
    v = np.linspace(-2.0, 3.0, 501)
    c = vehicle.wind_drag_factor
    seed = c * (v + wind_mps) ** 2
    right = c * np.abs(wind_mps - v) * (wind_mps - v)
    ax.plot(v, 1e3 * seed, color="tab:red", lw=1.8,
            label="source: ½ρ(v + v_wind)²·A·C_D (sum of velocities, squared)")
    ax.plot(v, 1e3 * right, color="tab:blue", lw=1.8,
            label="here: ½ρC_D A·|v_rel|·v_rel, v_rel = v_wind − v")
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.axvline(wind_mps, color="0.5", ls=":", lw=1.0, label=f"v = v_wind = {wind_mps:g} m/s")
    ax.set_xlabel("vehicle velocity along the wind, v [m/s]")
    ax.set_ylabel("wind force on the vehicle [mN]")
    plots._finish(fig, [ax], f"wind force for a {wind_mps:g} m/s wind (ρ = "
                  f"{vehicle.air_density_kgpm3:g} kg/m³, C_D = {vehicle.drag_coefficient:g}, "
                  f"A = {vehicle.frontal_area_m2:g} m²)")
    return fig


def gust_ramp_figure(wind) -> Any:
    """The gust along x: the source's down-ramp ``(t − t1)/(t1 − t2)`` and the corrected one."""
    from .core.wind import gradient_fraction  # noqa: PLC0415

    p = wind
    fig, (ax,) = plots._rows(1, (10, 4.5))
    t = np.linspace(0.0, p.gradient_t2_s + 10.0, 2001)
    vmax = p.gradient_max_mps[0]
    here = np.array([gradient_fraction(s, p.gradient_t0_s, p.gradient_t1_s, p.gradient_t2_s)
                     for s in t]) * vmax
    t0, t1, t2 = p.gradient_t0_s, p.gradient_t1_s, p.gradient_t2_s
    seed = np.where((t > t0) & (t < t1), vmax * (t - t0) / max(t1 - t0, 1e-12),
                    np.where((t >= t1) & (t <= t2), vmax * (t - t1) / min(t1 - t2, -1e-12), 0.0))
    ax.plot(t, seed, color="tab:red", lw=4.0, alpha=0.6,
            label="source: v_max(t − t1)/(t1 − t2) on [t1, t2]")
    ax.plot(t, here, color="tab:blue", lw=1.6, label="here: v_max(t2 − t)/(t2 − t1) on [t1, t2]")
    for mark, name in ((t0, "t0"), (t1, "t1"), (t2, "t2")):
        ax.axvline(mark, color="0.6", ls=":", lw=1.0)
        ax.annotate(name, (mark, abs(vmax) * 1.08), ha="center")
    ax.set_ylim(-abs(vmax) * 1.15, abs(vmax) * 1.2)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("gust, x component [m/s]")
    plots._finish(fig, [ax], "the gradient (gust) part of the wind, x component")
    return fig


# --- the report -------------------------------------------------------------------------


class _Document:
    """Markdown lines and the figures they link to."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.figures = folder / FIGURE_FOLDER
        self.figures.mkdir(parents=True, exist_ok=True)
        self.lines: list[str] = []

    def add(self, *lines: str) -> None:
        self.lines.extend(lines)

    def figure(self, fig, name: str, caption: str) -> str:
        """Save ``fig`` as ``figures/name`` and link it; returns the relative link."""
        fig.savefig(self.figures / name, dpi=plots.DPI, format="png")
        link = f"{FIGURE_FOLDER}/{name}"
        self.add(f"![{caption}]({link})", "", f"*{caption}*", "")
        return link


def _q1(doc: _Document, hover: Flight, fall: Flight, spin: Flight, data: dict) -> None:
    v = fall.vehicle
    doc.add("## Q1: the nonlinear model: hover, free fall, yaw spin", "",
            "Three open-loop runs of the node graph from rest at 5 m (plant at 1 kHz, RK4; "
            "the controller plays fixed inputs), read back from their bags.", "")
    # hover
    drift = float(np.max(np.linalg.norm(hover.result.state[:, 0:3]
                                        - hover.result.state[0, 0:3], axis=1)))
    tilt = float(np.max(np.abs(hover.result.state[:, 6:12])))
    data["hover_max_drift_m"] = drift
    doc.add("### Hover", "",
            f"Every γ_i = mg/(4k) = {v.hover_gamma:.4g}: thrust balances gravity, the torques "
            f"cancel. Over {hover.result.time_s[-1]:g} s the vehicle moves at most "
            f"**{_sci(drift)} m** and no angle or rate exceeds {_sci(tilt)}.", "")
    doc.figure(plots.states_figure(hover.result), "q1_hover_states.png",
               "Hover: position, Euler angles and body rates against time")
    # free fall
    r = fall.result
    z0 = float(r.state[0, 2])
    analytic = free_fall_analytic(r.time_s, z0, v)
    valid = (analytic > 0.0) & (r.state[:, 2] > 0.0)
    error = float(np.max(np.abs(r.state[valid, 2] - analytic[valid])))
    contact = np.flatnonzero(r.state[:, 2] <= 0.0)
    landed = f"{r.time_s[contact[0]]:.2f} s" if contact.size else "after the run"
    data["free_fall_max_error_m"] = error
    doc.add("### Free fall", "",
            "Rotors off (γ = 0). With linear drag only (no wind, the course template's model), "
            "z̈ = −g − (k_d/m)ż has the closed form",
            "", "    z(t) = z0 − (mg/k_d)·t + (m²g/k_d²)·(1 − exp(−k_d·t/m))", "",
            f"Terminal speed mg/k_d = {v.mass_kg * v.gravity_mps2 / v.linear_drag_nspm:.2f} m/s. "
            f"The vehicle reaches the ground at {landed} and rests there. "
            f"Free-fall max error against the analytic curve while airborne "
            f"({int(valid.sum())} samples): **{error:.1e} m**.", "")
    doc.figure(free_fall_figure(r, analytic, valid), "q1_free_fall.png",
               "Free fall: flown height against the analytic solution, and the error")
    doc.figure(plots.states_figure(r), "q1_free_fall_states.png",
               "Free fall: position, Euler angles and body rates against time")
    # yaw spin
    s = spin.result
    psi_ddot = yaw_acceleration(s.gamma[0], v)
    psi = np.unwrap(s.state[:, 8])
    psi_error = float(np.max(np.abs(psi - 0.5 * psi_ddot * s.time_s ** 2)))
    z_drift = float(np.max(np.abs(s.state[:, 2] - s.state[0, 2])))
    data.update(yaw_spin_max_error_rad=psi_error, yaw_spin_height_drift_m=z_drift)
    g = s.gamma[0]
    doc.add("### Yaw spin at constant altitude", "",
            f"γ1 = γ3 = {g[0]:.3f}, γ2 = γ4 = {g[1]:.3f}: the same total thrust, no roll or "
            f"pitch torque, a yaw torque 2b·0.5 = {v.yaw_torque_coefficient:g} N·m, so "
            f"ψ̈ = {psi_ddot:g} rad/s² and ψ = ψ̈·t²/2. Max |ψ − ψ̈t²/2| = **{_sci(psi_error)} "
            f"rad** over {s.time_s[-1]:g} s; the height moves by at most {_sci(z_drift)} m.", "")
    doc.figure(yaw_spin_figure(s, psi_ddot), "q1_yaw_spin.png",
               "Yaw spin: ψ against t²/2, the height, and the error to the analytic yaw")
    doc.figure(plots.states_figure(s), "q1_yaw_spin_states.png",
               "Yaw spin: position, Euler angles and body rates against time")
    doc.figure(body_frames_figure([hover.result, r, s]), "q1_3d.png",
               "Q1 in 3D: path and body axes of hover, free fall and yaw spin")


def _q2(doc: _Document, small: Flight, large: Flight, hover: Flight, data: dict) -> None:
    v = small.vehicle
    doc.add("## Q2: linearisation at hover; linear against nonlinear", "",
            "The `linear_vs_nonlinear` scenario runs two plants in one graph on the same "
            "`rotor_cmd`: the nonlinear model on `/quad/ground_truth/odom` and its Jacobian "
            "linearisation at hover (`model: linear`) on `/quad/linear/ground_truth/odom`. "
            "The inputs are the hover inputs with an error on γ1: 0.01 (the scenario) and "
            f"{LARGE_ERROR:g} (the controller's `open_loop_offset` changed before the run).", "")
    rows, summary = [], {}
    for flight in (small, large):
        t, nl, lin = flight.result.time_s, flight.result.state, flight.twin
        dp = np.linalg.norm(nl[:, 0:3] - lin[:, 0:3], axis=1)
        da = np.linalg.norm((nl[:, 6:9] - lin[:, 6:9] + np.pi) % (2 * np.pi) - np.pi, axis=1)
        error = flight.plan.sections["/**/controller"]["open_loop_offset"][0]
        moved_nl = float(np.linalg.norm(nl[-1, 0:3] - nl[0, 0:3]))
        moved_lin = float(np.linalg.norm(lin[-1, 0:3] - lin[0, 0:3]))
        summary[error] = (float(t[-1]), moved_nl, moved_lin, float(dp[-1]), nl[-1], lin[-1])
        data[f"q2_gamma1_plus_{error:g}"] = {
            "distance_nonlinear_m": moved_nl, "distance_linear_m": moved_lin,
            "final_position_gap_m": float(dp[-1]), "final_angle_gap_rad": float(da[-1])}
        rows.append([f"γ1 + {error:g}", f"{t[-1]:g}", f"{moved_nl:.3f}", f"{moved_lin:.3f}",
                     _sci(float(dp[-1])), f"{100.0 * dp[-1] / max(moved_nl, 1e-12):.1f}",
                     _sci(float(da[-1]))])
    doc.add(*_table(["inputs", "time [s]", "distance from start, nonlinear [m]",
                     "distance from start, linear [m]", "position gap [m]",
                     "gap / distance [%]", "Euler angle gap [rad]"], rows))
    t_end, nl_small, lin_small, gap_small, _, _ = summary[min(summary)]
    _, nl_large, lin_large, gap_large, x_nl, x_lin = summary[max(summary)]
    pace = 100.0 * (lin_small - nl_small) / max(nl_small, 1e-12)
    mostly = (" What separates them is where they go, not how fast: the gap is far larger "
              "than the difference in distance." if gap_small > 10 * abs(lin_small - nl_small)
              else "")
    doc.add(f"With the small error both models drift the same way and end {gap_small * 1e3:.2f} mm "
            f"apart after {t_end:g} s. The source says the linear model leaves the equilibrium "
            f"more slowly. Here the linear model's distance from the start differs from the "
            f"nonlinear plant's by {pace:+.2g} % ({lin_small:.5f} m against {nl_small:.5f} m)."
            f"{mostly} The linear model is exact to first order in the deviation, so the gap is "
            "of higher order and grows much faster than the deviation itself (the log plot "
            "below).", "",
            f"With the large error the vehicle leaves the neighbourhood of hover within seconds: "
            f"it ends at roll {x_nl[6]:.2f} rad, pitch {x_nl[7]:.2f} rad, yaw {x_nl[8]:.2f} rad "
            f"in the nonlinear plant. The linear model at ψ = 0 maps roll to a y force and pitch "
            "to an x force, and nothing couples them: through the Euler kinematics the growing "
            f"yaw rate turns roll into pitch in the nonlinear plant (x = {x_nl[0]:.2f} m), while "
            f"the linear one keeps θ = {x_lin[7]:.2g} and x = {x_lin[0]:.2g} m. It also keeps the "
            f"whole thrust vertical (no cos φ cos θ): the two end {gap_large:.2f} m apart.", "")
    doc.figure(linear_vs_nonlinear_figure([small, large]), "q2_linear_vs_nonlinear.png",
               "Nonlinear (solid) and linear (dashed) responses, side by side")
    doc.figure(divergence_figure([small, large]), "q2_divergence.png",
               "Divergence between the linear and nonlinear models against time")
    # The source's operating point, offline.
    dt = small.plan.control_period_s
    ticks = len(hover.result.time_s)
    offline = seed_operating_point(v, hover.result.state[0], dt, ticks)
    z_seed = float(offline["seed"][-1, 2])
    z_true = float(hover.result.state[-1, 2])
    data.update(seed_model_height_m=z_seed, true_hover_height_m=z_true,
                reachability_rank_at_gamma_0=offline["rank_seed"])
    doc.add("### What the source's operating point gives", "",
            "The source linearises at γ_i = 0, which is not an equilibrium: f(x0, 0) has "
            f"z̈ = −g. Computed offline with the core (`linearize.jacobians` at the hover state "
            f"with γ = 0, discretised at {dt:g} s, used as the source writes it, ẋ = A x + B γ "
            "with no −g offset), fed the hover inputs from rest at 5 m:", "",
            f"- the source's model predicts a height of **{z_seed:.1f} m** after "
            f"{offline['time_s'][-1]:g} s, climbing at the terminal speed mg/k_d, where the "
            f"nonlinear plant (graph run `hover`) stays at **{z_true:.3f} m**: its B·γ has "
            "nothing to balance;",
            "- at γ = 0 the thrust is zero, so tilting produces no horizontal force: the "
            "∂p̈/∂Θ block of A is zero (at hover it holds ±g, which the source writes into its "
            "A anyway, inconsistent with its own operating point). x and y then cannot be "
            f"reached: the reachability matrix has rank **{offline['rank_seed']}** of 12 "
            f"(at hover: {offline['rank_hover']}).", "")
    doc.figure(operating_point_figure(hover.result, offline), "q2_operating_point.png",
               "Height under hover inputs: nonlinear plant, hover linearisation, and the "
               "source's γ = 0 model (offline)")


def _q3(doc: _Document, mission: Flight, placed: Flight, data: dict) -> None:
    v = mission.vehicle
    controller = node_parameters(mission.plan.sections, "controller")
    dt = mission.plan.control_period_s
    here = designs(v, controller, dt)
    seed = designs(v, controller, SEED_CONTROL_PERIOD_S)
    lqr = here["lqr"]
    data["reachability_rank"] = lqr.rank
    data["spectral_radius"] = {m: (d.spectral_radius if not isinstance(d, str) else None)
                               for m, d in here.items()}
    doc.add("## Q3: discrete full-state feedback on ground truth", "",
            f"The controller node discretises the hover model by zero-order hold at its period "
            f"({dt:g} s), checks reachability and computes K with `control.dlqr` (the default) "
            "or `control.place` (`method: place`, the 12 poles of the YAML); "
            "γ = γ_hover − K(x − r), clamped to the input limits, with thrust and attitude "
            "feed-forward from the setpoint. The designs below are computed with the core from "
            "the same parameters the node reads.", "",
            f"Reachability: rank of [Bd, Ad·Bd, …, Ad¹¹·Bd] = **{lqr.rank}** of 12 at {dt:g} s "
            "(reachable).", "")
    rows = []
    moduli = {m: (np.sort(np.abs(d.eigenvalues))[::-1] if not isinstance(d, str) else None)
              for m, d in here.items()}
    for i in range(12):
        row = [str(i + 1)]
        for method in ("lqr", "place"):
            row.append("–" if moduli[method] is None else f"{moduli[method][i]:.4f}")
        rows.append(row)
    rows.append(["slowest time constant −dt/ln|z| [s]",
                 *("–" if moduli[m] is None else f"{-dt / math.log(moduli[m][0]):.2f}"
                   for m in ("lqr", "place"))])
    doc.add(*_table(["", f"LQR |z| at {dt:g} s", f"pole placement |z| at {dt:g} s"], rows))
    lines = []
    for method, design in seed.items():
        name = "LQR" if method == "lqr" else "pole placement"
        if isinstance(design, str):
            lines.append(f"- {name}: no design ({design})")
        else:
            lines.append(f"- {name}: rank {design.rank}, spectral radius "
                         f"{design.spectral_radius:.4f}")
    doc.add(f"At the source's period {SEED_CONTROL_PERIOD_S:g} s, with the same weights and "
            "poles:", "", *lines, "")
    doc.figure(eigenvalue_figure(here), "q3_eigenvalues.png",
               "Closed-loop eigenvalues of both designs in the z-plane")
    doc.add("### The mission on ground truth", "",
            "The course path (climb to 5 m, hold, a vertical circle of radius 2.5 m, move to "
            "(2.5, 2.5, 2.5), descend at 0.1 m/s and land), flown with the controller reading "
            "`ground_truth/odom`:", "")
    doc.add(*metrics_table([mission, placed]))
    doc.figure(plots.trajectory_figure(mission.result), "q3_mission_3d.png",
               "Q3 mission (LQR on ground truth): reference and flown path in 3D")
    doc.figure(plots.errors_figure(mission.result), "q3_mission_errors.png",
               "Q3 mission: tracking error against time")


def _sensor_table(sections_default: dict, sections_seed: dict | None) -> list[str]:
    def one(sections):
        gps = node_parameters(sections, "gps")
        imu = node_parameters(sections, "imu")
        gyro = node_parameters(sections, "gyro")
        sigma = gps["sigma_m"]
        return {
            "gps": (f"{gps['gps_rate_hz']:g}", f"{sigma[0]:g}, {sigma[1]:g}, {sigma[2]:g} m"),
            "orientation": (f"{imu['imu_rate_hz']:g}", f"{imu['orientation_sigma_rad']:g} rad"),
            "force": (f"{imu['imu_rate_hz']:g}", f"{imu['specific_force_sigma_mps2']:g} m/s²"),
            "gyro": (f"{gyro['gyro_rate_hz']:g}", f"{gyro['sigma_radps']:g} rad/s"),
        }
    here = one(sections_default)
    seed = one(sections_seed) if sections_seed is not None else None
    what = {
        "gps": ("GPS (`gps`)", "position p, ENU (C rows 1–3)",
                "`sensor_msgs/NavSatFix` on `gps/fix`"),
        "orientation": ("IMU (`imu`)", "orientation Θ, as an AHRS gives it (C rows 4–6)",
                        "`sensor_msgs/Imu` on `imu/data`"),
        "force": ("IMU (`imu`)", "specific force, body frame (optional update)",
                  "`sensor_msgs/Imu` on `imu/data`"),
        "gyro": ("gyro (`gyro`)", "body rates ω (C rows 7–9)",
                 "`sensor_msgs/Imu` on `gyro/data` (rates only)"),
    }
    rows = []
    for key, (node, measured, message) in what.items():
        row = [node, measured, here[key][0], here[key][1]]
        if seed is not None:
            row += [seed[key][0], seed[key][1]]
        rows.append(row + [message])
    rows.append(["–", "velocity ṗ: **not measured**, from the filter", "–", "–",
                 *(["–", "–"] if seed is not None else []), "–"])
    headings = ["sensor", "measures", "rate [Hz]", "noise σ"]
    if seed is not None:
        headings += ["rate, `seed` [Hz]", "σ, `seed`"]
    return _table(headings + ["message"], rows, align="l" * len(headings + ["message"]))


def _q4(doc: _Document, noisy: Flight, seed_sections: dict, data: dict) -> str:
    """Q4 section; returns the link of the NEES figure (cited by the corrections)."""
    r = noisy.result
    wind = node_parameters(noisy.plan.sections, "plant")
    doc.add("## Q4: noisy partial measurements, wind, Kalman filter", "",
            "The controller now reads `estimate/odom`: a linear Kalman filter (filterpy's "
            "equations, with filterpy as the tests' reference) on the ZOH hover model, with "
            "the 9×12 C of the source (position, attitude, rates) and the IMU's specific "
            "force as a fourth, optional update. Each sensor is its own node with its own "
            "rate, noise and seed. Sensors of the `default` profile (this "
            "section's runs) and of the `seed` profile, from the YAML files:", "")
    doc.add(*_sensor_table(noisy.plan.sections, seed_sections))
    doc.add("### Wind", "",
            "v_wind = v_const + v_gradient(t) + v_random(t), world frame, and "
            "F_wind = ½ρC_D A|v_rel|v_rel with v_rel = v_wind − ṗ: constant "
            f"{tuple(wind['wind.constant_mps'])} m/s, a gust ramping to "
            f"{tuple(wind['wind.gradient_max_mps'])} m/s between "
            f"{wind['wind.gradient_t0_s']:g} and {wind['wind.gradient_t1_s']:g} s and back by "
            f"{wind['wind.gradient_t2_s']:g} s, random part v_a(U(0,1) − ½)·sin(2πt + φ) with "
            f"v_a = {tuple(wind['wind.random_amplitude_mps'])} m/s. Drawn from the recorded "
            "`/quad/wind`:", "")
    doc.figure(plots.wind_figure(r), "q4_wind.png", "Wind velocity recorded on /quad/wind")
    doc.add("### Estimate against truth", "",
            f"Position estimation RMSE **{_fmt(noisy.metrics['estimation_rmse_m'])} m** "
            f"(GPS σ {node_parameters(noisy.plan.sections, 'gps')['sigma_m'][0]:g} m per axis); "
            "the velocity is never measured and comes out of the filter with an RMSE of "
            f"**{_fmt(noisy.metrics['velocity_estimation_rmse_mps'])} m/s**.", "")
    doc.figure(plots.estimate_figure(r), "q4_estimate.png",
               "Estimate against truth with the ±3σ band: position and (unmeasured) velocity")
    pose = nees_series(r.state, r.estimate, r.covariance, POSE_INDEX)
    twist = nees_series(r.state, r.estimate, r.covariance, TWIST_INDEX)
    band = chi2_band(6)
    inside = {name: float(100.0 * np.mean((x >= band[0]) & (x <= band[1])))
              for name, x in (("pose", pose), ("twist", twist))}
    data["nees"] = {"pose_mean": float(pose.mean()), "twist_mean": float(twist.mean()),
                    "pose_inside_pct": inside["pose"], "twist_inside_pct": inside["twist"],
                    "band_6dof": list(band), "block_diagonal_12dof_mean":
                        noisy.metrics["estimation_nees_mean"]}
    doc.add("### Consistency: NEES", "",
            "The recorded `nav_msgs/Odometry` carries the pose (p, Θ) and twist (ṗ, ω) blocks of "
            "the covariance, not the cross terms between them. The NEES here is therefore "
            "computed over the pose (6 dof) and over the twist (6 dof) separately: each uses "
            "the exact marginal covariance of its block, so neither is an approximation. "
            "A consistent filter's per-sample NEES then falls in the two-sided 95 % χ² "
            f"interval for 6 dof, [{band[0]:.2f}, {band[1]:.2f}], 95 % of the time, with mean 6.",
            "", *_table(["block", "dof", "NEES mean", "samples in the 95 % band [%]"], [
                ["pose (p, Θ)", "6", f"{pose.mean():.2f}", f"{inside['pose']:.1f}"],
                ["twist (ṗ, ω)", "6", f"{twist.mean():.2f}", f"{inside['twist']:.1f}"],
                ["all 12, block-diagonal P (the `estimation_nees_mean` of metrics.json)", "12",
                 _fmt(noisy.metrics["estimation_nees_mean"], "{:.2f}"), "–"]]))
    nees_link = doc.figure(nees_figure(r, pose, twist, band), "q4_nees.png",
                           "NEES of pose and twist against time, with the 95 % χ² band")
    doc.add("### The noisy mission", "", *metrics_table([noisy]))
    doc.figure(plots.trajectory_figure(r), "q4_mission_3d.png",
               "Q4 mission on the estimate, with wind: reference, flown path and estimate in 3D")
    doc.figure(plots.errors_figure(r), "q4_mission_errors.png",
               "Q4 mission: tracking error against time")
    return nees_link


def _filters(doc: _Document, kf: Flight, ekf: Flight, costs: dict, data: dict) -> None:
    doc.add("## EKF against the linear Kalman filter", "",
            "The same `mission_noisy` run with the estimator switched to the extended Kalman "
            "filter (`filter: ekf`: RK4 prediction of the nonlinear model in still air, "
            "covariance through e^(A(x̂, γ)·dt), the same updates):", "")
    rows = []
    for name, flight in (("linear KF (hover model)", kf), ("EKF (nonlinear model)", ekf)):
        m = flight.metrics
        rows.append([name, _fmt(m["tracking_rmse_m"]), _fmt(m["estimation_rmse_m"]),
                     _fmt(m.get("velocity_estimation_rmse_mps")),
                     _fmt(m["estimation_nees_mean"], "{:.2f}"),
                     _fmt(m["real_time_factor"], "{:.1f}")])
    doc.add(*_table(["filter", "tracking RMSE [m]", "estimation RMSE [m]",
                     "velocity RMSE [m/s]", "NEES mean (12 dof)", "graph real-time factor"], rows))
    sections = kf.plan.sections
    control = 1.0 / kf.plan.control_period_s
    shared = node_parameters(sections, "estimator")
    per_tick = {
        "update_position": shared["gps_rate_hz"] / control,
        "update_attitude": shared["imu_rate_hz"] / control,
        "update_specific_force": shared["imu_rate_hz"] / control,
        "update_rates": shared["gyro_rate_hz"] / control,
        "predict": 1.0,
    }
    steps = ("predict", "update_position", "update_attitude", "update_specific_force",
             "update_rates")
    rows = []
    for name, label in (("kf", "linear KF"), ("ekf", "EKF")):
        c = costs[name]
        tick = sum(c[s] * per_tick[s] for s in steps)
        data.setdefault("filter_cost_us", {})[name] = {**c, "per_tick": tick}
        rows.append([label, *(f"{c[s]:.1f}" for s in steps), f"{tick:.1f}"])
    doc.add("Cost per call of each filter step, µs: a micro-benchmark of the core filters "
            "(`predict` and `update_*` of `quad_ros.core.estimation`, called directly, median "
            "of repeated batches, in a separate process with BLAS limited to one thread, on the "
            "machine that wrote this report). \"Per tick\" weighs each update by how often "
            f"it comes at the {control:g} Hz control rate (GPS {shared['gps_rate_hz']:g} Hz, "
            f"IMU {shared['imu_rate_hz']:g} Hz, gyro {shared['gyro_rate_hz']:g} Hz).", "",
            *_table(["filter", "predict", "GPS update", "attitude update",
                     "specific-force update", "rate update", "per tick"], rows))


def _corrections(doc: _Document, links: dict[str, str], vehicle: VehicleParams,
                 wind) -> None:
    force = doc.figures / "fix_wind_force.png"
    wind_force_figure(vehicle).savefig(force, dpi=plots.DPI, format="png")
    gust = doc.figures / "fix_gust_ramp.png"
    gust_ramp_figure(wind).savefig(gust, dpi=plots.DPI, format="png")
    c = vehicle.wind_drag_factor
    doc.add("## What the source got wrong, and what this does", "",
            f"1. **Operating point.** Q2 linearises at γ_i = 0, which is not an equilibrium "
            f"(z̈ = −g there). Here the operating point is the hover equilibrium γ_i = mg/(4k) "
            f"= {vehicle.hover_gamma:.4g}. At γ = 0 the model predicts a climb under hover "
            "inputs and loses the tilt-to-force coupling, so x and y are not reachable "
            "(Q2 above).", "",
            f"   ![the source's operating point against hover]({links['operating_point']})", "",
            "2. **Wind force.** The source adds the vehicle and wind velocities and squares the "
            "vector, ½ρ(v + v_wind)²AC_D, a force that always points the same way and grows when "
            "the vehicle moves with the wind. Here F = ½ρC_D A|v_rel|v_rel with "
            "v_rel = v_wind − ṗ: it vanishes when the vehicle moves with the air and opposes it "
            "when it outruns the wind.", "",
            f"   ![wind force law]({FIGURE_FOLDER}/{force.name})", "",
            "3. **Air density units.** ρ = 1.225 kg/m³, not kg m². With C_D = "
            f"{vehicle.drag_coefficient:g} and A = {vehicle.frontal_area_m2:g} m², ½ρC_D A = "
            f"{c:.3g} kg/m: a 1 m/s relative wind pushes with {1e3 * c:.2f} mN.", "",
            "4. **Kalman gain.** The source's gain L = P⁻Cᵀ(HP⁻Hᵀ + R)⁻¹ mixes two matrices H and "
            "C for one measurement model, and its state update uses the predicted state without "
            "a hat. Here there is one matrix C (9×12, plus the specific-force rows when used): "
            "L = P⁻Cᵀ(CP⁻Cᵀ + R)⁻¹, x̂ ← x̂⁻ + L(y − C x̂⁻), P ← (I − LC)P⁻ (Joseph form). The "
            "NEES of Q4 is what shows the covariance this produces is the filter's actual "
            "error.", "",
            f"   ![NEES]({links['nees']})", "",
            "5. **Gust down-ramp.** The source writes the gust's fall as v_max(t − t1)/(t1 − t2), "
            "which starts at 0 at t1, reaches −v_max at t2 and then jumps back to 0. Here it "
            "ramps back from v_max to 0 as v_max(t2 − t)/(t2 − t1).", "",
            f"   ![gust ramp]({FIGURE_FOLDER}/{gust.name})", "")


def _default_order() -> list[str]:
    """Every shipped scenario, the studies' order first."""
    studies = ["hover", "free_fall", "yaw_spin", "linear_vs_nonlinear", "mission",
               "mission_noisy"]
    names = scenario_names()
    return [n for n in studies if n in names] + [n for n in names if n not in studies]


def write_report(out: Path, *, seed: int = 0, quick: bool = False) -> Path:
    """Fly the studies through the graph and write ``out/report.md`` with ``out/figures/``.

    Parameters
    ----------
    out : Path
        Output folder (created if missing; files in it are replaced).
    seed : int
        Run seed of every flight.
    quick : bool
        Every run shortened to a few seconds, the ``seed``-profile table skipped
        (every section and figure is still written).

    Returns
    -------
    Path
        The ``report.md`` written.
    """
    from .core.params import load_run_parameters  # noqa: PLC0415
    from .core.wind import WindParams  # noqa: PLC0415

    started = time.perf_counter()
    out = Path(out)
    doc = _Document(out)
    data: dict[str, Any] = {"seed": seed, "quick": quick}

    def log(line: str) -> None:
        print(f"quad-ros report: {line}", file=sys.stderr, flush=True)

    with tempfile.TemporaryDirectory(prefix="quad_ros_report_") as scratch:
        runner = Runner(Path(scratch), seed, quick, log)
        flights: dict[str, Flight] = {}
        for name in _default_order():
            flights[name] = runner.fly(name)
        large = runner.fly("linear_vs_nonlinear",
                           label=f"linear_vs_nonlinear, γ1 + {LARGE_ERROR:g}",
                           change=_set("/**/controller", "open_loop_offset",
                                       [LARGE_ERROR, 0.0, 0.0, 0.0]))
        placed = runner.fly("mission", label="mission, pole placement",
                            change=_set("/**/controller", "method", "place"))
        ekf = runner.fly("mission_noisy", label="mission_noisy, EKF",
                         change=_set("/**/estimator", "filter", "ekf"))
        seed_flights = [] if quick else [runner.fly(name, profile="seed")
                                         for name in _default_order()]
    runs_wall = time.perf_counter() - started
    noisy = flights["mission_noisy"]
    log("figures and tables")

    _q1(doc, flights["hover"], flights["free_fall"], flights["yaw_spin"], data)
    _q2(doc, flights["linear_vs_nonlinear"], large, flights["hover"], data)
    links = {"operating_point": f"{FIGURE_FOLDER}/q2_operating_point.png"}
    _q3(doc, flights["mission"], placed, data)
    links["nees"] = _q4(doc, noisy, load_run_parameters("mission_noisy", "seed"), data)
    costs = filter_costs_isolated(noisy.vehicle, node_parameters(noisy.plan.sections, "estimator"),
                         noisy.plan.control_period_s, quick)
    _filters(doc, noisy, ekf, costs, data)

    default_rows = [*flights.values(), large, placed, ekf]
    doc.add("## Every scenario's metrics", "",
            "The figures of each run's `metrics.json`, measured from the recorded messages "
            "(tracking against the reference's setpoint; estimation against ground truth; NEES "
            "over all 12 states with the block-diagonal covariance the Odometry carries; "
            "saturation: share of rotor commands at a limit; real-time factor: sim time over "
            "wall time of the graph run, in one process). For the open-loop runs (hover, free "
            "fall, yaw spin, linear against nonlinear) the reference is a hover setpoint, so "
            "their tracking figures only say how far they went.", "",
            "### `default` profile", "", *metrics_table(default_rows),
            "### `seed` profile", "",
            "The source's own choices: control period 0.1 s and zero-mean unit-variance noise on "
            "every measured channel (GPS 1 m, orientation 1 rad, specific force 1 m/s², rates "
            "1 rad/s), each sensor sampled once per control period.", "")
    if seed_flights:
        doc.add(*metrics_table(seed_flights))
        seeded = {f.label: f.metrics for f in seed_flights}
        if "mission_noisy" in seeded:
            m, d = seeded["mission_noisy"], noisy.metrics
            doc.add(f"On this profile `mission_noisy` tracks with an RMSE of "
                    f"{_fmt(m['tracking_rmse_m'], '{:.2f}')} m ({_fmt(d['tracking_rmse_m'])} m on "
                    f"`default`), its estimate is off by "
                    f"{_fmt(m['estimation_rmse_m'], '{:.2f}')} m "
                    f"RMS ({_fmt(d['estimation_rmse_m'])} m), and the rotor commands sit at a "
                    f"limit {_fmt(m['input_saturation_pct'], '{:.0f}')} % of the time.", "")
    else:
        doc.add("*Skipped in quick mode.*", "")
    vehicle = noisy.vehicle
    _corrections(doc, links, vehicle,
                 WindParams.from_params(node_parameters(noisy.plan.sections, "plant")))

    total = time.perf_counter() - started
    data.update(wall_time_s=total, runs_wall_time_s=runs_wall, runs=runner.count,
                metrics={"default": [f.metrics for f in default_rows],
                         "seed": [f.metrics for f in seed_flights]})
    duration = ("every run shortened to at most "
                f"{QUICK_DURATION_S:g} s of sim time (quick mode)" if quick
                else "every run at its full duration")
    header = [
        "# quad_ros: the four studies, reproduced", "",
        "The four studies (Q1–Q4) of the course report this project starts from, run again "
        f"through the ROS 2 node graph in lockstep sim time: {runner.count} runs, seed {seed}, "
        f"{duration}, generated by `quad-ros report` in {total:.0f} s of wall time. Every "
        "number and figure below comes from the messages the runs recorded, unless it says "
        "*offline*, computed with the numerical core from the same parameter files.", "",
        "Contents: [Q1](#q1-the-nonlinear-model-hover-free-fall-yaw-spin) · "
        "[Q2](#q2-linearisation-at-hover-linear-against-nonlinear) · "
        "[Q3](#q3-discrete-full-state-feedback-on-ground-truth) · "
        "[Q4](#q4-noisy-partial-measurements-wind-kalman-filter) · "
        "[EKF against KF](#ekf-against-the-linear-kalman-filter) · "
        "[metrics](#every-scenarios-metrics) · "
        "[corrections](#what-the-source-got-wrong-and-what-this-does)", "",
        "## Headline: every scenario, `default` profile", "", *metrics_table(default_rows),
    ]
    footer = ["## Reproduce", "",
              f"    quad-ros report --out DIR --seed {seed}{' --quick' if quick else ''}", "",
              "or any single run, e.g. `quad-ros run mission_noisy --seed "
              f"{seed}` (add `--profile seed` for the source's choices). The numbers of this "
              "report are also in `report.json` next to it.", ""]
    path = out / REPORT_FILE
    path.write_text("\n".join(header + doc.lines + footer))
    (out / "report.json").write_text(json.dumps(data, indent=2, default=_json_default) + "\n")
    log(f"wrote {path} in {total:.0f} s")
    return path


def _json_default(value: Any) -> Any:
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"not JSON serialisable: {type(value).__name__}")


# --- command line -----------------------------------------------------------------------


def add_report_arguments(parser: argparse.ArgumentParser) -> argparse.ArgumentParser:
    """Options of ``quad-ros report``."""
    parser.add_argument("--out", default="report",
                        help="output folder for report.md and figures/ (default: report)")
    parser.add_argument("--seed", type=int, default=0, help="run seed of every flight (default 0)")
    parser.add_argument("--quick", action="store_true",
                        help="shorten every run to a few seconds and skip the seed-profile table")
    return parser


def cli_report(args: argparse.Namespace) -> int:
    """``quad-ros report``: write the report; print where."""
    if args.seed < 0:
        raise ParameterError(f"--seed must be >= 0, got {args.seed}")
    path = write_report(Path(args.out), seed=args.seed, quick=args.quick)
    print(f"wrote {path}")
    return 0
