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

"""The report's sections, each written from its flights: Q1–Q4, EKF against KF, the corrections,
and the many-run tables (the filter configurations, the control laws).

Each function adds its Markdown (and figures) to a
:class:`~quad_ros.report.document.Document` and its numbers to ``data``
(written as ``report.json``). The numbers computed offline come from
:mod:`quad_ros.report`; the NEES and its bands from :mod:`quad_ros.core.metrics`.
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from typing import Any, Sequence

import numpy as np

from quad_ros.core import sensors
from quad_ros.core.control import LAWS
from quad_ros.core.metrics import flight as metrics
from quad_ros.core.metrics.flight import TRACKING_BAND_M
from quad_ros.core.params.descriptions import unit_of
from quad_ros.core.params.files import node_parameters
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.report.analytic import free_fall_analytic, yaw_acceleration, yaw_torque
from quad_ros.report.document import FIGURE_FOLDER, Document, fmt, sci, table
from quad_ros.report.figures import (body_frames_figure, divergence_figure, eigenvalue_figure,
                                     free_fall_figure, gust_ramp_figure, linear_vs_nonlinear_figure,
                                     nees_figure, operating_point_figure, wind_force_figure,
                                     yaw_spin_figure)
from quad_ros.report.linear_models import designs, model_gap, seed_operating_point
from quad_ros.report.runs import Flight
from quad_ros.report.sweeps import (FILTER_CONFIGURATIONS, LAW_SETTING, SETTING, LawComparison,
                                    ends_on_the_ground)
from quad_ros.run import plots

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
#: The large error on γ1 of Q2 (the small one, 0.01, is the scenario's own).
LARGE_ERROR = 0.5
#: The source's control period (its ``c2d(sysa, 0.1, 'zoh')``), s.
SEED_CONTROL_PERIOD_S = 0.1


def landing_cell(value: Any, pattern: str, lands: bool) -> str:
    """A landing error as the tables give it: a dash where the path ends in the air,
    whose ``landing_error_m`` is the distance from its last point, not a landing's."""
    return fmt(value, pattern) if lands else "–"


def in_the_air(names: Sequence[str]) -> list[str]:
    """The note under a table with rows whose path ends in the air (none: no note)."""
    if not names:
        return []
    return [f"Landing error: – where the path ends in the air ({', '.join(names)}): no "
            "landing to measure (report.json keeps `landing_error_m`, the distance from the "
            "path's last point).", ""]


def metrics_table(flights: Sequence[Flight]) -> list[str]:
    """Markdown table of the metrics.json figures of each flight, and the note on the
    landing error of the flights whose path ends in the air."""
    rows, airborne = [], []
    for f in flights:
        lands = ends_on_the_ground(f.plan.sections)
        if not lands:
            airborne.append(f"`{f.label}`")
        rows.append([f"`{f.label}`", *(
            landing_cell(f.metrics.get(key), pattern, lands) if key == "landing_error_m"
            else fmt(f.metrics.get(key), pattern) for key, _, pattern in METRIC_COLUMNS)])
    return (table(["scenario", *(heading for _, heading, _ in METRIC_COLUMNS)], rows)
            + in_the_air(airborne))


def q1(doc: Document, hover: Flight, fall: Flight, spin: Flight, data: dict) -> None:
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
            f"**{sci(drift)} m** and no angle or rate exceeds {sci(tilt)}.", "")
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
    torque = yaw_torque(s.gamma[0], v)
    psi_ddot = yaw_acceleration(s.gamma[0], v)
    psi = np.unwrap(s.state[:, 8])
    psi_error = float(np.max(np.abs(psi - 0.5 * psi_ddot * s.time_s ** 2)))
    z_drift = float(np.max(np.abs(s.state[:, 2] - s.state[0, 2])))
    data.update(yaw_spin_max_error_rad=psi_error, yaw_spin_height_drift_m=z_drift,
                yaw_spin_torque_nm=torque, yaw_spin_acceleration_radps2=psi_ddot)
    g = s.gamma[0]
    doc.add("### Yaw spin at constant altitude", "",
            f"γ1 = γ3 = {g[0]:.3f}, γ2 = γ4 = {g[1]:.3f}: the same total thrust, no roll or "
            f"pitch torque, a yaw torque b(γ1 − γ2 + γ3 − γ4) = {torque:g} N·m "
            f"(b = {v.yaw_torque_coefficient:g} N·m), so ψ̈ = τ_z/I_zz = {psi_ddot:g} rad/s² "
            f"(I_zz = {v.inertia_kgm2[2]:g} kg·m²) and ψ = ψ̈·t²/2. Max |ψ − ψ̈t²/2| = "
            f"**{sci(psi_error)} rad** over {s.time_s[-1]:g} s; the height moves by at most "
            f"{sci(z_drift)} m.", "")
    doc.figure(yaw_spin_figure(s, psi_ddot), "q1_yaw_spin.png",
               "Yaw spin: ψ against t²/2, the height, and the error to the analytic yaw")
    doc.figure(plots.states_figure(s), "q1_yaw_spin_states.png",
               "Yaw spin: position, Euler angles and body rates against time")
    doc.figure(body_frames_figure([hover.result, r, s]), "q1_3d.png",
               "Q1 in 3D: path and body axes of hover, free fall and yaw spin")


def q2(doc: Document, small: Flight, large: Flight, hover: Flight, data: dict) -> str:
    """Q2 section; returns the link of the operating-point figure (cited by the corrections)."""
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
        dp, da = model_gap(nl, lin)
        error = flight.plan.sections["/**/controller"]["open_loop_offset"][0]
        moved_nl = float(np.linalg.norm(nl[-1, 0:3] - nl[0, 0:3]))
        moved_lin = float(np.linalg.norm(lin[-1, 0:3] - lin[0, 0:3]))
        summary[error] = (float(t[-1]), moved_nl, moved_lin, float(dp[-1]), nl[-1], lin[-1])
        data[f"q2_gamma1_plus_{error:g}"] = {
            "distance_nonlinear_m": moved_nl, "distance_linear_m": moved_lin,
            "final_position_gap_m": float(dp[-1]), "final_angle_gap_rad": float(da[-1])}
        rows.append([f"γ1 + {error:g}", f"{t[-1]:g}", f"{moved_nl:.3f}", f"{moved_lin:.3f}",
                     sci(float(dp[-1])), f"{100.0 * dp[-1] / max(moved_nl, 1e-12):.1f}",
                     sci(float(da[-1]))])
    doc.add(*table(["inputs", "time [s]", "distance from start, nonlinear [m]",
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
    return doc.figure(operating_point_figure(hover.result, offline), "q2_operating_point.png",
                      "Height under hover inputs: nonlinear plant, hover linearisation, and the "
                      "source's γ = 0 model (offline)")


def q3(doc: Document, mission: Flight, placed: Flight, data: dict) -> None:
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
            f"The controller node (`controller.law: {controller['law']}`) discretises the hover "
            f"model by zero-order hold at its period ({dt:g} s; the matrix exponential, "
            "`scipy.linalg.expm`), checks reachability and computes K. With `method: lqr` (the "
            "default) K is the discrete LQR gain K = (BdᵀXBd + R)⁻¹BdᵀXAd, X the stabilising "
            "solution of the discrete algebraic Riccati equation from "
            "`scipy.linalg.solve_discrete_are`; the tests check it against python-control's "
            "`control.dlqr` (to 1e-12 at 1, 10 and 100 ms, the ZOH model against "
            "`control.c2d`) and its cost against x₀ᵀXx₀ over a simulated run. With "
            "`method: place` K is python-control's `control.place` on the 12 poles of the YAML. "
            "γ = γ_ff − K(x − r), clamped to the input limits: the feed-forward γ_ff (the "
            "thrust) and the roll and pitch of r fly the setpoint's velocity and acceleration "
            "(`use_feed_forward`; without it γ_ff = γ_hover). The designs below are computed "
            "with the core from the same parameters the node reads (over seeds, against "
            + ", ".join(f"`{LAW_SETTING}: {law}`" for law in LAWS if law != controller["law"])
            + ", in the many-run tables above).", "",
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
    doc.add(*table(["", f"LQR |z| at {dt:g} s", f"pole placement |z| at {dt:g} s"], rows))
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
            f"The course path ({mission_path(mission.plan.sections)}), flown with the "
            "controller reading `ground_truth/odom`:", "")
    doc.add(*metrics_table([mission, placed]))
    doc.figure(plots.trajectory_figure(mission.result), "q3_mission_3d.png",
               "Q3 mission (LQR on ground truth): reference and flown path in 3D")
    doc.figure(plots.errors_figure(mission.result), "q3_mission_errors.png",
               "Q3 mission: tracking error against time")


def mission_path(sections: dict) -> str:
    """The course path of these parameters in words: its legs, from the ``mission.*``
    parameters of the reference."""
    values = node_parameters(sections, "reference")

    def point(key: str) -> str:
        return "(" + ", ".join(f"{v:g}" for v in values[f"mission.{key}"]) + ")"

    axis = np.asarray(values["mission.circle_axis"], dtype=float)
    tilt = abs(axis[2]) / np.linalg.norm(axis)
    plane = "horizontal" if tilt == 1.0 else "vertical" if tilt == 0.0 else "tilted"
    laps = values["mission.circle_laps"]
    return (f"from {point('start_m')} climb to {point('climb_to_m')}, hold "
            f"{values['mission.hold_s']:g} s, {laps:g} lap{'' if laps == 1 else 's'} of a "
            f"{plane} circle of radius {values['mission.circle_radius_m']:g} m, move to "
            f"{point('after_circle_m')}, descend at {values['mission.descent_speed_mps']:g} m/s "
            f"and land at {point('landing_m')}")


#: Units the parameter names' suffixes give beyond :data:`~quad_ros.core.params.descriptions.
#: UNIT_SUFFIXES` (which has no pressure).
EXTRA_UNITS = (("_pa", "Pa"),)


def _unit(name: str) -> str:
    unit = unit_of(name) or next((u for suffix, u in EXTRA_UNITS if name.endswith(suffix)), "")
    return unit.replace("^2", "²")


def sensor_noise(spec, sections: dict) -> tuple[float, str]:
    """A sensor's rate, Hz, and its noise: every ``*sigma*`` field of its parameters,
    as its node reads them from ``sections``."""
    params = spec.params.from_params(node_parameters(sections, spec.name))
    parts = []
    for item in dataclasses.fields(params):
        if "sigma" not in item.name:
            continue
        value = getattr(params, item.name)
        text = ", ".join(f"{v:g}" for v in value) if isinstance(value, tuple) else f"{value:g}"
        what = item.name.split("sigma")[0].strip("_").replace("_", " ")
        parts.append(f"{what + ' ' if what else ''}{text} {_unit(item.name)}".strip())
    return params.rate_hz, ", ".join(parts)


def sensor_table(sections_default: dict, sections_seed: dict | None) -> list[str]:
    """The sensors of the catalog (:data:`quad_ros.core.sensors.NAMES`), one row each:
    what it measures, its rate and noise in each profile, what the estimator of
    ``sections_default`` fuses of it, and its message."""
    estimator = node_parameters(sections_default, "estimator")
    rows = []
    for spec in sensors.specs():
        rate, noise = sensor_noise(spec, sections_default)
        row = [f"`{spec.name}`", spec.summary, f"{rate:g}", noise]
        if sections_seed is not None:
            rate_seed, noise_seed = sensor_noise(spec, sections_seed)
            row += [f"{rate_seed:g}", noise_seed]
        fused = [channel.label if channel.enabled(estimator)
                 else f"{channel.label}: off (`{channel.enabled_by}: false`)"
                 for channel in spec.channels]
        rows.append(row + ["; ".join(fused),
                           f"`{spec.message.replace('/msg/', '/')}` on `{spec.topic}`"])
    headings = ["sensor", "measures", "rate [Hz]", "noise σ"]
    if sections_seed is not None:
        headings += ["rate, `seed` [Hz]", "σ, `seed`"]
    headings += ["fused by the estimator", "message"]
    return table(headings, rows, align="l" * len(headings))


def q4(doc: Document, noisy: Flight, seed_sections: dict, data: dict) -> str:
    """Q4 section; returns the link of the NEES figure (cited by the corrections)."""
    r = noisy.result
    wind = node_parameters(noisy.plan.sections, "plant")
    doc.add("## Q4: noisy partial measurements, wind, Kalman filter", "",
            "The controller now reads `estimate/odom`: a linear Kalman filter (filterpy's "
            "equations, with filterpy as the tests' reference) on the ZOH hover model, with "
            "the 9×12 C of the source (position, attitude, rates) and the IMU's specific "
            "force as a fourth, optional update. Each sensor is its own node with its own "
            "rate, noise and seed. The sensors of the catalog, with their rates and noise in "
            "the `default` profile (this section's runs) and the `seed` profile, from the YAML "
            "files, and what this section's estimator fuses of each:", "")
    doc.add(*sensor_table(noisy.plan.sections, seed_sections),
            "The velocity ṗ is not measured: it comes out of the filter.", "")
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
            f"Position estimation RMSE **{fmt(noisy.metrics['estimation_rmse_m'])} m** "
            f"(GPS σ {node_parameters(noisy.plan.sections, 'gps')['sigma_m'][0]:g} m per axis); "
            "the velocity is never measured and comes out of the filter with an RMSE of "
            f"**{fmt(noisy.metrics['velocity_estimation_rmse_mps'])} m/s**.", "")
    doc.figure(plots.estimate_figure(r), "q4_estimate.png",
               "Estimate against truth with the ±3σ band: position and (unmeasured) velocity")
    period_s = noisy.plan.control_period_s
    blocks = {"pose": ("pose (p, Θ)", metrics.POSE_INDEX),
              "twist": ("twist (ṗ, ω)", metrics.TWIST_INDEX),
              "all_12": ("all 12, block-diagonal P (`estimation_nees_mean` of metrics.json)",
                         np.arange(metrics.STATE_DOF))}
    series = {key: metrics.nees_series(r.state, r.estimate, r.covariance, index)
              for key, (_, index) in blocks.items()}
    checks = {key: metrics.nees_consistency(series[key], len(index))
              for key, (_, index) in blocks.items()}
    band = metrics.nees_band(6)
    data["nees"] = {"pose_mean": checks["pose"].mean, "twist_mean": checks["twist"].mean,
                    "pose_inside_pct": checks["pose"].inside_pct,
                    "twist_inside_pct": checks["twist"].inside_pct, "band_6dof": list(band),
                    "block_diagonal_12dof_mean": noisy.metrics["estimation_nees_mean"],
                    "consistency": {key: {**dataclasses.asdict(c),
                                          "autocorrelation_time_s": c.autocorrelation_time_samples
                                          * period_s, "covariance_ratio": c.covariance_ratio}
                                    for key, c in checks.items()}}
    rows = []
    for key, (name, _) in blocks.items():
        c = checks[key]
        rows.append([name, str(c.dof), f"{c.mean:.2f}",
                     f"{c.autocorrelation_time_samples * period_s:.2f}", str(c.effective_samples),
                     f"[{c.mean_band[0]:.2f}, {c.mean_band[1]:.2f}]", c.verdict,
                     f"{c.inside_pct:.1f}", f"{c.below_pct:.1f} / {c.above_pct:.1f}"])
    full = checks["all_12"]
    held = all(metrics.nees_band(c.dof)[0] <= c.mean <= metrics.nees_band(c.dof)[1]
               for c in checks.values())
    verdicts = {c.verdict for c in checks.values()}
    if verdicts == {"consistent"}:
        finding = "Every block's time average lies inside its band: the filter is consistent."
    else:
        finding = ("Judged so, the time averages are "
                   + ", ".join(f"{c.mean / c.dof:.2f} ({key.replace('_', ' ')})"
                               for key, c in checks.items())
                   + " of their degrees of freedom: "
                   + ("the filter is cautious, its covariance about "
                      f"{full.covariance_ratio:.1f} times what its errors call for (dof/mean "
                      "over the 12 states). " if full.verdict == "cautious" else
                      f"the 12-state average is {full.verdict}. ")
                   + (f"The one-sample band holds every one of these averages: as a test of "
                      f"the mean it cannot see this; per sample it shows "
                      f"{full.inside_pct:.0f} % of the 12-state NEES inside it, not 95 %."
                      if held else f"{full.inside_pct:.0f} % of the 12-state samples lie in "
                      "the one-sample band, not 95 %."))
    doc.add("### Consistency: NEES", "",
            "The recorded `nav_msgs/Odometry` carries the pose (p, Θ) and twist (ṗ, ω) blocks of "
            "the covariance, not the cross terms between them. The NEES here is therefore "
            "computed over the pose (6 dof) and over the twist (6 dof) separately: each uses "
            "the exact marginal covariance of its block, so neither is an approximation. Over "
            "all 12 states it uses the block-diagonal covariance (the figure of metrics.json).",
            "",
            "Two checks, both at 95 %. Per sample: a consistent filter's NEES falls in the "
            f"two-sided χ² interval, [{band[0]:.2f}, {band[1]:.2f}] for 6 dof, 95 % of the "
            "time. Over the run: its time average is the dof, but the samples are correlated "
            "(the estimation error keeps its sign for seconds), so the N samples of the run "
            "count as N/τ independent ones, τ the integrated autocorrelation time of the NEES "
            "series; a consistent filter's time average lies in the band of a mean of N/τ "
            "independent χ² values, χ²(dof·N/τ)/(N/τ). The one-sample interval is no test of "
            "a time average (a mean of thousands of samples hardly leaves it, even with the "
            "covariance off by a factor of two), and the band of all N samples taken as "
            "independent would reject consistent filters.", "",
            *table(["block", "dof", "time average", "τ [s]", "N/τ",
                    "95 % band of the time average", "verdict",
                    "samples in the one-sample band [%]", "under / over it [%]"], rows),
            finding, "")
    nees_link = doc.figure(
        nees_figure(r, [(blocks[k][0], series[k], checks[k]) for k in ("pose", "twist")], band),
        "q4_nees.png", "NEES of pose and twist against time, with the 95 % χ² bands of one "
        "sample and of the time average")
    doc.add("### The noisy mission", "", *metrics_table([noisy]))
    doc.figure(plots.trajectory_figure(r), "q4_mission_3d.png",
               "Q4 mission on the estimate, with wind: reference, flown path and estimate in 3D")
    doc.figure(plots.errors_figure(r), "q4_mission_errors.png",
               "Q4 mission: tracking error against time")
    return nees_link


def filters(doc: Document, kf: Flight, ekf: Flight, costs: dict, data: dict) -> None:
    doc.add("## EKF against the linear Kalman filter", "",
            "The same `mission_noisy` run with the estimator switched to the extended Kalman "
            "filter (`filter: ekf`: RK4 prediction of the nonlinear model in still air, "
            "covariance through e^(A(x̂, γ)·dt), the same updates):", "")
    rows = []
    for name, flight in (("linear KF (hover model)", kf), ("EKF (nonlinear model)", ekf)):
        m = flight.metrics
        rows.append([name, fmt(m["tracking_rmse_m"]), fmt(m["estimation_rmse_m"]),
                     fmt(m.get("velocity_estimation_rmse_mps")),
                     fmt(m["estimation_nees_mean"], "{:.2f}"),
                     fmt(m["real_time_factor"], "{:.1f}")])
    doc.add(*table(["filter", "tracking RMSE [m]", "estimation RMSE [m]",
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
            *table(["filter", "predict", "GPS update", "attitude update",
                     "specific-force update", "rate update", "per tick"], rows))


def seed_profile(sections_default: dict, sections_seed: dict) -> str:
    """What the ``seed`` profile changes, in words: the control period, each sensor's
    noise where it differs from ``default`` (and which keep theirs), and the rates."""
    period = 1.0 / node_parameters(sections_seed, "plant")["control_rate_hz"]
    changed, kept, rates = [], [], set()
    for spec in sensors.specs():
        rate, noise = sensor_noise(spec, sections_seed)
        rates.add(rate)
        if noise != sensor_noise(spec, sections_default)[1]:
            changed.append(f"`{spec.name}` {noise}")
        else:
            kept.append(f"`{spec.name}` ({noise})")
    sampled = (f"each sensor sampled once per control period ({1.0 / period:g} Hz)"
               if rates == {1.0 / period} else
               "sensors sampled at " + ", ".join(f"{r:g}" for r in sorted(rates)) + " Hz")
    return (f"control period {period:g} s; the source's noise on the channels it measures "
            f"({'; '.join(changed)})"
            + (f", the noise of {'; '.join(kept)} as in `default`" if kept else "")
            + f"; {sampled}")


def every_scenario(doc: Document, default_rows: list[Flight], seed_flights: list[Flight],
                   noisy: Flight, seed_sections: dict) -> None:
    """The metrics of every run, ``default`` then ``seed`` profile (none in quick mode)."""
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
            f"The source's own choices: {seed_profile(noisy.plan.sections, seed_sections)}.",
            "")
    if not seed_flights:
        doc.add("*Skipped in quick mode.*", "")
        return
    doc.add(*metrics_table(seed_flights))
    seeded = {f.label: f.metrics for f in seed_flights}
    if "mission_noisy" in seeded:
        m, d = seeded["mission_noisy"], noisy.metrics
        doc.add(f"On this profile `mission_noisy` tracks with an RMSE of "
                f"{fmt(m['tracking_rmse_m'], '{:.2f}')} m ({fmt(d['tracking_rmse_m'])} m on "
                f"`default`), its estimate is off by "
                f"{fmt(m['estimation_rmse_m'], '{:.2f}')} m "
                f"RMS ({fmt(d['estimation_rmse_m'])} m), and the rotor commands sit at a "
                f"limit {fmt(m['input_saturation_pct'], '{:.0f}')} % of the time.", "")


def corrections(doc: Document, links: dict[str, str], vehicle: VehicleParams,
                 wind) -> None:
    force = doc.save(wind_force_figure(vehicle), "fix_wind_force.png")
    gust = doc.save(gust_ramp_figure(wind), "fix_gust_ramp.png")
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
            f"   ![wind force law]({force})", "",
            "3. **Air density units.** ρ = 1.225 kg/m³, not kg m². With C_D = "
            f"{vehicle.drag_coefficient:g} and A = {vehicle.frontal_area_m2:g} m², ½ρC_D A = "
            f"{c:.3g} kg/m: a 1 m/s relative wind pushes with {1e3 * c:.2f} mN.", "",
            "4. **Kalman gain.** The source's gain L = P⁻Cᵀ(HP⁻Hᵀ + R)⁻¹ mixes two matrices H and "
            "C for one measurement model, and its state update uses the predicted state without "
            "a hat. Here there is one matrix C (9×12, plus the specific-force rows when used): "
            "L = P⁻Cᵀ(CP⁻Cᵀ + R)⁻¹, x̂ ← x̂⁻ + L(y − C x̂⁻), P ← (I − LC)P⁻ (Joseph form). The "
            "NEES of Q4 holds the covariance this produces against the filter's actual "
            "error.", "",
            f"   ![NEES]({links['nees']})", "",
            "5. **Gust down-ramp.** The source writes the gust's fall as v_max(t − t1)/(t1 − t2), "
            "which starts at 0 at t1, reaches −v_max at t2 and then jumps back to 0. Here it "
            "ramps back from v_max to 0 as v_max(t2 − t)/(t2 − t1).", "",
            f"   ![gust ramp]({gust})", "")


def header(runs: int, sweep_runs: int, seed: int, duration: str,
           wall_time_s: float) -> list[str]:
    """Title, what the report is, and contents."""
    return [
        "# quad_ros: the four studies, reproduced", "",
        "The four studies (Q1–Q4) of the course report this project starts from, run again "
        f"through the ROS 2 node graph in lockstep sim time: {runs} runs, seed {seed}, "
        f"{duration}, and {sweep_runs} runs of the core loop over seeds for the many-run "
        f"tables; generated by `quad-ros report` in {wall_time_s:.0f} s of wall time. Every "
        "number and figure below comes from the messages the runs recorded, unless it says "
        "*offline*, computed with the numerical core from the same parameter files.", "",
        "Contents: [many runs](#many-runs-every-seeded-scenario-over-seeds) · "
        "[one run each](#one-run-of-each-scenario-default-profile) · "
        "[Q1](#q1-the-nonlinear-model-hover-free-fall-yaw-spin) · "
        "[Q2](#q2-linearisation-at-hover-linear-against-nonlinear) · "
        "[Q3](#q3-discrete-full-state-feedback-on-ground-truth) · "
        "[Q4](#q4-noisy-partial-measurements-wind-kalman-filter) · "
        "[EKF against KF](#ekf-against-the-linear-kalman-filter) · "
        "[metrics](#every-scenarios-metrics) · "
        "[corrections](#what-the-source-got-wrong-and-what-this-does)", "",
    ]


def one_run_each(seed: int, default_rows: list[Flight]) -> list[str]:
    """The flights the sections are drawn from, one table."""
    return ["## One run of each scenario, `default` profile", "",
            f"The flights the sections below are drawn from, seed {seed}: the figures of a "
            "single flight, through the node graph.", "", *metrics_table(default_rows)]


def footer(seed: int, quick: bool) -> list[str]:
    """How to write the report again, or fly one of its runs."""
    return ["## Reproduce", "",
            f"    quad-ros report --out DIR --seed {seed}{' --quick' if quick else ''}", "",
            "or any single run, e.g. `quad-ros run mission_noisy --seed "
            f"{seed}` (add `--profile seed` for the source's choices). The numbers of this "
            "report are also in `report.json` next to it.", ""]


#: Columns of the many-run tables: those of one run but for the ones a sweep does
#: not compare across seeds (saturation, the speed of one graph run).
SWEEP_COLUMNS = tuple(column for column in METRIC_COLUMNS
                      if column[0] not in ("input_saturation_pct", "real_time_factor"))


def spread(stats: dict | None, pattern: str) -> str:
    """``mean ± std (worst w)`` of a :func:`~quad_ros.sweep.statistics.describe`."""
    if not stats or not stats.get("count"):
        return "–"
    return (f"{pattern.format(stats['mean'])} ± {pattern.format(stats['std'])} "
            f"({pattern.format(stats['worst'])})")


def many_runs(doc: Document, tables: Sequence, seeds: Sequence[int], data: dict) -> None:
    """Every seeded scenario over many seeds, one table per filter configuration, with
    the ANEES of each against its χ² bounds."""
    first, last = seeds[0], seeds[-1]
    doc.add("## Many runs: every seeded scenario over seeds", "",
            f"Each scenario whose flight depends on the seed (sensors in the loop, or wind) "
            f"flown on seeds {first}–{last} ({len(seeds)} runs per configuration) on the core "
            "loop, which gives the graph's numbers, with `quad-ros sweep SCENARIO --core "
            f"--seeds {first}-{last} --set {SETTING}=true,false`. Each cell is the mean ± the "
            "standard deviation over the runs, the worst run in brackets. The other scenarios "
            "draw no random number: every seed flies their one run, in the table below.", "")
    data["many_runs"] = {"seeds": [first, last], "scenarios": {}}
    airborne = [f"`{sweep.scenario}`" for sweep in tables if not sweep.lands]
    for value, name in FILTER_CONFIGURATIONS.items():
        rows, anees = [], []
        for sweep in tables:
            combo = sweep.combination(value)
            stats = combo["metrics"]
            rows.append([f"`{sweep.scenario}`", *(
                spread(stats.get(key), pattern) if sweep.lands or key != "landing_error_m"
                else "–" for key, _, pattern in SWEEP_COLUMNS)])
            total = combo["consistency"].get("nees.total", {})
            anees.append(f"`{sweep.scenario}` {fmt(total.get('inside_pct'), '{:.1f}')} % "
                         f"({fmt(total.get('below_pct'), '{:.1f}')} % below, "
                         f"{fmt(total.get('above_pct'), '{:.1f}')} % above)")
            data["many_runs"]["scenarios"].setdefault(sweep.scenario, {})[value] = {
                "runs": combo["runs"], "metrics": {k: stats.get(k) for k, _, _ in SWEEP_COLUMNS},
                "consistency": combo["consistency"], "lands": sweep.lands}
        doc.add(f"### `{SETTING}: {value}`: {name}", "",
                *table(["scenario", *(heading for _, heading, _ in SWEEP_COLUMNS)], rows),
                *in_the_air(airborne),
                "Steps of the 12-state ANEES inside its 95 % χ² bounds: " + "; ".join(anees)
                + ".", "")
        if tables:  # the consistency plot of the first scenario (the studies' mission_noisy)
            first = tables[0]
            plot = first.folder / "plots" / f"anees_{first.combination(value)['folder']}.png"
            if plot.exists():
                target = f"many_runs_anees_{first.scenario}_{value}.png"
                shutil.copyfile(plot, doc.figures / target)
                caption = (f"{first.scenario}, {name}: the average NEES of each block and the "
                           "average normalised innovation of each sensor over the runs, at each "
                           "step, against its 95 % χ² bounds")
                doc.add(f"![{caption}]({FIGURE_FOLDER}/{target})", "", f"*{caption}*", "")


#: Columns of the control-law table: the many-run columns of how the vehicle flies,
#: estimates and lands, not those of the filter's consistency.
LAW_COLUMNS = tuple(column for column in SWEEP_COLUMNS
                    if column[0] in ("tracking_rmse_m", "tracking_p95_m", "estimation_rmse_m",
                                     "landing_error_m", "touchdown_speed_mps"))
#: How the text names each law of ``controller.law`` (another law: its name).
LAW_NAMES = {"lqr": "LQR", "se3": "SE(3)"}


def _law_name(law: str) -> str:
    return LAW_NAMES.get(law, law)


def paired_difference(first: Sequence[dict], second: Sequence[dict], key: str) -> dict:
    """``key`` of the runs of ``second`` less those of ``first``, seed by seed, over the
    seeds both flew: count, mean and sample standard deviation of the difference, and
    on how many seeds ``second`` has the smaller value."""
    def values(rows: Sequence[dict]) -> dict[int, float]:
        return {row["seed"]: row[key] for row in rows
                if row.get("status") == "ok" and row.get(key) is not None}

    mine, other = values(first), values(second)
    seeds = sorted(set(mine) & set(other))
    difference = np.array([other[seed] - mine[seed] for seed in seeds], dtype=float)
    if not seeds:
        return {"count": 0}
    return {"count": len(seeds), "mean": float(np.mean(difference)),
            "std": float(np.std(difference, ddof=1)) if len(seeds) > 1 else 0.0,
            "smaller": int(np.count_nonzero(difference < 0.0))}


def _against(laws: dict, key: str, pair: Sequence[str], unit: str) -> str | None:
    """``a unit against b unit (n % lower)``: the mean of ``key`` with the second law of
    ``pair``, then with the first, and the relative change; ``None`` where a law has no
    value of it."""
    first, second = (laws[law]["metrics"].get(key) or {} for law in pair)
    if not first.get("count") or not second.get("count"):
        return None
    text = f"{second['mean']:.4f} {unit} against {first['mean']:.4f} {unit}"
    if first["mean"]:
        change = 100.0 * (second["mean"] - first["mean"]) / first["mean"]
        text += (f" ({abs(change):.0f} % {'lower' if change < 0 else 'higher'})"
                 if round(abs(change)) >= 1 else " (within 1 %)")
    return text


def control_laws(doc: Document, comparison: LawComparison, seeds: Sequence[int],
                 data: dict) -> None:
    """The scenario over the seeds with each control law: one table, and what it shows."""
    first, last = seeds[0], seeds[-1]
    scenario, own = comparison.scenario, comparison.own
    others = [runs.law for runs in comparison.laws if runs.law != own]
    names = " against ".join(_law_name(runs.law) for runs in comparison.laws)
    record = data["control_laws"] = {
        "scenario": scenario, "seeds": [first, last], "own": own, "lands": comparison.lands,
        "runs_flown": comparison.runs, "wall_time_s": comparison.wall_time_s, "laws": {},
        "paired": {}}
    rows = []
    for runs in comparison.laws:
        stats = runs.summary["metrics"]
        record["laws"][runs.law] = {"runs": runs.summary["runs"], "sweep": runs.sweep,
                                    "metrics": {k: stats.get(k) for k, _, _ in LAW_COLUMNS}}
        rows.append([f"`{runs.law}`", *(
            spread(stats.get(key), pattern) if comparison.lands or key != "landing_error_m"
            else "–" for key, _, pattern in LAW_COLUMNS)])
    reuse = comparison.of(own)
    flown = [runs for runs in comparison.laws if runs.law != own]
    doc.add(f"### `{LAW_SETTING}`: {names} on `{scenario}`", "",
            f"`{scenario}` on its own parameters (`default` profile) flown on seeds "
            f"{first}–{last} on the core loop with each control law of `{LAW_SETTING}`: "
            f"`{own}`, the scenario's own, and "
            + ", ".join(f"`{runs.law}`" for runs in flown)
            + ". A seed draws the same sensor noise and wind whatever the law. The "
            f"`{own}` row is the `{reuse.sweep.replace('=', ': ')}` row of `{scenario}` above "
            "(the same parameters and seeds: the same runs); "
            + "; ".join(f"the `{runs.law}` row is `quad-ros sweep {scenario} --core --seeds "
                        f"{first}-{last} --set {runs.sweep}`" for runs in flown)
            + f" ({comparison.runs} runs). Each cell is the mean ± the standard deviation over "
            "the runs, the worst run in brackets.", "",
            *table(["law", *(heading for _, heading, _ in LAW_COLUMNS)], rows))
    if not comparison.lands:
        doc.add(*in_the_air([f"`{scenario}`"]))
    laws = record["laws"]
    for law in others:
        pair = (own, law)
        tracking = record["paired"].setdefault(law, {})
        for key, _, _ in LAW_COLUMNS:
            tracking[key] = paired_difference(reuse.rows, comparison.of(law).rows, key)
        better = tracking["tracking_rmse_m"]
        worst = [(laws[name]["metrics"].get("tracking_rmse_m") or {}).get("worst")
                 for name in pair]
        name = _law_name(law)
        clauses = []
        for key, heading, _ in LAW_COLUMNS:
            what, unit = heading.rstrip("]").split(" [")
            against = _against(laws, key, pair, unit)
            if against is None or (key == "landing_error_m" and not comparison.lands):
                continue
            if key == "tracking_rmse_m" and better.get("count"):
                against += (f", {name} tracking better on {better['smaller']} of the "
                            f"{better['count']} seeds (per-seed difference "
                            f"{better['mean']:+.4f} ± {better['std']:.4f} m) and its worst run "
                            f"at {fmt(worst[1])} m against {fmt(worst[0])} m")
            clauses.append(f"{what} {against}")
        sentence = f"{name} against {_law_name(own)}, the means: " + "; ".join(clauses)
        doc.add(sentence + ".", "")
