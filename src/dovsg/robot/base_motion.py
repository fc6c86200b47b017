"""Planar motion of a unicycle (differential-drive) base and its odometry drift, pure numpy.

A base pose is ``(x, y, yaw)`` on the floor. A waypoint path is driven as turn-in-place ->
straight -> (optional final turn) per waypoint. The robot believes it executed exactly what it
commanded (that is its odometry); the world applies the command with errors: a wheel scale
error, a heading creep per metre driven and a turn error, each a systematic part drawn once
per robot plus a random walk. So the reported pose drifts from the truth by a few
centimetres and a degree or two per metre, reproducibly from a seed.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from dovsg.types import Pose


@dataclass(frozen=True)
class Waypoint:
    """A target on the floor in the world frame; ``yaw`` None: keep the heading of arrival."""

    x: float
    y: float
    yaw: float | None = None


@dataclass(frozen=True)
class Motion:
    """One primitive in the base frame: a turn in place (radians) or a straight run (metres)."""

    kind: str  # "turn" | "straight" | "arc"
    amount: float  # turn: radians; straight/arc: metres
    curvature: float = 0.0  # arc only: yaw change per metre


def wrap(angle: float) -> float:
    return float((angle + np.pi) % (2 * np.pi) - np.pi)


def pose_to_matrix(x: float, y: float, yaw: float, z: float = 0.0) -> Pose:
    c, s = np.cos(yaw), np.sin(yaw)
    m = np.eye(4)
    m[:2, :2] = [[c, -s], [s, c]]
    m[:3, 3] = [x, y, z]
    return m


def matrix_to_pose(m: Pose) -> tuple[float, float, float]:
    m = np.asarray(m, dtype=np.float64)
    return float(m[0, 3]), float(m[1, 3]), float(np.arctan2(m[1, 0], m[0, 0]))


def plan_waypoints(
    start: tuple[float, float, float], waypoints: Sequence[Waypoint], min_step_m: float = 1e-4
) -> list[Motion]:
    """Turn-straight-turn primitives that take a unicycle from ``start`` through the waypoints."""
    x, y, yaw = start
    out: list[Motion] = []
    for w in waypoints:
        dx, dy = w.x - x, w.y - y
        dist = float(np.hypot(dx, dy))
        if dist > min_step_m:
            heading = float(np.arctan2(dy, dx))
            turn = wrap(heading - yaw)
            if abs(turn) > 1e-9:
                out.append(Motion("turn", turn))
            out.append(Motion("straight", dist))
            x, y, yaw = w.x, w.y, heading
        if w.yaw is not None:
            turn = wrap(w.yaw - yaw)
            if abs(turn) > 1e-9:
                out.append(Motion("turn", turn))
            yaw = w.yaw
    return out


def velocity_motion(linear_mps: float, angular_rps: float, duration_s: float) -> Motion:
    """The arc (or turn) a constant velocity command drives for ``duration_s``."""
    dist = linear_mps * duration_s
    if abs(dist) < 1e-12:
        return Motion("turn", angular_rps * duration_s)
    return Motion("arc", dist, angular_rps / linear_mps)


@dataclass(frozen=True)
class DriftParams:
    translation_per_m: float  # 1-sigma wheel scale error (fraction of distance)
    heading_deg_per_m: float  # 1-sigma heading creep (degrees per metre driven)
    turn_fraction: float  # 1-sigma turn error (fraction of the commanded turn)
    systematic_share: float = 0.7  # share of the variance drawn once per robot (calibration)


class DriftModel:
    """Turns commanded motions into executed ones; reproducible from ``seed``."""

    def __init__(self, params: DriftParams | None, seed: int) -> None:
        self.params = params
        self._rng = np.random.default_rng([seed, 5])
        if params is None:
            self._bias = np.zeros(3)
        else:
            a = np.sqrt(params.systematic_share)
            sig = self._sigmas()
            self._bias = self._rng.normal(0.0, 1.0, 3) * sig * a

    def _sigmas(self) -> NDArray[np.float64]:
        p = self.params
        assert p is not None
        return np.array([p.translation_per_m, np.deg2rad(p.heading_deg_per_m), p.turn_fraction])

    def executed(self, m: Motion) -> Motion:
        """The motion the base really makes when ``m`` is commanded.

        The systematic part scales with the motion (a scale error); the random part is a
        random walk (its spread grows with the square root of the distance or angle), so a
        path driven as one command or as many small ones drifts alike.
        """
        if self.params is None or m.amount == 0.0:
            return m
        b = np.sqrt(1.0 - self.params.systematic_share)
        z = self._rng.normal(0.0, 1.0, 3) * self._sigmas() * b
        bias = self._bias
        if m.kind == "turn":
            walk = z[2] / np.sqrt(abs(m.amount))
            return Motion("turn", m.amount * (1.0 + bias[2] + walk))
        per_m = 1.0 / np.sqrt(abs(m.amount))
        dist = m.amount * (1.0 + bias[0] + z[0] * per_m)
        turn = abs(m.curvature * m.amount)
        turn_walk = z[2] / np.sqrt(turn) if turn > 1e-12 else 0.0
        # heading creep accumulates with the distance; an arc also gets its turn error
        creep = (bias[1] + z[1] * per_m) * np.sign(m.amount)
        curvature = m.curvature * (1.0 + bias[2] + turn_walk) + creep
        return Motion("arc", float(dist), float(curvature))


def integrate(
    start: tuple[float, float, float], m: Motion, step_m: float, step_rad: float
) -> NDArray[np.float64]:
    """Poses (N, 3) along ``m`` from ``start`` (excluded), finely enough for collision checks."""
    x, y, yaw = start
    if m.kind == "turn":
        n = max(1, int(np.ceil(abs(m.amount) / step_rad)))
        t = np.arange(1, n + 1) / n
        return np.stack([np.full(n, x), np.full(n, y), yaw + m.amount * t], axis=1)
    turn = m.amount * m.curvature
    n = max(1, int(np.ceil(max(abs(m.amount) / step_m, abs(turn) / step_rad))))
    s = m.amount * np.arange(1, n + 1) / n
    k = m.curvature
    if abs(k) < 1e-9:
        xs = x + s * np.cos(yaw)
        ys = y + s * np.sin(yaw)
    else:  # exact circular arc
        xs = x + (np.sin(yaw + k * s) - np.sin(yaw)) / k
        ys = y - (np.cos(yaw + k * s) - np.cos(yaw)) / k
    return np.stack([xs, ys, yaw + k * s], axis=1)


def end_pose(start: tuple[float, float, float], m: Motion) -> tuple[float, float, float]:
    last = integrate(start, m, step_m=1e9, step_rad=1e9)[-1]
    return float(last[0]), float(last[1]), wrap(float(last[2]))
