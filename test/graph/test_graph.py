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

"""The node graph end to end: every scenario flown through the nodes and checked from its bag.

What is checked comes from the bag (deserialised by rosbags, not rclpy): the
published ground truth against the analytic solutions of Q1 and Q2, the
missions against the quality targets, the graph against the no-ROS core loop,
determinism (same seed, same bytes; one process or many), the ROS interface
(docs/interface.md), the ``quad-ros run`` outputs, Ctrl-C and real-time pacing.

Runs are shared between tests through module fixtures, so the whole file
flies each scenario once.
"""

from __future__ import annotations

import contextlib
import gc
import io
import json
import signal
import subprocess
import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pytest
import yaml
from rosbags.rosbag2 import Reader
from scipy.linalg import expm

from closed_forms import free_fall_height, free_fall_impact
from quad_ros import cli
from quad_ros.bag.format import typestore
from quad_ros.bag.reader import bag_info, read_bag
from quad_ros.core.closed_loop import run_scenario
from quad_ros.core.metrics import flight as metrics
from quad_ros.core import sensors
from quad_ros.core.params.files import load_profile, node_parameters
from quad_ros.core.vehicle.linearize import hover_trim, linear_dynamics
from quad_ros.core.vehicle.params import VehicleParams
from quad_ros.ros import codecs
from quad_ros.run import graph
from quad_ros.run.in_process import run_in_process
from quad_ros.run.phases import RunOutcome
from quad_ros.run.plan import RunPlan, plan_run, write_parameter_file
from quad_ros.run.processes import run_processes
from quad_ros.run.recorded import covariance_of, read_run, result_from_bag, state_of

from helpers import (INTERFACE_TOPICS, NS, PER_TICK_TOPICS, ROOT, busy_cores,
                     check_interrupted_run, clock_ns, stamp_ns, subprocess_env)

VEHICLE = VehicleParams()
TICK_NS = 10_000_000  # the control period of the default profile, 100 Hz
#: Topics whose content depends on the run seed (sensor noise, random wind) ...
NOISY_TOPICS = (f"{NS}/gps/fix", f"{NS}/imu/data", f"{NS}/gyro/data", f"{NS}/baro/pressure",
                f"{NS}/estimate/odom", f"{NS}/wind", f"{NS}/ground_truth/odom", f"{NS}/rotor_cmd")
#: ... and those that do not.
SEEDLESS_TOPICS = ("/clock", f"{NS}/reference", f"{NS}/path")
#: Each sensor's topic and the control ticks between two of its samples, from the
#: default profile's rates (GPS 10 Hz: every 10th tick; IMU and gyro every tick).
TICKS_PER_SAMPLE = {
    f"{NS}/{sensors.spec_of(name).topic}":
        round(load_profile("default", name)["control_rate_hz"]
              / load_profile("default", name)[f"{name}_rate_hz"])
    for name in sensors.NAMES}


def every_tick(run: Run, t: np.ndarray) -> bool:
    """``t`` holds each tick of the run's scenario once, from 0 to its end."""
    period = run.plan.control_period_s
    return (len(t) == run.plan.ticks and abs(t[-1] - run.plan.duration_s) <= period / 2
            and np.allclose(t, np.arange(len(t)) * period, rtol=0, atol=1e-12))


def samples_over(duration_s: float, rate_hz: float) -> int:
    """How many samples a sensor of ``rate_hz`` takes from t = 0 to ``duration_s``."""
    return int(np.floor(duration_s * rate_hz + 1e-9)) + 1


def ticks_with(topic: str, ticks: int) -> range:
    """The ticks at which a run of ``ticks`` ticks records ``topic`` (a per-tick
    topic's or a sensor's)."""
    return range(0, ticks, TICKS_PER_SAMPLE.get(topic, 1))


# --- runs -------------------------------------------------------------------------------


@dataclass
class Run:
    """One run of the graph and what its bag holds."""

    plan: RunPlan
    out: Path
    outcome: RunOutcome | None = None
    _records: list | None = field(default=None, repr=False)
    _raw: dict | None = field(default=None, repr=False)
    _canonical: dict = field(default_factory=dict, repr=False)

    @property
    def bag(self) -> Path:
        return self.out / "bag"

    @property
    def records(self) -> list:
        """The bag's messages, each tick once per topic (a tick offered again, its
        command late on a busy machine, repeats its messages unchanged)."""
        if self._records is None:
            seen: set[tuple[str, int]] = set()
            self._records = []
            for record in read_bag(self.bag):
                msg = record.message
                stamp = (stamp_ns(msg) if hasattr(msg, "header") else
                         clock_ns(msg) if hasattr(msg, "clock") else None)
                if stamp is not None and (record.topic, stamp) in seen:
                    continue
                seen.add((record.topic, stamp))
                self._records.append(record)
        return self._records

    def messages(self, topic: str) -> list:
        return [r.message for r in self.records if r.topic == topic]

    def truth(self, topic: str = f"{NS}/ground_truth/odom") -> tuple[np.ndarray, np.ndarray]:
        """Sim time (s) and 12-state of a recorded Odometry topic."""
        msgs = self.messages(topic)
        return (np.array([stamp_ns(m) for m in msgs]) * 1e-9,
                np.array([state_of(m) for m in msgs]))

    def commands(self) -> np.ndarray:
        """γ of every recorded command: the squares of the rotor speeds."""
        return np.array([np.asarray(m.velocity, dtype=float) ** 2
                         for m in self.messages(f"{NS}/rotor_cmd")])

    @property
    def raw(self) -> dict[str, tuple[str, list[bytes]]]:
        """Topic -> (type, CDR bytes as recorded, in order), each tick once: a tick
        offered again (when its command was late) repeats its messages unchanged."""
        if self._raw is None:
            raw: dict[str, tuple[str, list[bytes]]] = {}
            seen: set[tuple[str, int]] = set()
            with Reader(self.bag) as reader:
                for connection, _, data in reader.messages():
                    key = (connection.topic, codecs.header_stamp_ns(bytes(data)))
                    if key in seen:
                        continue
                    seen.add(key)
                    raw.setdefault(connection.topic, (connection.msgtype, []))[1].append(
                        bytes(data))
            self._raw = raw
        return self._raw

    def canonical(self, topic: str) -> list[bytes]:
        """The topic's messages deserialised and serialised again by rosbags."""
        if topic not in self._canonical:
            store = typestore()
            msgtype, items = self.raw[topic]
            self._canonical[topic] = [
                bytes(store.serialize_cdr(store.deserialize_cdr(b, msgtype), msgtype))
                for b in items]
        return self._canonical[topic]

    def result(self):
        vehicle = VehicleParams.from_params(node_parameters(self.plan.sections, "plant"))
        return result_from_bag(self.bag, scenario=self.plan.scenario, seed=self.plan.seed,
                               vehicle=vehicle, namespace=self.plan.namespace)


def fly(scenario: str, folder: Path, **plan_options) -> Run:
    """``graph.run`` in this process (every node in it)."""
    plan = plan_run(scenario, **plan_options)
    outcome = graph.run(plan, folder, progress=False)
    assert not outcome.interrupted
    return Run(plan, folder, outcome)


def fly_cli(scenario: str, folder: Path, *options: str) -> tuple[Run, int, str]:
    """``quad-ros run`` in this process; returns the run, the exit code and stdout."""
    stdout = io.StringIO()
    with contextlib.redirect_stdout(stdout):
        code = cli.main(["run", scenario, "--out", str(folder), "--quiet", *options])
    seed = next((int(v) for k, v in zip(options, options[1:]) if k == "--seed"), None)
    duration = next((float(v) for k, v in zip(options, options[1:]) if k == "--duration"), None)
    plan = plan_run(scenario, seed=seed, duration_s=duration,
                          realtime="--realtime" in options)
    return Run(plan, folder), code, stdout.getvalue()


@pytest.fixture(scope="module")
def hover(tmp_path_factory):
    return fly("hover", tmp_path_factory.mktemp("hover"))


@pytest.fixture(scope="module")
def free_fall(tmp_path_factory):
    return fly("free_fall", tmp_path_factory.mktemp("free_fall"))


@pytest.fixture(scope="module")
def yaw_spin(tmp_path_factory):
    return fly("yaw_spin", tmp_path_factory.mktemp("yaw_spin"))


@pytest.fixture(scope="module")
def linear_vs_nonlinear(tmp_path_factory):
    return fly("linear_vs_nonlinear", tmp_path_factory.mktemp("linear_vs_nonlinear"))


@pytest.fixture(scope="module")
def mission(tmp_path_factory):
    """The Q3 mission on ground truth, full length, through ``quad-ros run`` (no plots)."""
    run, code, _ = fly_cli("mission", tmp_path_factory.mktemp("mission") / "out", "--no-plots")
    assert code == 0
    return run


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    """The Q4 mission on the estimate, full length, through ``quad-ros run`` with plots."""
    folder = tmp_path_factory.mktemp("mission_noisy") / "out"
    started = time.perf_counter()
    run, code, stdout = fly_cli("mission_noisy", folder, "--seed", "0")
    run.wall_s = time.perf_counter() - started
    run.code, run.stdout = code, stdout
    return run


#: Seed and length of the short noisy runs compared byte for byte.
SHORT = {"seed": 5, "duration_s": 3.0}


@pytest.fixture(scope="module")
def short_a(tmp_path_factory):
    return fly("mission_noisy", tmp_path_factory.mktemp("short_a"), **SHORT)


@pytest.fixture(scope="module")
def short_b(tmp_path_factory):
    return fly("mission_noisy", tmp_path_factory.mktemp("short_b"), **SHORT)


@pytest.fixture(scope="module")
def short_other_seed(tmp_path_factory):
    return fly("mission_noisy", tmp_path_factory.mktemp("short_c"),
               **{**SHORT, "seed": SHORT["seed"] + 1})


@pytest.fixture(scope="module")
def short_rclpy(tmp_path_factory):
    """SHORT in one process through plain rclpy: the nodes on one executor, no bus."""
    plan = plan_run("mission_noisy", **SHORT)
    out = tmp_path_factory.mktemp("short_rclpy")
    outcome = graph.run(plan, out, progress=False, transport="rclpy")
    assert outcome.ended is None and not outcome.interrupted
    return Run(plan, out, outcome)


@pytest.fixture(scope="module")
def short_processes(tmp_path_factory):
    """A ``--processes`` run of SHORT, as ``graph.run(plan, out, processes=True)`` does it."""
    plan = plan_run("mission_noisy", **SHORT)
    out = tmp_path_factory.mktemp("short_p")
    outcome = graph.run(plan, out, processes=True, progress=False)
    assert outcome.ended is None and not outcome.interrupted
    return Run(plan, out, outcome)


# --- Q1: the open-loop scenarios against their analytic solutions -----------------------


def test_hover_stays_put(hover):
    t, x = hover.truth()
    assert every_tick(hover, t)
    assert np.array_equal(x[0], [0, 0, 5, 0, 0, 0, 0, 0, 0, 0, 0, 0])
    assert np.max(np.abs(x - x[0])) < 1e-9
    assert np.allclose(hover.commands(), VEHICLE.hover_gamma, rtol=0, atol=1e-15)


def test_free_fall_follows_the_analytic_curve_then_rests_on_the_ground(free_fall):
    t, x = free_fall.truth()
    assert every_tick(free_fall, t)
    assert np.all(free_fall.commands() == 0.0)
    airborne = free_fall_height(t) > 0
    assert 100 < airborne.sum() < len(t) - 100  # it does touch down within the run
    assert np.max(np.abs(x[airborne, 2] - free_fall_height(t[airborne]))) < 1e-6
    assert np.all(x[~airborne, 2] == 0.0)            # resting at z = 0 ...
    assert np.all(x[~airborne, 3:6] == 0.0)          # ... with no velocity
    assert np.all(x[:, 0:2] == 0.0) and np.all(x[:, 6:12] == 0.0)


def test_free_fall_touchdown_is_the_impact_between_two_ticks(free_fall):
    # One contact, published by the plant with the instant it happened (inside a
    # physics step, between the 100 Hz ticks) and the velocity it had then.
    t_impact, v_impact = free_fall_impact()
    (touchdown,) = free_fall.messages(f"{NS}/ground_truth/touchdown")
    assert stamp_ns(touchdown) * 1e-9 == pytest.approx(t_impact, abs=1e-8)
    assert -touchdown.vector.z == pytest.approx(v_impact, abs=1e-6)
    figures = free_fall.result().metrics()
    print({k: figures[k] for k in ("touchdown_speed_mps", "touchdown_time_s")})
    assert figures["touchdown_speed_mps"] == pytest.approx(v_impact, abs=1e-3)  # 7.81 m/s
    assert figures["touchdown_time_s"] == pytest.approx(t_impact, abs=1e-4)    # 1.13744 s
    core = run_scenario("free_fall").metrics()
    assert figures["touchdown_speed_mps"] == pytest.approx(core["touchdown_speed_mps"], rel=1e-12)
    assert figures["touchdown_time_s"] == core["touchdown_time_s"]


def test_yaw_spin_accelerates_at_1_radps2_at_constant_height(yaw_spin):
    t, x = yaw_spin.truth()
    assert every_tick(yaw_spin, t)
    assert np.max(np.abs(np.unwrap(x[:, 8]) - 0.5 * t ** 2)) < 1e-9
    assert np.max(np.abs(x[:, 11] - t)) < 1e-9      # ψ̇ = t
    assert np.max(np.abs(x[:, 2] - 5.0)) < 1e-9
    assert np.max(np.abs(x[:, [0, 1, 3, 4, 5, 6, 7, 9, 10]])) < 1e-9


# --- Q2: the linear twin ------------------------------------------------------------------


def linear_response(t: np.ndarray, gamma: np.ndarray, z0: float = 5.0) -> np.ndarray:
    """Exact solution of the linear hover model for a constant input, by matrix exponential."""
    x0, u0 = hover_trim(VEHICLE, (0.0, 0.0, z0))
    model = linear_dynamics(VEHICLE, x0, u0)
    M = np.zeros((13, 13))
    M[:12, :12] = model.A
    M[:12, 12] = model.B @ (gamma - np.asarray(u0))
    return np.array([np.asarray(x0) + expm(M * tk)[:12, 12] for tk in t])


def test_linear_vs_nonlinear_records_both_plants_on_the_same_commands(linear_vs_nonlinear):
    run = linear_vs_nonlinear
    t, nonlinear = run.truth()
    t_lin, linear = run.truth(f"{NS}/linear/ground_truth/odom")
    assert every_tick(run, t) and np.array_equal(t, t_lin)
    gamma = VEHICLE.hover_gamma + np.array([0.01, 0.0, 0.0, 0.0])
    commands = run.commands()
    assert len(commands) == run.plan.ticks
    assert np.allclose(commands, gamma, rtol=0, atol=1e-15)
    # The linear plant is the linear model: its exact solution, to RK4's error ...
    assert np.max(np.abs(linear - linear_response(t, gamma))) < 1e-9
    # ... which by hand, for δγ1 = 0.01: roll torque Lkδ and yaw torque bδ from rest,
    # extra thrust kδ against the drag k_d.
    p, delta = VEHICLE, 0.01
    roll = p.arm_length_m * p.thrust_coefficient * delta / p.inertia_kgm2[0] * t ** 2 / 2
    yaw = p.yaw_torque_coefficient * delta / p.inertia_kgm2[2] * t ** 2 / 2
    tau = p.mass_kg / p.linear_drag_nspm
    rise = p.thrust_coefficient * delta / p.linear_drag_nspm * (t - tau * (1 - np.exp(-t / tau)))
    assert np.max(np.abs(linear[:, 6] - roll)) < 1e-9
    assert np.max(np.abs(linear[:, 8] - yaw)) < 1e-9
    assert np.max(np.abs(linear[:, 2] - 5.0 - rise)) < 1e-9
    # For a 0.01 error the nonlinear plant moves, and the linear one follows it closely.
    moved = np.max(np.linalg.norm(nonlinear[:, 0:3] - nonlinear[0, 0:3], axis=1))
    gap = np.max(np.linalg.norm(linear[:, 0:3] - nonlinear[:, 0:3], axis=1))
    assert moved > 0.01
    print(f"moved {moved:.4g} m, linear-nonlinear gap {gap:.3g} m")
    assert 0 < gap < 0.05 * moved


# --- Q3 and Q4: the missions -------------------------------------------------------------


def test_mission_on_ground_truth_completes_and_lands(mission):
    result = mission.result()
    figures = result.metrics()
    assert len(result.time_s) == mission.plan.ticks
    last_tick_s = (mission.plan.ticks - 1) * mission.plan.control_period_s
    assert result.time_s[-1] == pytest.approx(last_tick_s, abs=1e-9)
    assert last_tick_s == pytest.approx(mission.plan.duration_s, abs=0.01)
    print({k: figures[k] for k in ("tracking_rmse_m", "tracking_max_error_m", "within_0_15m_pct",
                                   "landing_error_m", "touchdown_speed_mps", "touchdown_time_s")})
    assert figures["within_0_15m_pct"] >= 99.0
    assert figures["tracking_rmse_m"] <= 0.05
    assert figures["landing_error_m"] <= 0.05
    assert figures["touchdown_speed_mps"] is not None
    assert figures["touchdown_speed_mps"] <= 0.15
    # From the first contact of the final descent on, at rest on the ground.
    assert np.all(result.state[result.time_s >= figures["touchdown_time_s"], 2] == 0.0)
    assert result.state[-1, 2] == 0.0
    assert np.linalg.norm(result.state[-1, 0:2] - [2.5, 2.5]) <= 0.05
    written = json.loads((mission.out / "metrics.json").read_text())
    assert written["estimation_rmse_m"] is None  # no estimator in Q3
    assert f"{NS}/estimate/odom" not in written["message_counts"]


#: Bounds for the noisy mission (seed 0, wind on), about 25 % above what it
#: measured: tracking rmse 0.099 m, max 0.193 m, 90.0 % of ticks within 0.15 m,
#: position estimate rmse 0.104 m, velocity estimate rmse 0.045 m/s (never
#: measured), landing 0.028 m from the target; the touchdown, at most the
#: landing band's 0.12 m/s, is the target's 0.15 m/s.
NOISY_BOUNDS = {"tracking_rmse_m": 0.125, "tracking_max_error_m": 0.25,
                "estimation_rmse_m": 0.13, "velocity_estimation_rmse_mps": 0.06,
                "landing_error_m": 0.05, "touchdown_speed_mps": 0.15}
NOISY_WITHIN_0_15M_PCT = 85.0


def test_noisy_mission_tracks_on_the_estimate_within_the_measured_bounds(noisy):
    assert noisy.code == 0
    figures = json.loads((noisy.out / "metrics.json").read_text())
    print({k: figures[k] for k in (*NOISY_BOUNDS, "within_0_15m_pct", "estimation_nees_mean",
                                   "wall_time_s", "real_time_factor")})
    for key, bound in NOISY_BOUNDS.items():
        assert figures[key] is not None and figures[key] <= bound, key
    assert figures["within_0_15m_pct"] >= NOISY_WITHIN_0_15M_PCT
    assert figures["sim_time_s"] == pytest.approx(
        (noisy.plan.ticks - 1) * noisy.plan.control_period_s, abs=1e-9)
    # The touchdown is the plant's first contact of the final descent, as the core
    # loop has it; from then on the vehicle rests.
    # (The graph's states are the core loop's to about 1e-14.)
    core = run_scenario("mission_noisy", seed=0).metrics()
    assert figures["touchdown_speed_mps"] == pytest.approx(core["touchdown_speed_mps"], rel=1e-9)
    assert figures["touchdown_time_s"] == core["touchdown_time_s"]
    t, x = noisy.truth()
    landed = t >= figures["touchdown_time_s"]
    # At rest from the touchdown to the end, two seconds and more.
    assert landed.sum() * noisy.plan.control_period_s > 2.0 and np.all(x[landed, 2] == 0.0)
    assert figures["final_position_m"][2] == 0.0
    assert np.linalg.norm(np.subtract(figures["final_position_m"][0:2], [2.5, 2.5])) <= 0.1


def test_the_accelerometer_truth_is_under_the_wind_published_with_it(noisy):
    # ground_truth/accel at tick k is the model's p̈ at the tick's state, under the
    # command applied up to it and the wind published at k: at every tick, the
    # redraws of the random wind (every 0.1 s) included. (The state comes back
    # through Odometry's quaternion, hence the tolerance, far below the 0.012 m/s²
    # of a redraw's wind change.)
    from quad_ros.core.vehicle.model import derivative  # noqa: PLC0415

    by_stamp = {name: {stamp_ns(m): m for m in noisy.messages(f"{NS}/{name}")}
                for name in ("ground_truth/accel", "wind", "rotor_cmd")}
    commands = by_stamp["rotor_cmd"]
    redraw_ns = round(noisy.plan.values("plant")["wind.random_period_s"] * 1e9)
    airborne = mismatches = redraws = 0
    previous = None
    for msg in noisy.messages(f"{NS}/ground_truth/odom"):
        stamp = stamp_ns(msg)
        x = state_of(msg)
        if previous is not None and x[2] > 0.0:
            gamma = np.asarray(commands[previous].velocity, dtype=float) ** 2
            w = by_stamp["wind"][stamp].vector
            expected = derivative(list(x), list(gamma), VEHICLE, (w.x, w.y, w.z))[3:6]
            a = by_stamp["ground_truth/accel"][stamp].accel.linear
            airborne += 1
            redraws += stamp % redraw_ns == 0
            mismatches += not np.allclose([a.x, a.y, a.z], expected, rtol=0, atol=1e-9)
        previous = stamp
    print({"airborne ticks": airborne, "at redraws": redraws, "mismatches": mismatches})
    # Most of the flight is airborne, and so are most redraws.
    assert airborne > 0.9 * noisy.plan.ticks
    assert redraws > 0.9 * airborne * noisy.plan.control_period_s / (redraw_ns * 1e-9)
    assert mismatches == 0


def test_estimate_covariance_is_published_and_positive_definite(noisy):
    estimates = noisy.messages(f"{NS}/estimate/odom")
    assert len(estimates) == noisy.plan.ticks
    pose = np.array([np.asarray(m.pose.covariance).reshape(6, 6) for m in estimates])
    twist = np.array([np.asarray(m.twist.covariance).reshape(6, 6) for m in estimates])
    for block in (pose, twist):
        assert np.all(np.abs(block).sum(axis=(1, 2)) > 0)
        assert np.allclose(block, np.transpose(block, (0, 2, 1)), rtol=0, atol=1e-12)
        assert np.all(np.linalg.eigvalsh(block) > 0)
    # Velocity is never measured, yet its variance settles: the filter observes it.
    velocity_variance = twist[:, 0:3, 0:3].diagonal(axis1=1, axis2=2)
    assert np.all(velocity_variance[-1] < velocity_variance[0])
    # The covariance means what it says: position errors within 3σ nearly always.
    _, truth = noisy.truth()
    estimate = np.array([state_of(m) for m in estimates])
    error = np.abs(estimate[:, 0:3] - truth[:, 0:3])
    sigma = np.sqrt(pose[:, [0, 1, 2], [0, 1, 2]])
    within = np.mean(error <= 3 * sigma, axis=0)
    print("share within 3 sigma (x, y, z):", within)
    assert np.all(within >= 0.95)


# --- the graph against the core loop, and determinism ------------------------------------


def test_graph_reproduces_the_core_closed_loop(short_a):
    graph_run = short_a.result()
    core = run_scenario("mission_noisy", seed=SHORT["seed"], duration_s=SHORT["duration_s"])
    assert len(graph_run.time_s) == len(core.time_s) == short_a.plan.ticks
    assert np.allclose(graph_run.time_s, core.time_s, rtol=0, atol=1e-12)
    gaps = {
        "state": np.max(np.abs(graph_run.state - core.state)),
        "estimate": np.max(np.abs(graph_run.estimate - core.estimate)),
        "gamma": np.max(np.abs(graph_run.gamma - core.gamma)),
        "wind": np.max(np.abs(graph_run.wind_mps - core.wind_mps)),
        "reference": np.max(np.abs(graph_run.reference[:, 0:6] - core.reference[:, 0:6])),
    }
    # The published covariance blocks (pose; body velocity and rates) are those of P.
    blocks = np.zeros((12, 12), dtype=bool)
    for index in ([0, 1, 2, 6, 7, 8], [3, 4, 5, 9, 10, 11]):
        blocks[np.ix_(index, index)] = True
    gaps["covariance"] = np.max(np.abs(graph_run.covariance[:, blocks]
                                       - core.covariance[:, blocks]))
    print(gaps)
    assert all(gap < 1e-9 for gap in gaps.values()), gaps
    # The plant's contacts with the ground, the same in both (this take-off has
    # none: the NaN rows must match too; the landing test compares a touchdown).
    np.testing.assert_allclose(graph_run.contacts, core.contacts, rtol=1e-9, atol=1e-15)
    assert np.max(np.abs(core.state[:, 0:3] - core.state[0, 0:3])) > 0.1  # it did fly
    # The same measurements checked and gated alike: the same counts, nothing rejected.
    counts = short_a.outcome.node_counts[f"{NS}/estimator"]
    expected = core.extra["estimator_counts"]
    assert {key: counts[key] for key in expected} == expected
    # Every fix, and every specific force but tick 0's (no command applied before it).
    assert expected["gps_accepted"] == len(ticks_with(f"{NS}/gps/fix", short_a.plan.ticks))
    assert expected["imu_specific_force_accepted"] == short_a.plan.ticks - 1
    assert not any(v for k, v in counts.items() if "rejected" in k or k == "callback_errors")


def padding_only(raw: bytes, canonical: bytes) -> bool:
    """``raw`` is ``canonical`` but for fewer than 4 zero bytes of CDR alignment at the end."""
    extra = raw[len(canonical):]
    return raw[:len(canonical)] == canonical and len(extra) < 4 and not any(extra)


def padding_report(run: Run) -> dict[str, str]:
    """Per topic, how the recorded bytes differ from canonical CDR (rosbags, zero padding)."""
    report = {}
    for topic, (_, items) in run.raw.items():
        canonical = run.canonical(topic)
        inner = sum(r[:len(c)] != c for r, c in zip(items, canonical))
        longer = {len(r) - len(c) for r, c in zip(items, canonical) if len(r) != len(c)}
        if inner or longer:
            report[topic] = (f"{inner}/{len(items)} with non-zero padding"
                             + (f", {sorted(longer)} trailing bytes more" if longer else ""))
    return report


def test_same_seed_gives_the_same_bytes_on_every_topic(short_a, short_b):
    # Every topic of the plan carries messages, but for the contacts, which this
    # take-off does not make.
    assert set(short_a.raw) == set(short_b.raw)
    assert set(short_a.plan.topics()) - set(short_a.raw) <= {f"{NS}/ground_truth/touchdown"}
    for topic in short_a.raw:
        a, b = short_a.canonical(topic), short_b.canonical(topic)
        assert len(a) == len(ticks_with(topic, short_a.plan.ticks)) or topic.endswith(
            ("/path", "/ground_truth/touchdown")), topic
        assert a == b, topic
        stripped = ([m.rstrip(b"\0") for m in short_a.raw[topic][1]]
                    == [m.rstrip(b"\0") for m in short_b.raw[topic][1]])
        print(topic, "raw bytes, trailing zeros stripped, equal:", stripped)


def test_other_seed_differs_on_the_noisy_topics_only(short_a, short_other_seed):
    for topic in NOISY_TOPICS:
        a, c = short_a.canonical(topic), short_other_seed.canonical(topic)
        assert len(a) == len(c)
        assert sum(x != y for x, y in zip(a, c)) > 0.5 * len(a), topic
    for topic in SEEDLESS_TOPICS:
        assert short_a.canonical(topic) == short_other_seed.canonical(topic), topic


def test_processes_give_the_same_bytes_as_one_process(short_a, short_processes):
    # The estimator's last report (/diagnostics, at its final tick) holds the counts
    # of the whole run, as the node's own counts do in one process.
    name = f"{NS}/estimator"
    fused = [k for k in short_a.outcome.node_counts[name] if k.endswith(("_accepted", "_rejected"))]
    assert {k: short_processes.outcome.node_counts[name][k] for k in fused} == \
        {k: short_a.outcome.node_counts[name][k] for k in fused}
    assert set(short_processes.raw) == set(short_a.raw)
    for topic, (msgtype, in_process) in short_a.raw.items():
        assert short_processes.raw[topic][0] == msgtype
        assert len(short_processes.raw[topic][1]) == len(in_process), topic
        assert short_processes.canonical(topic) == short_a.canonical(topic), topic
    # What the middleware delivered between processes is canonical CDR, up to the
    # RTPS payload's padding to 4 bytes (NavSatFix: 133 bytes sent as 136).
    for topic, (_, separate) in short_processes.raw.items():
        canonical = short_processes.canonical(topic)
        assert all(padding_only(r, c) for r, c in zip(separate, canonical)), topic
    print("processes bag against canonical CDR:", padding_report(short_processes))
    print("in-process bag against canonical CDR:", padding_report(short_a))


def test_plain_rclpy_in_one_process_gives_the_same_bag_as_the_bus(short_a, short_rclpy):
    assert set(short_rclpy.raw) == set(short_a.raw)
    for topic, (msgtype, items) in short_a.raw.items():
        assert short_rclpy.raw[topic][0] == msgtype
        assert len(short_rclpy.raw[topic][1]) == len(items), topic
        assert short_rclpy.canonical(topic) == short_a.canonical(topic), topic


def test_the_in_process_bag_holds_canonical_cdr(short_a, short_b):
    for run in (short_a, short_b):
        for topic, (_, items) in run.raw.items():
            canonical = run.canonical(topic)
            assert all(padding_only(r, c) for r, c in zip(items, canonical)), (
                topic, padding_report(run))
    assert short_a.raw == short_b.raw


def test_slow_sensors_make_the_estimator_follow_clock_in_one_process_or_many(tmp_path):
    # IMU and gyro at half the control rate: every other tick has no measurement;
    # the command of the tick before announces it to the estimator, which then
    # estimates it at once. One process or many give the same estimates.
    def slow_plan():
        plan = plan_run("mission_noisy", seed=3, duration_s=0.5)
        plan.sections["/**"].update({"imu_rate_hz": 50.0, "gyro_rate_hz": 50.0})
        return plan

    runs = []
    for processes in (False, True):
        plan, out = slow_plan(), tmp_path / f"p{int(processes)}"
        params_file = write_parameter_file(plan, out / "params.yaml")
        runner = run_processes if processes else run_in_process
        runner(plan, params_file, out / "bag", timeout_s=30.0)
        runs.append(Run(plan, out))
    one, many = runs
    topic = f"{NS}/estimate/odom"
    assert len(one.canonical(topic)) == one.plan.ticks  # every tick estimated
    assert many.canonical(topic) == one.canonical(topic)
    imu_rate = one.plan.sections["/**"]["imu_rate_hz"]
    assert len(one.raw[f"{NS}/imu/data"][1]) == samples_over(one.plan.duration_s, imu_rate)


def test_processes_run_completes_every_tick(short_processes):
    # Every output of every tick is in the bag: each stream at every tick, each sensor
    # at the ticks its rate is due.
    plan = short_processes.plan
    info = bag_info(short_processes.bag)
    sent: dict[str, int] = {}
    for tick in range(plan.ticks):
        for _, _, topic in plan.tick_outputs(round(tick * plan.control_period_s * 1e9)):
            sent[topic] = sent.get(topic, 0) + 1
    gps_rate = plan.values("gps")["gps_rate_hz"]
    assert sent[f"{NS}/gps/fix"] == samples_over(plan.duration_s, gps_rate)
    for name in plan.final_topics():
        _, count = info["topics"][name]
        assert count >= sent[name], name


# --- the ROS interface (docs/interface.md) and time -----------------------------------------


def test_every_interface_topic_is_recorded_with_its_type_count_and_qos(noisy):
    info = bag_info(noisy.bag)
    ticks = noisy.plan.ticks
    expected = {name: len(ticks_with(name, ticks)) for name in INTERFACE_TOPICS}
    for sensor in ("gps", "baro"):  # the slower sensors, by time rather than by ticks
        rate = noisy.plan.values(sensor)[f"{sensor}_rate_hz"]
        topic = f"{NS}/{sensors.spec_of(sensor).topic}"
        assert expected[topic] == samples_over(noisy.plan.duration_s, rate), sensor
    expected[f"{NS}/path"] = 1
    for name, msgtype in INTERFACE_TOPICS.items():
        assert name in info["topics"], name
        assert info["topics"][name] == (msgtype, expected[name]), name
    metadata = yaml.safe_load((noisy.bag / "metadata.yaml").read_text())
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"]
           for t in metadata["rosbag2_bagfile_information"]["topics_with_message_count"]}
    for name in INTERFACE_TOPICS:
        assert qos[name] and all(p["reliability"] == "reliable" for p in qos[name]), name
        # Streams are volatile: a tool that joins late gets no history (docs/interface.md,
        # "QoS");
        # only the planned path is latched.
        durability = "transient_local" if name.endswith("/path") else "volatile"
        assert all(p["durability"] == durability for p in qos[name]), name


def test_stamps_are_sim_time_from_zero(noisy):
    ticks = noisy.plan.ticks
    clock = [clock_ns(m) for m in noisy.messages("/clock")]
    assert clock == [k * TICK_NS for k in range(ticks)]
    for name in INTERFACE_TOPICS:
        if name in ("/clock", f"{NS}/rotor_cmd", f"{NS}/path"):
            continue
        stamps = [stamp_ns(m) for m in noisy.messages(name)]
        assert stamps == [k * TICK_NS for k in ticks_with(name, ticks)], name
    gps = [stamp_ns(m) for m in noisy.messages(f"{NS}/gps/fix")]
    gps_period_ns = round(1e9 / noisy.plan.values("gps")["gps_rate_hz"])
    assert gps == list(range(0, clock[-1] + 1, gps_period_ns))
    path = noisy.messages(f"{NS}/path")[0]
    assert stamp_ns(path) == 0
    planned = [stamp_ns(p) for p in path.poses]
    assert planned[0] == 0 and planned == sorted(planned)
    assert planned[-1] <= round(noisy.plan.duration_s * 1e9) + 500_000_000
    # Receive times in the bag are sim time too (not the wall clock), from 0 on.
    log_times = np.array([r.timestamp_ns for r in noisy.records])
    assert log_times.min() == 0
    assert log_times.max() <= clock[-1]
    assert bag_info(noisy.bag)["duration_ns"] <= clock[-1]


# --- quad-ros run ---------------------------------------------------------------------


def test_quad_ros_run_writes_bag_metrics_params_and_plots(noisy):
    assert noisy.code == 0
    out = noisy.out
    assert (out / "bag" / "metadata.yaml").is_file()
    figures = json.loads((out / "metrics.json").read_text())
    for key in ("scenario", "seed", "sim_time_s", "wall_time_s", "real_time_factor",
                "tracking_rmse_m", "tracking_max_error_m", "estimation_rmse_m",
                "final_position_m", "message_counts"):
        assert key in figures, key
    assert figures["scenario"] == "mission_noisy" and figures["seed"] == 0
    assert 0 < figures["wall_time_s"] < noisy.wall_s
    assert figures["real_time_factor"] == pytest.approx(
        figures["sim_time_s"] / figures["wall_time_s"], rel=1e-9)
    assert len(figures["final_position_m"]) == 3
    counts = {name: count for name, (_, count) in bag_info(out / "bag")["topics"].items()}
    assert figures["message_counts"] == counts
    params = yaml.safe_load((out / "params.yaml").read_text())
    shared = params["/**"]["ros__parameters"]
    assert shared["run_seed"] == 0 and shared["scenario"]["name"] == "mission_noisy"
    assert params["/**/plant"]["ros__parameters"]["wind"]["enabled"] is True
    plots = sorted((out / "plots").glob("*.png"))
    assert {p.name for p in plots} >= {"trajectory_3d.png", "errors.png", "inputs.png",
                                       "estimate.png", "wind.png"}
    for plot in plots:
        assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and plot.stat().st_size > 10_000
    assert "mission_noisy (seed 0)" in noisy.stdout


def test_metrics_json_equals_the_array_figures_of_every_recorded_tick(noisy):
    """What ``quad-ros run`` streams from the bag equals the array functions on the
    run's ticks, rebuilt here from the whole bag in memory by stamp lookups."""
    truth = noisy.messages(f"{NS}/ground_truth/odom")
    parts = {name: {stamp_ns(m): m for m in noisy.messages(f"{NS}/{name}")}
             for name in ("reference", "rotor_cmd", "estimate/odom")}
    ticks = [m for m in truth if all(stamp_ns(m) in by_stamp for by_stamp in parts.values())]
    assert len(ticks) == noisy.plan.ticks
    stamps = [stamp_ns(m) for m in ticks]
    time_s = np.array(stamps, dtype=float) * 1e-9
    state = np.array([state_of(m) for m in ticks])
    points = [parts["reference"][s].points[0] for s in stamps]
    reference = np.array([[p.transforms[0].translation.x, p.transforms[0].translation.y,
                           p.transforms[0].translation.z] for p in points])
    gamma = np.array([np.asarray(parts["rotor_cmd"][s].velocity) ** 2 for s in stamps])
    estimates = [parts["estimate/odom"][s] for s in stamps]
    estimate = np.array([state_of(m) for m in estimates])
    covariance = np.array([covariance_of(m, x) for m, x in zip(estimates, estimate)])
    vehicle = VehicleParams.from_params(node_parameters(noisy.plan.sections, "plant"))
    # The plant's contacts with the ground, each with the first tick at or after it.
    contacts = np.full((len(stamps), 4), np.nan)
    for contact in noisy.messages(f"{NS}/ground_truth/touchdown"):
        k = int(np.searchsorted(stamps, stamp_ns(contact)))
        if np.isnan(contacts[k, 0]):
            v = contact.vector
            contacts[k] = (stamp_ns(contact) * 1e-9, v.x, v.y, v.z)
    assert np.isfinite(contacts[:, 0]).sum() >= 1  # it landed
    expected = {
        **metrics.tracking_metrics(state[:, 0:3], reference),
        **metrics.estimation_metrics(state, estimate, covariance),
        **metrics.landing_metrics(time_s, state, reference[-1], contacts),
        "input_saturation_pct": metrics.saturation_pct(gamma, vehicle.gamma_min,
                                                       vehicle.gamma_max, state[:, 2]),
    }
    written = json.loads((noisy.out / "metrics.json").read_text())
    for key, value in expected.items():
        assert written[key] == pytest.approx(value, rel=1e-9, abs=1e-300), key
    assert written["final_position_m"] == pytest.approx(list(state[-1, 0:3]), rel=1e-12)

    # The series kept for the plots: evenly thinned, the first and last tick kept.
    plot_ticks = 100
    recorded = read_run(noisy.bag, scenario="mission_noisy", seed=0, vehicle=vehicle,
                        plot_ticks=plot_ticks)
    # Thinned by a whole stride: between half the ticks asked for and one more (the last).
    assert recorded.ticks == len(ticks)
    assert plot_ticks // 2 <= len(recorded.time_s) <= plot_ticks + 1
    index = np.rint(recorded.time_s / noisy.plan.control_period_s).astype(int)
    assert index[0] == 0 and recorded.time_s[-1] == time_s[-1]
    assert set(np.diff(index[:-1])) == {recorded.stride}
    assert np.array_equal(recorded.state, state[index])
    figures = recorded.metrics()
    assert all(figures[key] == written[key] for key in expected), "thinning changed a figure"


# --- Ctrl-C ------------------------------------------------------------------------------

#: Which signal each interrupted run gets, and when (sim seconds into the flight,
#: as a probe on its /clock sees them): Ctrl-C at two moments, and a SIGTERM.
INTERRUPTS = ((signal.SIGINT, 2.0), (signal.SIGINT, 3.0), (signal.SIGTERM, 2.5))


def sim_time_into(run: dict):
    """A /clock callback keeping the latest sim time in ``run["t"]`` (one parameter:
    rclpy passes the message info to callbacks that take two)."""
    def on_clock(msg) -> None:
        run["t"] = clock_ns(msg) * 1e-9

    return on_clock


@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """``quad-ros run mission_noisy`` in three processes (own domains), each sent one
    signal once its /clock has passed a given sim time."""
    import rclpy
    from domain_coordinator import domain_id
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock

    runs = []
    domains = contextlib.ExitStack()
    probes = []
    try:
        for k, (signum, at_s) in enumerate(INTERRUPTS):
            domain = domains.enter_context(domain_id())
            out = tmp_path_factory.mktemp(f"interrupted_{k}") / "out"
            context = rclpy.Context()
            rclpy.init(context=context, domain_id=domain)
            probe = Node("interrupt_probe", context=context)
            run = {"out": out, "signal": signum, "at_s": at_s, "sent": False, "t": -1.0}
            probe.create_subscription(Clock, "/clock", sim_time_into(run), 10)
            probes.append((context, probe))
            run["child"] = subprocess.Popen(
                [sys.executable, "-m", "quad_ros.cli", "run", "mission_noisy", "--out",
                 str(out), "--quiet", "--no-plots"],
                cwd=ROOT, env=subprocess_env(domain), stdin=subprocess.DEVNULL,
                stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                # As from a terminal, whatever the test runner's own SIGINT disposition is.
                preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
            runs.append(run)
        from quad_ros.ros.executor import make_executor
        executors = []
        for context, probe in probes:
            executor = make_executor(context)
            executor.add_node(probe)
            executors.append(executor)
        deadline = time.perf_counter() + 120
        while not all(r["sent"] for r in runs):
            assert time.perf_counter() < deadline, [r["t"] for r in runs]
            for executor in executors:
                executor.spin_once(timeout_sec=0.01)
            for r in runs:
                if not r["sent"] and r["t"] >= r["at_s"]:
                    r["child"].send_signal(r["signal"])
                    r["sent"] = True
        for r in runs:
            r["stdout"], r["stderr"] = r["child"].communicate(timeout=60)
            r["code"] = r["child"].returncode
    finally:
        for r in runs:
            if r["child"].poll() is None:
                r["child"].kill()
        for context, probe in probes:
            probe.destroy_node()
            rclpy.try_shutdown(context=context)
        domains.close()
    return runs


def check_left_by_the_signal(r) -> None:
    """The run flew past the moment the probe saw (the plant's own time, which put it
    on /clock), and its bag holds every tick up to where it stopped."""
    assert (r["out"] / "bag" / "metadata.yaml").is_file(), f"exit code {r['code']}"
    check_interrupted_run(r["out"], plan_run("mission_noisy"), flown_at_least_s=r["at_s"])


def test_ctrl_c_leaves_a_readable_bag(interrupted):
    for r in interrupted:
        if r["signal"] == signal.SIGINT:
            check_left_by_the_signal(r)


def test_ctrl_c_and_sigterm_exit_130_and_143_with_metrics_and_no_traceback(interrupted):
    for r in interrupted:
        assert r["code"] == 128 + r["signal"], r["stderr"][-2000:]
        assert "Traceback" not in r["stderr"] and "Error occurred at" not in r["stderr"]
        assert "[FATAL]" not in r["stderr"]
        figures = json.loads((r["out"] / "metrics.json").read_text())
        assert figures["interrupted"] is True


def test_sigterm_leaves_a_readable_bag(interrupted):
    for r in interrupted:
        if r["signal"] == signal.SIGTERM:
            check_left_by_the_signal(r)


# --- real time ---------------------------------------------------------------------------


class ClockProbe:
    """Wall-clock arrival time of every ``/clock`` message, in its own context and thread."""

    def __init__(self) -> None:
        import rclpy  # noqa: PLC0415
        from rclpy.executors import SingleThreadedExecutor  # noqa: PLC0415
        from rclpy.node import Node  # noqa: PLC0415
        from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: PLC0415
        from rosgraph_msgs.msg import Clock  # noqa: PLC0415

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context)
        self.node = Node("pace_probe", context=self.context)
        self.arrivals: list[tuple[int, float]] = []
        self.node.create_subscription(
            Clock, "/clock", lambda m: self.arrivals.append(
                (clock_ns(m), time.perf_counter())),
            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)
        self.stop = threading.Event()
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self) -> None:
        while not self.stop.is_set():
            self.executor.spin_once(timeout_sec=0.05)

    def close(self) -> None:
        self.stop.set()
        self.thread.join()
        self.executor.shutdown()
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


#: Real-time pacing tolerances: the /clock rate within 2 % of the wall clock's,
#: no tick more than 50 ms off the fitted line, first to last tick within 0.1 s of 2 s.
PACE_RATE_TOLERANCE = 0.02
PACE_JITTER_S = 0.05


def test_realtime_paces_sim_time_to_the_wall_clock(tmp_path):
    # The module's fixtures hold some 10⁵ messages read from bags: keep the garbage
    # collector from walking them in the middle of the paced run.
    gc.collect()
    gc.freeze()
    probe = ClockProbe()
    try:
        run, code, _ = fly_cli("mission_noisy", tmp_path / "out", "--realtime",
                               "--duration", "2", "--no-plots")
    finally:
        probe.close()
        gc.unfreeze()
    assert code == 0
    assert run.plan.sections["/**/plant"]["lockstep"] is False
    sim = np.array([a[0] for a in probe.arrivals]) * 1e-9
    wall = np.array([a[1] for a in probe.arrivals])
    # The probe is discovered while the graph starts, on a loaded machine up to
    # some tenths of a second into the flight; the fit needs a second of ticks.
    assert len(sim) >= 100 and sim[-1] == pytest.approx(2.0, abs=1e-9)
    slope, intercept = np.polyfit(sim, wall, 1)
    jitter = np.max(np.abs(wall - (slope * sim + intercept)))
    span = wall[-1] - wall[0]
    figures = json.loads((run.out / "metrics.json").read_text())
    print(f"wall seconds per sim second {slope:.4f}, max deviation {1000 * jitter:.1f} ms, "
          f"span {span:.3f} s for {sim[-1] - sim[0]:.2f} s, "
          f"real_time_factor {figures['real_time_factor']:.3f}")
    assert abs(slope - 1.0) < PACE_RATE_TOLERANCE
    assert jitter < PACE_JITTER_S
    assert abs(span - (sim[-1] - sim[0])) < 0.1
    assert figures["real_time_factor"] == pytest.approx(1.0, abs=0.1)
    assert figures["sim_time_s"] == pytest.approx(2.0, abs=1e-9)


@pytest.mark.parametrize("processes", [False, True], ids=["one_process", "processes"])
def test_in_real_time_on_a_busy_machine_no_node_falls_behind_for_good(tmp_path, processes):
    """The plant paces ticks to the wall clock and waits for no one while both cores
    spin: a node that falls behind acts on each tick it can, without an input it
    lost and passing over ticks all of whose inputs it lost, so it catches up and
    each stream goes on to the end."""
    plan = plan_run("mission_noisy", duration_s=6.0, realtime=True)
    with busy_cores():
        outcome = graph.run(plan, tmp_path, processes=processes, progress=False)
    assert outcome.ended is None and not outcome.interrupted
    end_ns = round(plan.duration_s * 1e9)
    last: dict[str, int] = {}
    count: dict[str, set[int]] = {}
    for record in read_bag(tmp_path / "bag", topics=list(PER_TICK_TOPICS)):
        stamp = stamp_ns(record.message)
        last[record.topic] = max(last.get(record.topic, -1), stamp)
        count.setdefault(record.topic, set()).add(stamp)
    skipped = {name: counts.get("ticks_skipped", 0)
               for name, counts in outcome.node_counts.items()}
    print(f"ticks per topic {({t: len(s) for t, s in count.items()})}, skipped {skipped}")
    for topic in PER_TICK_TOPICS:
        # The last of the plant's ticks answered, not a stream stopped seconds before.
        assert last[topic] >= end_ns - 20 * TICK_NS, (topic, last[topic] * 1e-9)
    assert len(count[f"{NS}/ground_truth/odom"]) == plan.ticks  # the plant never waits
    assert Run(plan, tmp_path, outcome).result().metrics()["tracking_rmse_m"] < 0.5
