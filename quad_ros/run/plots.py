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

"""PNG figures of a run, written to ``plots/`` (docs/interface.md, "Outputs").

:func:`write_plots` takes any object with the attributes of
:class:`quad_ros.core.closed_loop.SimulationResult` (see :class:`FlightRecord`),
so the same figures serve the no-ROS closed loop and a run rebuilt from a bag.

Figures are drawn on :class:`matplotlib.figure.Figure` objects attached to the
Agg canvas: no display is needed, and the process-wide pyplot backend and its
figure registry are left alone (safe from any thread, no figure leaks).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any, Protocol, Sequence

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from quad_ros.core.metrics.flight import TRACKING_BAND_M

#: Resolution of the written PNGs, dots per inch.
DPI = 110
#: Most samples drawn per line. A ~100 s mission at 100 Hz has ~10 000
#: samples; longer series are decimated by a fixed stride for drawing only
#: (the metrics use every sample). Agg draws this many points in milliseconds.
MAX_POINTS = 4000

AXES = ("x", "y", "z")
AXIS_COLOURS = ("tab:red", "tab:green", "tab:blue")
ROTOR_COLOURS = ("tab:blue", "tab:orange", "tab:green", "tab:purple")

_TRAJECTORY = "trajectory_3d.png"
_ERRORS = "errors.png"
_INPUTS = "inputs.png"
_ESTIMATE = "estimate.png"
_WIND = "wind.png"
_STATES = "states.png"


class FlightRecord(Protocol):
    """What the figures read: the attributes of ``SimulationResult`` they use."""

    scenario: str
    seed: int
    time_s: np.ndarray
    state: np.ndarray
    reference: np.ndarray
    gamma: np.ndarray
    wind_mps: np.ndarray
    estimate: np.ndarray | None
    covariance: np.ndarray | None
    vehicle: Any


# --- public API ---------------------------------------------------------------------


def figure_names(has_estimator: bool) -> list[str]:
    """File names :func:`write_plots` writes, in order.

    Parameters
    ----------
    has_estimator : bool
        Whether the run has an estimate (adds ``estimate.png``).

    Returns
    -------
    list of str
    """
    names = [_TRAJECTORY, _ERRORS, _INPUTS]
    if has_estimator:
        names.append(_ESTIMATE)
    return names + [_WIND, _STATES]


def sigma_band(estimate: np.ndarray, covariance: np.ndarray, index: int,
               k: float = 3.0) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper edges ``x̂_i ∓ k·sqrt(P_ii)`` of a state's confidence band.

    Parameters
    ----------
    estimate : (N, n) array
        Estimated states.
    covariance : (N, n, n) array
        Their covariances. Slightly negative diagonal round-off counts as 0.
    index : int
        State index, ``0 <= index < n``.
    k : float, default 3.0
        Width of the band in standard deviations, ``k >= 0``.

    Returns
    -------
    lower, upper : (N,) arrays

    Raises
    ------
    ValueError
        On inconsistent shapes, an index out of range or a negative ``k``.
    """
    estimate = np.asarray(estimate, dtype=float)
    covariance = np.asarray(covariance, dtype=float)
    if estimate.ndim != 2 or covariance.shape != estimate.shape + estimate.shape[1:]:
        raise ValueError(f"covariance of shape {covariance.shape} does not match an "
                         f"estimate of shape {estimate.shape}: expected (N, n, n) with (N, n)")
    if not 0 <= index < estimate.shape[1]:
        raise ValueError(f"index {index} out of range for {estimate.shape[1]} states")
    if not k >= 0:
        raise ValueError(f"k = {k} must be >= 0")
    sigma = np.sqrt(np.clip(covariance[:, index, index], 0.0, None))
    return estimate[:, index] - k * sigma, estimate[:, index] + k * sigma


def write_plots(result: FlightRecord, folder: Path) -> list[Path]:
    """Write every figure of a run as PNG into ``folder`` (created if missing).

    Parameters
    ----------
    result : SimulationResult or any object with the attributes of :class:`FlightRecord`
    folder : Path
        Output folder, normally ``<run>/plots``.

    Returns
    -------
    list of Path
        The files written, in the order of :func:`figure_names`.
    """
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    has_estimator = result.estimate is not None
    drawers = {
        _TRAJECTORY: trajectory_figure, _ERRORS: errors_figure, _INPUTS: inputs_figure,
        _ESTIMATE: estimate_figure, _WIND: wind_figure, _STATES: states_figure,
    }
    written = []
    for name in figure_names(has_estimator):
        path = folder / name
        _save(drawers[name](result), path)
        written.append(path)
    return written


# --- figures ------------------------------------------------------------------------


def trajectory_figure(result: FlightRecord) -> Figure:
    """Reference and flown path (and the estimate) in 3D, equal axis scaling."""
    fig = new_figure((8.5, 7.5))
    ax = fig.add_subplot(projection="3d")
    i = _draw_index(len(result.time_s))
    ref, flown = result.reference[i, 0:3], result.state[i, 0:3]
    ax.plot(*ref.T, "--", color="0.35", lw=1.4, label="reference")
    ax.plot(*flown.T, color="tab:blue", lw=1.6, label="flown (truth)")
    if result.estimate is not None:
        ax.plot(*result.estimate[i, 0:3].T, color="tab:orange", lw=0.7, alpha=0.7,
                label="estimate")
    ax.scatter(*flown[0], color="tab:green", marker="o", s=60, depthshade=False, label="start")
    ax.scatter(*flown[-1], color="tab:red", marker="X", s=80, depthshade=False, label="end")
    equal_aspect_3d(ax, np.vstack([ref, flown]))
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.set_zlabel("z (up) [m]")
    ax.legend(loc="upper left")
    ax.set_title(figure_title(result, "path in 3D (world ENU)"))
    return fig


def errors_figure(result: FlightRecord) -> Figure:
    """Tracking error norm with the 0.15 m band, and the per-axis errors."""
    fig, (top, bottom) = stacked_axes(2, (10, 7))
    t, i = result.time_s, _draw_index(len(result.time_s))
    error = result.state[:, 0:3] - result.reference[:, 0:3]
    norm = np.linalg.norm(error, axis=1)
    rmse = float(np.sqrt(np.mean(norm ** 2)))
    top.plot(t[i], norm[i], color="black", lw=1.0, label="|p − p_ref|")
    top.axhline(TRACKING_BAND_M, color="tab:red", ls="--", lw=1.2,
                label=f"{TRACKING_BAND_M} m band")
    top.set_ylabel("tracking error [m]")
    top.set_ylim(bottom=0.0)
    top.set_title(f"RMSE {rmse:.3f} m, max {norm.max():.3f} m, "
                  f"{100 * np.mean(norm <= TRACKING_BAND_M):.1f} % within band")
    for axis in range(3):
        bottom.plot(t[i], error[i, axis], color=AXIS_COLOURS[axis], lw=0.9,
                    label=f"{AXES[axis]} − {AXES[axis]}_ref")
    bottom.axhline(0.0, color="0.5", lw=0.6)
    bottom.set_ylabel("per-axis error [m]")
    bottom.set_xlabel("time [s]")
    finish_figure(fig, [top, bottom], figure_title(result, "tracking error"))
    return fig


def inputs_figure(result: FlightRecord) -> Figure:
    """The four rotor commands, one row each, with their limits and the hover value."""
    fig, rows = stacked_axes(4, (10, 8.5))
    t, i, vehicle = result.time_s, _draw_index(len(result.time_s)), result.vehicle
    span = vehicle.gamma_max - vehicle.gamma_min
    for rotor, ax in enumerate(rows):
        ax.plot(t[i], result.gamma[i, rotor], color=ROTOR_COLOURS[rotor], lw=0.8)
        ax.axhline(vehicle.gamma_max, color="tab:red", ls="--", lw=1.1,
                   label=f"limits [{vehicle.gamma_min:g}, {vehicle.gamma_max:g}]")
        ax.axhline(vehicle.gamma_min, color="tab:red", ls="--", lw=1.1)
        ax.axhline(vehicle.hover_gamma, color="black", ls=":", lw=1.2,
                   label=f"hover mg/(4k) = {vehicle.hover_gamma:.3f}")
        ax.set_ylim(vehicle.gamma_min - 0.08 * span, vehicle.gamma_max + 0.08 * span)
        ax.set_ylabel(f"γ{rotor + 1} [rad²/s²]")
    rows[-1].set_xlabel("time [s]")
    title = figure_title(result, "rotor commands γ = ω² (squared rotor speeds)")
    finish_figure(fig, rows, title, legend_columns=2, legend_axes=rows[:1],
            legend_location="lower right")
    return fig


def estimate_figure(result: FlightRecord) -> Figure:
    """Truth against estimate with the ±3σ band: position (left) and velocity (right)."""
    fig = new_figure((12, 9))
    grid = fig.subplots(3, 2, sharex=True, squeeze=False)
    for column, (offset, quantity, unit) in enumerate(((0, "p", "m"), (3, "v", "m/s"))):
        for axis in range(3):
            _draw_estimate(grid[axis, column], result, offset + axis,
                           f"{quantity}_{AXES[axis]} [{unit}]")
    for ax in grid[-1]:
        ax.set_xlabel("time [s]")
    grid[0, 0].set_title("position")
    grid[0, 1].set_title("velocity (never measured)")
    finish_figure(fig, list(grid.flat), figure_title(result, "estimate against truth, ±3σ band"),
            legend_axes=[grid[0, 0]])
    return fig


def wind_figure(result: FlightRecord) -> Figure:
    """The true wind velocity components, world frame."""
    fig, (ax,) = stacked_axes(1, (10, 4.5))
    t, i = result.time_s, _draw_index(len(result.time_s))
    wind = np.asarray(result.wind_mps)
    for axis in range(3):
        ax.plot(t[i], wind[i, axis], color=AXIS_COLOURS[axis], lw=0.9, label=f"v_wind,{AXES[axis]}")
    ax.axhline(0.0, color="0.5", lw=0.6)
    ax.set_ylabel("wind velocity [m/s]")
    ax.set_xlabel("time [s]")
    calm = " (no wind)" if not np.any(wind) else ""
    finish_figure(fig, [ax], figure_title(result, "wind velocity, world ENU" + calm))
    return fig


def states_figure(result: FlightRecord) -> Figure:
    """Position (with its reference), Euler angles and body rates against time."""
    fig, (pos, angles, rates) = stacked_axes(3, (10, 9))
    t, i = result.time_s, _draw_index(len(result.time_s))
    state = np.asarray(result.state)
    euler = np.degrees(state[:, 6:9])
    euler[:, 2] = np.degrees(np.unwrap(state[:, 8]))
    for axis in range(3):
        colour = AXIS_COLOURS[axis]
        pos.plot(t[i], state[i, axis], color=colour, lw=1.1, label=AXES[axis])
        pos.plot(t[i], result.reference[i, axis], color=colour, ls="--", lw=0.9, alpha=0.7,
                 label=f"{AXES[axis]}_ref")
        rates.plot(t[i], np.degrees(state[i, 9 + axis]), color=colour, lw=0.9,
                   label=f"ω_{AXES[axis]}")
    for axis, name in enumerate(("roll φ", "pitch θ", "yaw ψ (unwrapped)")):
        angles.plot(t[i], euler[i, axis], color=AXIS_COLOURS[axis], lw=0.9, label=name)
    pos.set_ylabel("position [m]")
    angles.set_ylabel("Euler angle, ZYX [deg]")
    rates.set_ylabel("body rate [deg/s]")
    rates.set_xlabel("time [s]")
    finish_figure(fig, [pos, angles, rates], figure_title(result, "states"), legend_columns=2)
    return fig


# --- drawing pieces -----------------------------------------------------------------


def _draw_estimate(ax, result: FlightRecord, index: int, label: str) -> None:
    """One state: truth, estimate and (with a covariance) the ±3σ band."""
    t, i = result.time_s, _draw_index(len(result.time_s))
    if result.covariance is not None:
        lower, upper = sigma_band(result.estimate, result.covariance, index)
        ax.fill_between(t[i], lower[i], upper[i], color="tab:orange", alpha=0.25, lw=0,
                        label="estimate ±3σ")
    ax.plot(t[i], result.estimate[i, index], color="tab:orange", lw=0.7, label="estimate")
    ax.plot(t[i], result.state[i, index], color="black", lw=1.2, label="truth")
    ax.set_ylabel(label)


def _draw_index(n: int, max_points: int = MAX_POINTS) -> np.ndarray:
    """Indices of the samples to draw: a fixed stride, always keeping the last sample."""
    step = max(1, -(-n // max_points))
    index = np.arange(0, n, step)
    if n and index[-1] != n - 1:
        index = np.append(index, n - 1)
    return index


def equal_aspect_3d(ax, points: np.ndarray, min_half_span_m: float = 0.5) -> None:
    """Same scale on the three axes: a cube around the points, at least 1 m wide."""
    finite = points[np.all(np.isfinite(points), axis=1)]
    if len(finite) == 0:
        finite = np.zeros((1, 3))
    low, high = finite.min(axis=0), finite.max(axis=0)
    centre = (low + high) / 2.0
    half = max(float(np.max(high - low)) / 2.0, min_half_span_m) * 1.05
    ax.set_xlim(centre[0] - half, centre[0] + half)
    ax.set_ylim(centre[1] - half, centre[1] + half)
    ax.set_zlim(centre[2] - half, centre[2] + half)
    ax.set_box_aspect((1.0, 1.0, 1.0))


def new_figure(size: tuple[float, float]) -> Figure:
    """A figure on the Agg canvas with constrained (tight) layout."""
    fig = Figure(figsize=size, dpi=DPI, layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def stacked_axes(count: int, size: tuple[float, float]) -> tuple[Figure, Sequence]:
    """A figure with ``count`` stacked axes sharing the time axis."""
    fig = new_figure(size)
    axes = fig.subplots(count, 1, sharex=True, squeeze=False)[:, 0]
    return fig, list(axes)


def finish_figure(fig: Figure, axes: Sequence, title: str, legend_columns: int = 1,
                  legend_axes: Sequence | None = None, legend_location: str = "best") -> None:
    """Grid on every axis, legends, and the figure title."""
    for ax in axes:
        ax.grid(True, alpha=0.3)
    for ax in axes if legend_axes is None else legend_axes:
        ax.legend(loc=legend_location, fontsize="small", ncols=legend_columns)
    fig.suptitle(title)


def figure_title(result: FlightRecord, what: str) -> str:
    """Figure title naming the scenario and the seed."""
    return f"{result.scenario} (seed {result.seed}): {what}"


def _save(fig: Figure, path: Path) -> None:
    """Write one figure as PNG."""
    fig.savefig(path, dpi=DPI, format="png")
