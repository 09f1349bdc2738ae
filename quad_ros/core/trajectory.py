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

"""Reference trajectories: the course mission, a hover and a horizontal circle (docs/model.md).

A trajectory is a chain of segments laid end to end in time: holds, straight
lines and circular arcs. Every moving segment starts and ends at rest and moves
along its path with a :class:`RestToRestProfile`, whose speed ramps are raised
cosines. Position, velocity and acceleration are therefore continuous
everywhere, and the acceleration never exceeds ``max_acceleration_mps2`` (on an
arc the tangential ramp is softened so that tangential and centripetal parts
together stay within it).

Segments are built once; :meth:`Trajectory.sample` finds the active one by
bisection and evaluates a few float expressions, cheap enough for the 100 Hz
reference loop. World frame ENU (z up), SI units.
"""

from __future__ import annotations

import bisect
import math
from typing import Any, Mapping, NamedTuple, Sequence

from quad_ros.core.params.getters import (ParameterError, get_float, get_positive, get_str,
                                          get_vector)

Vector3 = tuple[float, float, float]
_ZERO: Vector3 = (0.0, 0.0, 0.0)

#: Values of the ``trajectory`` parameter.
TRAJECTORY_KINDS = ("mission", "hover", "circle")


class Setpoint(NamedTuple):
    """What the controller tracks at one instant, world ENU.

    Attributes
    ----------
    position_m : (3,) position, m.
    velocity_mps : (3,) velocity feed-forward, m/s.
    acceleration_mps2 : (3,) acceleration feed-forward, m/s².
    yaw_rad : heading ψ, rad.
    """

    position_m: Vector3
    velocity_mps: Vector3
    acceleration_mps2: Vector3
    yaw_rad: float


# --- distance against time ----------------------------------------------------------


class RestToRestProfile:
    """Distance along a path against time, from rest over ``length_m`` back to rest.

    The speed rises as a raised cosine ``v(t) = V/2·(1 − cos(πt/T_r))`` over
    ``T_r = πV/(2·a_peak)``, so the acceleration ``a_peak·sin(πt/T_r)`` starts and
    ends at zero and peaks at ``a_peak``; it then cruises at V and falls back
    symmetrically. A path too short to reach the cruise speed lowers V to
    ``sqrt(2·a_peak·L/π)`` and has no cruise. The duration is ``L/V + T_r``.

    Parameters
    ----------
    length_m : path length L ≥ 0, m.
    cruise_speed_mps : wanted cruise speed V > 0, m/s.
    peak_acceleration_mps2 : a_peak > 0, m/s².
    """

    def __init__(self, length_m: float, cruise_speed_mps: float,
                 peak_acceleration_mps2: float) -> None:
        if not (math.isfinite(length_m) and length_m >= 0.0):
            raise ValueError(f"path length must be finite and >= 0, got {length_m}")
        if not (math.isfinite(cruise_speed_mps) and cruise_speed_mps > 0.0):
            raise ValueError(f"cruise speed must be finite and > 0, got {cruise_speed_mps}")
        if not (math.isfinite(peak_acceleration_mps2) and peak_acceleration_mps2 > 0.0):
            raise ValueError(f"acceleration must be finite and > 0, got {peak_acceleration_mps2}")
        speed = cruise_speed_mps
        ramp_s = math.pi * speed / (2.0 * peak_acceleration_mps2)
        if speed * ramp_s > length_m:  # the two ramps alone would overshoot L
            speed = math.sqrt(2.0 * peak_acceleration_mps2 * length_m / math.pi)
            ramp_s = math.pi * speed / (2.0 * peak_acceleration_mps2)
        self.length_m = float(length_m)
        self.peak_speed_mps = speed
        self.peak_acceleration_mps2 = float(peak_acceleration_mps2)
        self.ramp_s = ramp_s
        self.cruise_s = max(0.0, length_m / speed - ramp_s) if speed > 0.0 else 0.0
        self.duration_s = 2.0 * ramp_s + self.cruise_s
        self._omega = math.pi / ramp_s if ramp_s > 0.0 else 0.0

    def _ramp_up(self, t_s: float) -> tuple[float, float, float]:
        w, half_v = self._omega, 0.5 * self.peak_speed_mps
        sin_wt = math.sin(w * t_s)
        return (half_v * (t_s - sin_wt / w), half_v * (1.0 - math.cos(w * t_s)),
                half_v * w * sin_wt)

    def at(self, t_s: float) -> tuple[float, float, float]:
        """Distance (m), speed (m/s) and acceleration (m/s²) along the path at ``t_s`` s."""
        if t_s <= 0.0:
            return 0.0, 0.0, 0.0
        if t_s >= self.duration_s:
            return self.length_m, 0.0, 0.0
        if t_s < self.ramp_s:
            return self._ramp_up(t_s)
        speed = self.peak_speed_mps
        into_ramp_down = t_s - self.ramp_s - self.cruise_s
        if into_ramp_down <= 0.0:
            return 0.5 * speed * self.ramp_s + speed * (t_s - self.ramp_s), speed, 0.0
        # The slow-down mirrors the speed-up in time about the end.
        remaining, v, a = self._ramp_up(self.ramp_s - into_ramp_down)
        return self.length_m - remaining, v, -a


# --- segments -----------------------------------------------------------------------


def _as_vector(values: Sequence[float]) -> Vector3:
    x, y, z = (float(v) for v in values)
    return (x, y, z)


def _unit(vector: Sequence[float]) -> Vector3:
    x, y, z = _as_vector(vector)
    norm = math.sqrt(x * x + y * y + z * z)
    if not norm > 0.0:
        raise ValueError(f"direction {vector} has no length")
    return (x / norm, y / norm, z / norm)


class Hold:
    """Stay at ``position_m`` (3,) m for ``duration_s`` s."""

    def __init__(self, position_m: Sequence[float], duration_s: float, label: str = "hold") -> None:
        if not (math.isfinite(duration_s) and duration_s >= 0.0):
            raise ValueError(f"hold duration must be finite and >= 0, got {duration_s}")
        self.label = label
        self.start_m = self.end_m = _as_vector(position_m)
        self.duration_s = float(duration_s)
        self.key_points: tuple[Vector3, ...] = ()

    def sample(self, t_s: float) -> tuple[Vector3, Vector3, Vector3]:
        """Position (m), velocity (m/s), acceleration (m/s²) at local time ``t_s``."""
        return self.start_m, _ZERO, _ZERO


class Line:
    """Straight line from ``start_m`` to ``end_m`` (3,) m, rest to rest.

    Parameters
    ----------
    start_m, end_m : (3,) end points, m.
    cruise_speed_mps : speed on the straight part, m/s.
    max_acceleration_mps2 : peak of the speed ramps, m/s².
    """

    def __init__(self, start_m: Sequence[float], end_m: Sequence[float], cruise_speed_mps: float,
                 max_acceleration_mps2: float, label: str = "line") -> None:
        self.label = label
        self.start_m, self.end_m = _as_vector(start_m), _as_vector(end_m)
        delta = [b - a for a, b in zip(self.start_m, self.end_m)]
        length = math.sqrt(sum(d * d for d in delta))
        self.direction: Vector3 = _unit(delta) if length > 0.0 else _ZERO
        self.profile = RestToRestProfile(length, cruise_speed_mps, max_acceleration_mps2)
        self.duration_s = self.profile.duration_s
        self.key_points: tuple[Vector3, ...] = (self.end_m,)

    def sample(self, t_s: float) -> tuple[Vector3, Vector3, Vector3]:
        """Position (m), velocity (m/s), acceleration (m/s²) at local time ``t_s``."""
        s, v, a = self.profile.at(t_s)
        (x, y, z), (ux, uy, uz) = self.start_m, self.direction
        return ((x + s * ux, y + s * uy, z + s * uz), (v * ux, v * uy, v * uz),
                (a * ux, a * uy, a * uz))


class Arc:
    """Circular arc about ``center_m``, counter-clockwise seen from the tip of ``axis``.

    It starts at ``center_m + radius_m·e1`` with ``e1`` the part of
    ``start_direction`` perpendicular to the axis, turns towards ``e2 = axis × e1``
    and sweeps ``sweep_rad``. The speed ramps use the tangential acceleration
    ``sqrt(a_max² − (V²/r)²)``, so the whole acceleration (tangential plus the
    centripetal ``v²/r``) never exceeds ``a_max``.

    Parameters
    ----------
    center_m : (3,) centre, m.
    radius_m : radius r > 0, m.
    axis : (3,) rotation axis (any length).
    start_direction : (3,) from the centre towards the first point (any length).
    sweep_rad : angle flown > 0, rad (2π per lap).
    cruise_speed_mps : speed V on the constant part, m/s; needs V²/r < a_max.
    max_acceleration_mps2 : bound a_max on the whole acceleration, m/s².

    Raises
    ------
    ValueError
        On a degenerate geometry or when V²/r ≥ a_max.
    """

    def __init__(self, center_m: Sequence[float], radius_m: float, axis: Sequence[float],
                 start_direction: Sequence[float], sweep_rad: float, cruise_speed_mps: float,
                 max_acceleration_mps2: float, label: str = "arc") -> None:
        if not (math.isfinite(radius_m) and radius_m > 0.0):
            raise ValueError(f"arc radius must be finite and > 0, got {radius_m}")
        if not (math.isfinite(sweep_rad) and sweep_rad > 0.0):
            raise ValueError(f"arc sweep must be finite and > 0, got {sweep_rad}")
        centripetal = cruise_speed_mps ** 2 / radius_m
        if not centripetal < max_acceleration_mps2:
            raise ValueError(f"centripetal acceleration {centripetal:.4g} m/s^2 reaches the "
                             f"limit {max_acceleration_mps2} m/s^2")
        nx, ny, nz = _unit(axis)
        dx, dy, dz = _as_vector(start_direction)
        along = dx * nx + dy * ny + dz * nz
        e1 = _unit((dx - along * nx, dy - along * ny, dz - along * nz))
        self.label = label
        self.center_m = _as_vector(center_m)
        self.radius_m = float(radius_m)
        self.sweep_rad = float(sweep_rad)
        self._e1 = e1
        self._e2 = (ny * e1[2] - nz * e1[1], nz * e1[0] - nx * e1[2], nx * e1[1] - ny * e1[0])
        tangential = math.sqrt(max_acceleration_mps2 ** 2 - centripetal ** 2)
        self.profile = RestToRestProfile(radius_m * sweep_rad, cruise_speed_mps, tangential)
        self.duration_s = self.profile.duration_s
        self.start_m = self.point(0.0)
        self.end_m = self.point(sweep_rad)
        quarter_turns = [k * 0.5 * math.pi for k in range(1, int(sweep_rad / (0.5 * math.pi)) + 1)]
        self.key_points = tuple(self.point(angle) for angle in quarter_turns
                                if angle < sweep_rad - 1e-9) + (self.end_m,)

    def point(self, angle_rad: float) -> Vector3:
        """Position (3,) m on the circle ``angle_rad`` rad from the start."""
        c, s, r = math.cos(angle_rad), math.sin(angle_rad), self.radius_m
        (e1x, e1y, e1z), (e2x, e2y, e2z), (cx, cy, cz) = self._e1, self._e2, self.center_m
        return (cx + r * (c * e1x + s * e2x), cy + r * (c * e1y + s * e2y),
                cz + r * (c * e1z + s * e2z))

    def sample(self, t_s: float) -> tuple[Vector3, Vector3, Vector3]:
        """Position (m), velocity (m/s), acceleration (m/s²) at local time ``t_s``."""
        s, v, a = self.profile.at(t_s)
        r = self.radius_m
        angle = s / r
        c, sn = math.cos(angle), math.sin(angle)
        (e1x, e1y, e1z), (e2x, e2y, e2z), (cx, cy, cz) = self._e1, self._e2, self.center_m
        outward = (c * e1x + sn * e2x, c * e1y + sn * e2y, c * e1z + sn * e2z)
        tangent = (c * e2x - sn * e1x, c * e2y - sn * e1y, c * e2z - sn * e1z)
        inward = v * v / r  # centripetal magnitude, towards the centre
        return ((cx + r * outward[0], cy + r * outward[1], cz + r * outward[2]),
                (v * tangent[0], v * tangent[1], v * tangent[2]),
                (a * tangent[0] - inward * outward[0], a * tangent[1] - inward * outward[1],
                 a * tangent[2] - inward * outward[2]))


Segment = Hold | Line | Arc


# --- the trajectory -----------------------------------------------------------------


class Trajectory:
    """Segments flown one after the other, sampled by time.

    Before ``t = 0`` it gives the first setpoint; from ``duration_s`` on it holds
    the last position with zero velocity and acceleration. Segments of zero
    duration (a zero-length line, a zero hold) are dropped.

    Parameters
    ----------
    segments : at least one :class:`Hold`, :class:`Line` or :class:`Arc`; each
        should start where the one before it ends.
    yaw_rad : heading held throughout, rad.
    """

    def __init__(self, segments: Sequence[Segment], yaw_rad: float = 0.0) -> None:
        if not segments:
            raise ValueError("a trajectory needs at least one segment")
        self.yaw_rad = float(yaw_rad)
        self._initial = Setpoint(segments[0].start_m, _ZERO, _ZERO, self.yaw_rad)
        self._final = Setpoint(segments[-1].end_m, _ZERO, _ZERO, self.yaw_rad)
        self.segments: tuple[Segment, ...] = tuple(s for s in segments if s.duration_s > 0.0)
        starts, clock = [], 0.0
        for segment in self.segments:
            starts.append(clock)
            clock += segment.duration_s
        #: Start time of each kept segment, s.
        self.segment_start_times_s: tuple[float, ...] = tuple(starts)
        #: Total duration, s.
        self.duration_s = clock
        points = [segments[0].start_m]
        for segment in segments:
            for point in segment.key_points:
                if math.dist(point, points[-1]) > 1e-12:
                    points.append(point)
        #: Key points in flight order: start, segment ends, quarter turns on arcs, m.
        self.waypoints: tuple[Vector3, ...] = tuple(points)

    def segment_index(self, t_s: float) -> int:
        """Index into :attr:`segments` flown at ``t_s`` (clamped to the first and last)."""
        return max(0, bisect.bisect_right(self.segment_start_times_s, t_s) - 1)

    def sample(self, t_s: float) -> Setpoint:
        """The setpoint at time ``t_s`` s from the start of the trajectory.

        Raises
        ------
        ValueError
            If ``t_s`` is NaN or infinite.
        """
        if not math.isfinite(t_s):
            raise ValueError(f"trajectory time must be finite, got {t_s}")
        if t_s >= self.duration_s:
            return self._final
        if t_s <= 0.0:
            return self._initial
        index = bisect.bisect_right(self.segment_start_times_s, t_s) - 1
        position, velocity, acceleration = self.segments[index].sample(
            t_s - self.segment_start_times_s[index])
        return Setpoint(position, velocity, acceleration, self.yaw_rad)

    def path(self, step_s: float) -> list[tuple[float, Vector3]]:
        """The planned path as ``(t s, position (3,) m)`` every ``step_s`` s, end included."""
        if not (math.isfinite(step_s) and step_s > 0.0):
            raise ValueError(f"path step must be finite and > 0, got {step_s}")
        count = int(math.floor(self.duration_s / step_s + 1e-9))
        times = [k * step_s for k in range(count + 1)]
        if self.duration_s - times[-1] > 1e-9:
            times.append(self.duration_s)
        return [(t, self.sample(t).position_m) for t in times]


# --- the three trajectories ---------------------------------------------------------


def mission_trajectory(
    *,
    start_m: Sequence[float] = (0.0, 0.0, 0.0),
    climb_to_m: Sequence[float] = (0.0, 0.0, 5.0),
    hold_s: float = 5.0,
    circle_center_m: Sequence[float] = (0.0, 0.0, 5.0),
    circle_radius_m: float = 2.5,
    circle_axis: Sequence[float] = (1.0, 0.0, 0.0),
    circle_start_direction: Sequence[float] = (0.0, 1.0, 0.0),
    circle_laps: float = 1.0,
    after_circle_m: Sequence[float] = (2.5, 2.5, 2.5),
    landing_m: Sequence[float] = (2.5, 2.5, 0.0),
    final_hold_s: float = 3.0,
    cruise_speed_mps: float = 0.5,
    max_acceleration_mps2: float = 0.25,
    descent_speed_mps: float = 0.1,
    yaw_rad: float = 0.0,
) -> Trajectory:
    """The course path (docs/model.md, "Paths"); points in m, times in s, speeds in m/s.

    Climb to ``climb_to_m``, hold ``hold_s``, fly to the circle's entry point
    ``circle_center_m + circle_radius_m·circle_start_direction``, fly
    ``circle_laps`` laps counter-clockwise about ``circle_axis``, fly to
    ``after_circle_m``, descend to ``landing_m`` at ``descent_speed_mps`` and hold
    there ``final_hold_s``. Every leg starts and ends at rest; the descent
    reaches its constant speed within a few centimetres and slows back to rest
    over the last few, touching ``landing_m`` at zero speed.
    """
    speed, accel = cruise_speed_mps, max_acceleration_mps2
    circle = Arc(circle_center_m, circle_radius_m, circle_axis, circle_start_direction,
                 2.0 * math.pi * circle_laps, speed, accel, label="circle")
    return Trajectory([
        Line(start_m, climb_to_m, speed, accel, label="climb"),
        Hold(climb_to_m, hold_s, label="hold"),
        Line(climb_to_m, circle.start_m, speed, accel, label="to circle"),
        circle,
        Line(circle.end_m, after_circle_m, speed, accel, label="to descent"),
        Line(after_circle_m, landing_m, descent_speed_mps, accel, label="descent"),
        Hold(landing_m, final_hold_s, label="landed"),
    ], yaw_rad)


def hover_trajectory(position_m: Sequence[float], duration_s: float,
                     yaw_rad: float = 0.0) -> Trajectory:
    """Hold ``position_m`` (3,) m for ``duration_s`` s at heading ``yaw_rad`` rad."""
    return Trajectory([Hold(position_m, duration_s, label="hover")], yaw_rad)


def circle_trajectory(center_m: Sequence[float], radius_m: float, speed_mps: float,
                      laps: float = 1.0, *, max_acceleration_mps2: float = 0.25,
                      start_m: Sequence[float] | None = None,
                      yaw_rad: float = 0.0) -> Trajectory:
    """Horizontal circle in the plane ``z = center_m[2]``, counter-clockwise seen from above.

    It enters at ``center_m + (radius_m, 0, 0)``; with ``start_m`` given, a straight
    approach from there comes first. The constant part is flown at ``speed_mps``
    (period ``2π·radius_m/speed_mps``); the ramps keep the acceleration within
    ``max_acceleration_mps2``. Lengths in m, speeds in m/s.
    """
    circle = Arc(center_m, radius_m, (0.0, 0.0, 1.0), (1.0, 0.0, 0.0), 2.0 * math.pi * laps,
                 speed_mps, max_acceleration_mps2, label="circle")
    segments: list[Segment] = [circle]
    if start_m is not None:
        segments.insert(0, Line(start_m, circle.start_m, speed_mps, max_acceleration_mps2,
                                label="approach"))
    return Trajectory(segments, yaw_rad)


# --- from parameters ----------------------------------------------------------------


def _point(values: Mapping[str, Any], key: str) -> Vector3:
    """A position (3,) m at or above the ground."""
    point = get_vector(values, key, 3)
    if point[2] < 0.0:
        raise ParameterError(f"parameter '{key}' = {list(point)} lies below the ground (z < 0)")
    return point  # type: ignore[return-value]


def _direction(values: Mapping[str, Any], key: str) -> Vector3:
    """A unit vector from a non-zero (3,) parameter."""
    vector = get_vector(values, key, 3)
    if not any(vector):
        raise ParameterError(f"parameter '{key}' must be a non-zero direction")
    return _unit(vector)


def _check_centripetal(key: str, speed_mps: float, radius_m: float, limit_mps2: float) -> None:
    centripetal = speed_mps ** 2 / radius_m
    if not centripetal < limit_mps2:
        raise ParameterError(
            f"parameter '{key}' = {speed_mps} gives a centripetal acceleration of "
            f"{centripetal:.4g} m/s^2 on the {radius_m} m circle; it must stay below the "
            f"maximum acceleration {limit_mps2} m/s^2")


def _mission_from_params(values: Mapping[str, Any], yaw_rad: float) -> Trajectory:
    p = "mission."
    center = get_vector(values, p + "circle_center_m", 3)
    radius = get_positive(values, p + "circle_radius_m")
    axis = _direction(values, p + "circle_axis")
    start_direction = _direction(values, p + "circle_start_direction")
    if abs(sum(a * d for a, d in zip(axis, start_direction))) > 1e-9:
        raise ParameterError(f"parameter '{p}circle_start_direction' must be perpendicular to "
                             f"'{p}circle_axis'")
    # Lowest point of a circle of unit normal n: centre z minus r·sqrt(1 − n_z²).
    if center[2] - radius * math.sqrt(max(0.0, 1.0 - axis[2] ** 2)) < -1e-12:
        raise ParameterError(f"parameter '{p}circle_radius_m' = {radius} takes the circle "
                             f"below the ground")
    cruise = get_positive(values, p + "cruise_speed_mps")
    accel = get_positive(values, p + "max_acceleration_mps2")
    _check_centripetal(p + "cruise_speed_mps", cruise, radius, accel)
    return mission_trajectory(
        start_m=_point(values, p + "start_m"),
        climb_to_m=_point(values, p + "climb_to_m"),
        hold_s=get_float(values, p + "hold_s", minimum=0.0),
        circle_center_m=center,
        circle_radius_m=radius,
        circle_axis=axis,
        circle_start_direction=start_direction,
        circle_laps=get_positive(values, p + "circle_laps"),
        after_circle_m=_point(values, p + "after_circle_m"),
        landing_m=_point(values, p + "landing_m"),
        final_hold_s=get_float(values, p + "final_hold_s", minimum=0.0),
        cruise_speed_mps=cruise,
        max_acceleration_mps2=accel,
        descent_speed_mps=get_positive(values, p + "descent_speed_mps"),
        yaw_rad=yaw_rad,
    )


def _circle_from_params(values: Mapping[str, Any], yaw_rad: float) -> Trajectory:
    p = "circle."
    radius = get_positive(values, p + "radius_m")
    speed = get_positive(values, p + "speed_mps")
    accel = get_positive(values, p + "max_acceleration_mps2")
    _check_centripetal(p + "speed_mps", speed, radius, accel)
    return circle_trajectory(_point(values, p + "center_m"), radius, speed,
                             get_positive(values, p + "laps"), max_acceleration_mps2=accel,
                             start_m=_point(values, p + "start_m"), yaw_rad=yaw_rad)


class ShiftedTrajectory:
    """A trajectory translated by a constant offset (another vehicle's copy of it).

    Same interface as :class:`Trajectory`: ``duration_s``, ``sample``, ``path``,
    ``waypoints``, ``segment_index``.
    """

    def __init__(self, trajectory: Trajectory, offset_m: Sequence[float]) -> None:
        self.trajectory = trajectory
        self.offset_m = _as_vector(offset_m)
        self.duration_s = trajectory.duration_s
        self.segments = trajectory.segments
        self.waypoints = [self._shift(p) for p in trajectory.waypoints]

    def _shift(self, position: Sequence[float]) -> Vector3:
        ox, oy, oz = self.offset_m
        return (position[0] + ox, position[1] + oy, position[2] + oz)

    def segment_index(self, t_s: float) -> int:
        """Index of the segment flown at ``t_s``."""
        return self.trajectory.segment_index(t_s)

    def sample(self, t_s: float) -> Setpoint:
        """The setpoint at ``t_s``, shifted."""
        point = self.trajectory.sample(t_s)
        return point._replace(position_m=self._shift(point.position_m))

    def path(self, step_s: float) -> list[tuple[float, Vector3]]:
        """The planned path, shifted."""
        return [(t, self._shift(p)) for t, p in self.trajectory.path(step_s)]


def trajectory_from_params(values: Mapping[str, Any]) -> Trajectory | ShiftedTrajectory:
    """Build the trajectory the ``reference`` node's flat parameters describe.

    ``trajectory`` picks ``mission``, ``hover`` or ``circle``; ``yaw_rad`` is the
    heading; the chosen kind reads its own ``mission.*``, ``hover.*`` or
    ``circle.*`` keys (see ``config/default.yaml``). Other keys are ignored.

    Raises
    ------
    ParameterError
        Naming the first missing, mistyped or out-of-range key.
    """
    kind = get_str(values, "trajectory", choices=TRAJECTORY_KINDS)
    yaw_rad = get_float(values, "yaw_rad")
    if kind == "mission":
        trajectory = _mission_from_params(values, yaw_rad)
    elif kind == "circle":
        trajectory = _circle_from_params(values, yaw_rad)
    else:
        trajectory = hover_trajectory(_point(values, "hover.position_m"),
                                      get_positive(values, "hover.duration_s"), yaw_rad)
    offset = get_vector(values, "offset_m", 3) if "offset_m" in values else (0.0, 0.0, 0.0)
    return ShiftedTrajectory(trajectory, offset) if any(offset) else trajectory
