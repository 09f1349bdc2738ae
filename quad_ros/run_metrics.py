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

"""Figures of a graph run, measured from the messages it recorded.

The bag is read back (deserialised by rosbags, independently of rclpy) into
the same time series the core closed loop produces, so one set of metric and
plot functions serves both. Ticks are matched by header stamp, the command's
too (``rotor_cmd`` is stamped with the tick it answers); where a tick was
offered again, the first message of each stamp counts.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from .bag import read_bag
from .core.frames import quaternion_to_euler, rotation_matrix
from .core.params import VehicleParams
from .core.simulation import SimulationResult


def _stamp_ns(msg: Any) -> int:
    stamp = msg.header.stamp
    return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)


def state_of(msg: Any) -> np.ndarray:
    """12-state vector of an Odometry message (world velocity, ZYX Euler)."""
    pose, twist = msg.pose.pose, msg.twist.twist
    o = pose.orientation
    roll, pitch, yaw = quaternion_to_euler(o.x, o.y, o.z, o.w)
    R = np.array(rotation_matrix(roll, pitch, yaw))
    v = R @ [twist.linear.x, twist.linear.y, twist.linear.z]
    return np.array([pose.position.x, pose.position.y, pose.position.z, *v, roll, pitch, yaw,
                     twist.angular.x, twist.angular.y, twist.angular.z])


def covariance_of(msg: Any, state: np.ndarray) -> np.ndarray:
    """12×12 covariance from an Odometry's pose and twist blocks (cross blocks lost: zero)."""
    P = np.zeros((12, 12))
    pose = np.asarray(msg.pose.covariance, dtype=float).reshape(6, 6)
    index = [0, 1, 2, 6, 7, 8]
    P[np.ix_(index, index)] = pose
    twist = np.asarray(msg.twist.covariance, dtype=float).reshape(6, 6)
    R = np.array(rotation_matrix(*state[6:9]))
    P[3:6, 3:6] = R @ twist[0:3, 0:3] @ R.T
    P[3:6, 9:12] = R @ twist[0:3, 3:6]
    P[9:12, 3:6] = P[3:6, 9:12].T
    P[9:12, 9:12] = twist[3:6, 3:6]
    return P


def result_from_bag(bag_path: str | Path, *, scenario: str, seed: int, vehicle: VehicleParams,
                    namespace: str = "/quad", wall_time_s: float = 0.0) -> SimulationResult:
    """Rebuild the run's time series from its bag, one sample per tick of ground truth."""
    messages = read_bag(bag_path)
    by_topic: dict[str, list[Any]] = {}
    for record in messages:
        by_topic.setdefault(record.topic, []).append(record.message)
    counts = {topic: len(items) for topic, items in by_topic.items()}
    for topic, items in by_topic.items():
        if items and hasattr(items[0], "header"):
            by_topic[topic] = list(_first_per_stamp(items))

    truth = by_topic.get(f"{namespace}/ground_truth/odom", [])
    if not truth:
        raise ValueError(f"{bag_path}: no ground truth recorded")
    stamps = [_stamp_ns(m) for m in truth]
    n = len(truth)
    state = np.array([state_of(m) for m in truth])

    reference = np.full((n, 12), np.nan)
    ref_by_stamp = {_stamp_ns(m): m for m in by_topic.get(f"{namespace}/reference", [])}
    for k, stamp in enumerate(stamps):
        msg = ref_by_stamp.get(stamp)
        if msg is not None:
            point = msg.points[0]
            t, v = point.transforms[0].translation, point.velocities[0].linear
            reference[k, 0:6] = [t.x, t.y, t.z, v.x, v.y, v.z]
    gamma = np.full((n, 4), np.nan)
    commands = {_stamp_ns(m): m for m in by_topic.get(f"{namespace}/rotor_cmd", [])}
    for k, stamp in enumerate(stamps):
        msg = commands.get(stamp)
        if msg is not None and len(msg.velocity) == 4:
            gamma[k] = np.asarray(msg.velocity, dtype=float) ** 2
    wind = np.zeros((n, 3))
    wind_by_stamp = {_stamp_ns(m): m for m in by_topic.get(f"{namespace}/wind", [])}
    for k, stamp in enumerate(stamps):
        msg = wind_by_stamp.get(stamp)
        if msg is not None:
            wind[k] = [msg.vector.x, msg.vector.y, msg.vector.z]

    estimate = covariance = None
    estimates = {_stamp_ns(m): m for m in by_topic.get(f"{namespace}/estimate/odom", [])}
    if estimates:
        estimate = np.full((n, 12), np.nan)
        covariance = np.tile(np.eye(12), (n, 1, 1))
        for k, stamp in enumerate(stamps):
            msg = estimates.get(stamp)
            if msg is not None:
                estimate[k] = state_of(msg)
                covariance[k] = covariance_of(msg, estimate[k])
    time_s = np.array(stamps, dtype=float) * 1e-9
    complete = ~np.isnan(reference[:, 0]) & ~np.isnan(gamma[:, 0])
    if estimate is not None:
        complete &= ~np.isnan(estimate[:, 0])
    keep = np.flatnonzero(complete)
    landing = reference[keep[-1], 0:3] if keep.size else state[-1, 0:3]
    pick = (lambda a: None if a is None else a[keep])
    return SimulationResult(
        scenario=scenario, seed=seed, time_s=time_s[keep], state=state[keep],
        reference=reference[keep], gamma=gamma[keep], wind_mps=wind[keep],
        estimate=pick(estimate), covariance=pick(covariance), vehicle=vehicle,
        landing_target_m=np.asarray(landing), wall_time_s=wall_time_s,
        extra={"message_counts": counts})


def _first_per_stamp(messages: list[Any]):
    """The messages of a topic, each stamp once (the first), in order."""
    seen: set[int] = set()
    for msg in messages:
        stamp = _stamp_ns(msg)
        if stamp not in seen:
            seen.add(stamp)
            yield msg
