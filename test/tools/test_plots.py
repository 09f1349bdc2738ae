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

"""Tests of the run figures: file set, valid non-blank PNGs, ±3σ band, drawn limits."""

from __future__ import annotations

import struct
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import pytest
from matplotlib.collections import PolyCollection
from matplotlib.image import imread

from quad_ros.run import plots
from quad_ros.core.metrics.flight import TRACKING_BAND_M
from quad_ros.core.vehicle.params import VehicleParams

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: A ~100 s mission at 100 Hz, so the drawing is decimated.
SAMPLES = 10_001


@dataclass
class Flight:
    """The attributes of ``SimulationResult`` the figures read."""

    scenario: str
    seed: int
    time_s: np.ndarray
    state: np.ndarray
    reference: np.ndarray
    gamma: np.ndarray
    wind_mps: np.ndarray
    estimate: np.ndarray | None
    covariance: np.ndarray | None
    vehicle: VehicleParams


def random_covariances(rng: np.random.Generator, count: int, size: int = 12) -> np.ndarray:
    """``count`` symmetric positive-definite matrices."""
    factors = rng.normal(scale=0.1, size=(count, size, size))
    return factors @ np.swapaxes(factors, 1, 2) + 1e-4 * np.eye(size)


def synthetic_flight(samples: int = SAMPLES, estimator: bool = True) -> Flight:
    """A climbing circle flown with a small error, noisy inputs, a gust and a filter."""
    rng = np.random.default_rng(7)
    vehicle = VehicleParams()
    t = np.linspace(0.0, 100.0, samples)
    reference = np.zeros((samples, 12))
    reference[:, 0:3] = np.column_stack([2.5 * np.cos(0.1 * t), 2.5 * np.sin(0.1 * t), 0.05 * t])
    reference[:, 3:6] = np.gradient(reference[:, 0:3], t, axis=0)
    state = reference + rng.normal(scale=0.05, size=reference.shape)
    state[:, 8] = np.mod(0.3 * t, 2 * np.pi) - np.pi
    gamma = np.clip(vehicle.hover_gamma + rng.normal(scale=0.2, size=(samples, 4)),
                    vehicle.gamma_min, vehicle.gamma_max)
    wind = np.column_stack([np.interp(t, [20, 30, 40], [0, 1.0, 0]),
                            np.interp(t, [20, 30, 40], [0, 0.5, 0]), np.zeros(samples)])
    estimate = covariance = None
    if estimator:
        estimate = state + rng.normal(scale=0.1, size=state.shape)
        covariance = np.broadcast_to(random_covariances(rng, 1)[0], (samples, 12, 12))
    return Flight("mission_noisy", 3, t, state, reference, gamma, wind, estimate, covariance,
                  vehicle)


def png_size(path: Path) -> tuple[int, int]:
    """Width and height from the IHDR chunk; fails on anything but a PNG."""
    data = path.read_bytes()
    assert data[:8] == PNG_SIGNATURE, f"{path.name} is not a PNG"
    assert data[12:16] == b"IHDR"
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def with_estimator(tmp_path_factory) -> tuple[Path, list[Path]]:
    folder = tmp_path_factory.mktemp("run") / "plots"
    return folder, plots.write_plots(synthetic_flight(), folder)


@pytest.fixture(scope="module")
def without_estimator(tmp_path_factory) -> tuple[Path, list[Path]]:
    folder = tmp_path_factory.mktemp("run") / "nested" / "plots"
    return folder, plots.write_plots(synthetic_flight(2_000, estimator=False), folder)


# --- names and files ----------------------------------------------------------------


def test_figure_names():
    assert plots.figure_names(False) == ["trajectory_3d.png", "errors.png", "inputs.png",
                                         "wind.png", "states.png"]
    assert plots.figure_names(True) == ["trajectory_3d.png", "errors.png", "inputs.png",
                                        "estimate.png", "wind.png", "states.png"]


@pytest.mark.parametrize("run, has_estimator",
                         [("with_estimator", True), ("without_estimator", False)])
def test_writes_exactly_the_named_figures(run, has_estimator, request):
    folder, written = request.getfixturevalue(run)
    names = plots.figure_names(has_estimator)
    assert written == [folder / name for name in names]
    assert sorted(p.name for p in folder.iterdir()) == sorted(names)


@pytest.mark.parametrize("run", ["with_estimator", "without_estimator"])
def test_figures_are_valid_readable_pngs(run, request):
    _, written = request.getfixturevalue(run)
    for path in written:
        width, height = png_size(path)
        assert 700 <= width <= 2500 and 400 <= height <= 2000, (path.name, width, height)
        assert path.stat().st_size > 20_000, path.name
        pixels = imread(path)[..., :3]
        drawn = np.mean(np.any(pixels < 0.9, axis=-1))
        assert 0.02 < drawn < 0.8, f"{path.name}: {drawn:.1%} of the pixels are drawn"


def test_write_plots_accepts_a_simulation_result(tmp_path):
    simulation = pytest.importorskip("quad_ros.core.closed_loop")
    flight = synthetic_flight(300)
    result = simulation.SimulationResult(
        scenario="hover", seed=0, time_s=flight.time_s, state=flight.state,
        reference=flight.reference, gamma=flight.gamma, wind_mps=flight.wind_mps,
        estimate=None, covariance=None, vehicle=flight.vehicle,
        landing_target_m=np.zeros(3))
    written = plots.write_plots(result, tmp_path)
    assert [p.name for p in written] == plots.figure_names(False)


# --- the ±3σ band -------------------------------------------------------------------


def test_sigma_band_is_three_standard_deviations():
    rng = np.random.default_rng(1)
    estimate = rng.normal(size=(50, 12))
    covariance = random_covariances(rng, 50)
    for index in (0, 4, 11):
        lower, upper = plots.sigma_band(estimate, covariance, index)
        sigma = np.sqrt(covariance[:, index, index])
        np.testing.assert_allclose(lower, estimate[:, index] - 3.0 * sigma)
        np.testing.assert_allclose(upper, estimate[:, index] + 3.0 * sigma)
    lower, upper = plots.sigma_band(estimate, covariance, 2, k=1.0)
    np.testing.assert_allclose(upper - lower, 2.0 * np.sqrt(covariance[:, 2, 2]))


def test_sigma_band_treats_negative_round_off_as_zero():
    covariance = np.zeros((3, 12, 12))
    covariance[:, 5, 5] = [-1e-18, 0.0, 4.0]
    lower, upper = plots.sigma_band(np.ones((3, 12)), covariance, 5)
    np.testing.assert_allclose(lower, [1.0, 1.0, -5.0])
    np.testing.assert_allclose(upper, [1.0, 1.0, 7.0])


@pytest.mark.parametrize("estimate, covariance, index, k", [
    (np.zeros((4, 12)), np.zeros((4, 12)), 0, 3.0),
    (np.zeros((4, 12)), np.zeros((5, 12, 12)), 0, 3.0),
    (np.zeros((4, 12)), np.zeros((4, 12, 12)), 12, 3.0),
    (np.zeros((4, 12)), np.zeros((4, 12, 12)), -1, 3.0),
    (np.zeros((4, 12)), np.zeros((4, 12, 12)), 0, -1.0),
])
def test_sigma_band_rejects_bad_input(estimate, covariance, index, k):
    with pytest.raises(ValueError):
        plots.sigma_band(estimate, covariance, index, k)


def test_estimate_figure_draws_the_band_of_each_position_and_velocity():
    flight = synthetic_flight(400)
    fig = plots.estimate_figure(flight)
    axes = [ax for ax in fig.axes if ax.get_ylabel()]
    assert len(axes) == 6
    for ax, index in zip(axes, [0, 3, 1, 4, 2, 5]):
        assert ax.get_ylabel().startswith(("p_", "v_"))
        bands = [c for c in ax.collections if isinstance(c, PolyCollection)]
        assert len(bands) == 1
        lower, upper = plots.sigma_band(flight.estimate, flight.covariance, index)
        vertices = bands[0].get_paths()[0].vertices[:, 1]
        np.testing.assert_allclose([vertices.min(), vertices.max()],
                                   [lower.min(), upper.max()])


# --- what the other figures draw ----------------------------------------------------


def horizontal_levels(ax) -> set[float]:
    """y values of the horizontal lines on an axis."""
    return {round(float(line.get_ydata()[0]), 9) for line in ax.get_lines()
            if len(set(np.asarray(line.get_ydata(), dtype=float))) == 1}


def test_errors_figure_shows_the_band_and_the_error_norm():
    flight = synthetic_flight(500)
    top = plots.errors_figure(flight).axes[0]
    assert TRACKING_BAND_M in horizontal_levels(top)
    norm = np.linalg.norm(flight.state[:, 0:3] - flight.reference[:, 0:3], axis=1)
    np.testing.assert_allclose(top.get_lines()[0].get_ydata(), norm)
    assert "m]" in top.get_ylabel()


def test_inputs_figure_shows_limits_and_hover_on_each_rotor():
    flight = synthetic_flight(500)
    vehicle = replace(flight.vehicle, gamma_min=0.1, gamma_max=2.0)
    fig = plots.inputs_figure(replace(flight, vehicle=vehicle))
    assert len(fig.axes) == 4
    expected = {vehicle.gamma_min, vehicle.gamma_max, round(vehicle.hover_gamma, 9)}
    for ax, rotor in zip(fig.axes, range(4)):
        assert expected <= horizontal_levels(ax)
        np.testing.assert_allclose(ax.get_lines()[0].get_ydata(), flight.gamma[:, rotor])


def test_trajectory_axes_share_one_scale_and_are_never_flat():
    flight = synthetic_flight(500)
    ax = plots.trajectory_figure(flight).axes[0]
    spans = [np.ptp(lim) for lim in (ax.get_xlim(), ax.get_ylim(), ax.get_zlim())]
    np.testing.assert_allclose(spans, spans[0])
    assert spans[0] >= np.ptp(flight.reference[:, 0:3], axis=0).max()
    hovering = replace(flight, state=np.zeros_like(flight.state),
                       reference=np.zeros_like(flight.reference), estimate=None)
    ax = plots.trajectory_figure(hovering).axes[0]
    assert np.ptp(ax.get_zlim()) >= 1.0


def test_states_figure_unwraps_yaw():
    flight = synthetic_flight(2_000)
    angles = plots.states_figure(flight).axes[1]
    yaw = angles.get_lines()[2].get_ydata()
    assert np.all(np.diff(yaw) > 0)
    assert yaw[-1] - yaw[0] > 360.0


def test_long_series_are_decimated_but_keep_both_ends():
    index = plots._draw_index(SAMPLES)
    assert len(index) <= plots.MAX_POINTS + 1
    assert index[0] == 0 and index[-1] == SAMPLES - 1
    assert np.all(np.diff(index) > 0)
    np.testing.assert_array_equal(plots._draw_index(10), np.arange(10))
    assert len(plots._draw_index(0)) == 0
