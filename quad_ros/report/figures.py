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

"""The report's own figures: those :mod:`quad_ros.run.plots` (a run's figures) has none of.

Analytic overlays (free fall, yaw spin), Q1 in 3D with body axes, linear
against nonlinear and their divergence, the source's operating point, the
closed-loop eigenvalues, the NEES against its bands, and the source's wind
and gust formulas against the corrected ones. Each function returns a
matplotlib ``Figure``; :class:`~quad_ros.report.document.Document` saves it.
"""

from __future__ import annotations

from typing import Any, Sequence

import numpy as np

from quad_ros.core.metrics.flight import NeesConsistency
from quad_ros.core.vehicle.frames import rotation_matrix
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.core.vehicle.wind import gradient_fraction
from quad_ros.report.linear_models import model_gap
from quad_ros.report.runs import Flight
from quad_ros.run import plots


def free_fall_figure(result, analytic_m: np.ndarray, valid: np.ndarray):
    """Flown z against the analytic curve, and the error while airborne."""
    fig, (top, bottom) = plots.stacked_axes(2, (10, 7))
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
    plots.finish_figure(fig, [top, bottom], plots.figure_title(
        result, f"free fall against the analytic solution (max error {error.max():.1e} m)"))
    return fig


def yaw_spin_figure(result, psi_ddot: float):
    """ψ against t²/2 (a line of slope ψ̈), the height, and the error to ψ̈t²/2."""
    fig = plots.new_figure((12, 5))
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
    plots.finish_figure(fig, [left, mid, right],
                        plots.figure_title(result, "yaw spin at constant altitude"))
    return fig


def body_frames_figure(results: Sequence[Any], frames: int = 12):
    """Q1 in 3D: each run's path with its body axes drawn at ``frames`` instants."""
    fig = plots.new_figure((15, 5.6))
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
        plots.equal_aspect_3d(ax, np.vstack([p, p + 0.7, p - 0.7]), min_half_span_m=1.0)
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
    fig = plots.new_figure((13, 8.5))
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
    plots.finish_figure(fig, list(grid.flat),
                  "Q2: nonlinear plant (solid) and linear twin at hover (dashed), same commands",
                  legend_columns=3)
    return fig


def divergence_figure(flights: Sequence[Flight]):
    """Distance between the nonlinear and linear states against time, log scale."""
    fig, (top, bottom) = plots.stacked_axes(2, (10, 7))
    colours = ("tab:blue", "tab:red", "tab:green")
    for flight, colour in zip(flights, colours):
        t, nl, lin = flight.result.time_s, flight.result.state, flight.twin
        error = flight.plan.sections["/**/controller"]["open_loop_offset"][0]
        dp, da = model_gap(nl, lin)
        top.semilogy(t[1:], np.maximum(dp[1:], 1e-16), color=colour, lw=1.5,
                     label=f"γ1 + {error:g}")
        bottom.semilogy(t[1:], np.maximum(da[1:], 1e-16), color=colour, lw=1.5,
                        label=f"γ1 + {error:g}")
    top.set_ylabel("|p_nonlinear − p_linear| [m]")
    bottom.set_ylabel("|Θ_nonlinear − Θ_linear| [rad]")
    bottom.set_xlabel("time [s]")
    plots.finish_figure(fig, [top, bottom],
                        "Q2: divergence of the linear model from the nonlinear one")
    return fig


def operating_point_figure(hover, offline: dict[str, Any]):
    """Height under hover inputs: the true hover (graph) against the source's γ = 0 model."""
    fig, (ax,) = plots.stacked_axes(1, (10, 5))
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
    plots.finish_figure(fig, [ax],
                  "hover inputs γ_i = mg/(4k) from rest at 5 m: what each model predicts")
    return fig


def eigenvalue_figure(design_set: dict[str, Any]):
    """Closed-loop eigenvalues of each design in the z-plane: the unit circle and a zoom at 1."""
    fig = plots.new_figure((13, 6))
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
    plots.finish_figure(fig, [whole, zoom], f"Q3: closed-loop eigenvalues of Ad − Bd K at {dt:g} s",
                  legend_axes=[whole])
    return fig


def nees_figure(result, blocks: Sequence[tuple[str, np.ndarray, NeesConsistency]],
                band: tuple[float, float]):
    """Per-sample NEES of each block against time, log scale, with both 95 % χ² bands.

    ``blocks``: (name, NEES series, its :func:`~quad_ros.core.metrics.flight.nees_consistency`);
    ``band``: the one-sample band of their degrees of freedom. Drawn: the samples
    against the one-sample band, a 1 s moving mean, and the time average
    against the band of a mean of the series' effective samples.
    """
    fig, rows = plots.stacked_axes(len(blocks), (10, 3.75 * len(blocks)))
    t = result.time_s
    period = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    window = max(1, int(round(1.0 / period)))
    for ax, (name, values, check) in zip(rows, blocks):
        ax.fill_between(t, band[0], band[1], color="tab:green", alpha=0.15, lw=0,
                        label=f"95 % χ² band of one sample, {check.dof} dof "
                              f"[{band[0]:.2f}, {band[1]:.2f}]")
        ax.fill_between(t, *check.mean_band, color="tab:green", alpha=0.35, lw=0,
                        label=f"95 % band of the time average, N/τ = {check.effective_samples} "
                              f"samples [{check.mean_band[0]:.2f}, {check.mean_band[1]:.2f}]")
        ax.semilogy(t, values, color="0.35", lw=0.5,
                    label=f"NEES per sample ({check.inside_pct:.0f} % inside)")
        kernel = np.ones(window)
        smooth = (np.convolve(values, kernel, mode="same")
                  / np.convolve(np.ones_like(values), kernel, mode="same"))
        ax.semilogy(t, smooth, color="black", lw=1.5, label="1 s moving mean")
        ax.axhline(check.mean, color="tab:red", lw=1.5,
                   label=f"time average {check.mean:.2f} ({check.verdict})")
        ax.axhline(check.dof, color="tab:green", ls="--", lw=1.0, label=f"expected {check.dof}")
        ax.set_ylabel(f"NEES, {name}")
    rows[-1].set_xlabel("time [s]")
    plots.finish_figure(fig, rows, plots.figure_title(result, "NEES of the estimate against truth"),
                  legend_columns=2, legend_location="upper right")
    return fig


def wind_force_figure(vehicle: VehicleParams, wind_mps: float = 1.0):
    """Wind force along x against the vehicle's speed: the source's formula and ½ρC_D A|v_r|v_r."""
    fig, (ax,) = plots.stacked_axes(1, (10, 5))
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
    plots.finish_figure(fig, [ax], f"wind force for a {wind_mps:g} m/s wind (ρ = "
                  f"{vehicle.air_density_kgpm3:g} kg/m³, C_D = {vehicle.drag_coefficient:g}, "
                  f"A = {vehicle.frontal_area_m2:g} m²)")
    return fig


def gust_ramp_figure(wind) -> Any:
    """The gust along x: the source's down-ramp ``(t − t1)/(t1 − t2)`` and the corrected one."""
    p = wind
    fig, (ax,) = plots.stacked_axes(1, (10, 4.5))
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
    plots.finish_figure(fig, [ax], "the gradient (gust) part of the wind, x component")
    return fig
