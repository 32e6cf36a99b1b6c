"""Procedural motions (the paper's initial pose, then slow motion, walking, arms, turning, ...)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from voxpose_sim.body import PoseParams


def initial_pose() -> PoseParams:
    """The paper's initial pose: arms slightly away from the body, elbows and knees slightly bent, legs apart."""
    return PoseParams(shoulder_abd=(0.45, 0.45), elbow=(0.4, 0.4), hip_abd=(0.14, 0.14), knee=(0.18, 0.18))


def _ramp(t: float, t0: float = 1.0) -> float:
    """0 during the first t0 seconds (initial pose held), then rising smoothly to 1."""
    return float(np.clip((t - t0) / 2.0, 0.0, 1.0))


def slow(t: float) -> PoseParams:
    """Initial pose, then slowly raising the arms sideways and bending one elbow."""
    p, k = initial_pose(), _ramp(t)
    w = 0.5 - 0.5 * np.cos(0.6 * (t - 1.0)) if t > 1 else 0.0
    p.shoulder_abd = (0.45 + 0.6 * w * k, 0.45 + 0.35 * w * k)
    p.elbow = (0.4 + 0.5 * w * k, 0.4)
    p.heading = 0.15 * np.sin(0.3 * t) * k
    return p


def walk(t: float) -> PoseParams:
    """Walking a slow circle of radius 0.6 m, legs and arms swinging."""
    p, k = initial_pose(), _ramp(t)
    ph = 2 * np.pi * 0.8 * t
    ang = 0.35 * (t - 1.0) * k
    p.position = np.array([0.6 * np.cos(ang) - 0.6, 0.6 * np.sin(ang)]) if k > 0 else np.zeros(2)
    p.heading = ang + np.pi / 2 if k > 0 else 0.0
    s = np.sin(ph) * k
    p.hip_flex = (0.35 * s, -0.35 * s)
    p.knee = (0.2 + 0.35 * max(0.0, -s), 0.2 + 0.35 * max(0.0, s))
    p.shoulder_flex = (-0.3 * s, 0.3 * s)
    p.hip_abd = (0.1, 0.1)
    return p


def arms(t: float) -> PoseParams:
    """Raising and waving the arms."""
    p, k = initial_pose(), _ramp(t)
    p.shoulder_abd = (0.45 + 1.6 * k * (0.5 - 0.5 * np.cos(0.9 * t)), 0.45 + 1.0 * k * (0.5 - 0.5 * np.cos(0.7 * t)))
    p.elbow = (0.4 + 0.6 * k * (0.5 + 0.5 * np.sin(2.0 * t)), 0.4 + 0.3 * k)
    p.shoulder_flex = (0.2 * k * np.sin(0.5 * t), 0.5 * k * (0.5 - 0.5 * np.cos(0.8 * t)))
    return p


def turn(t: float) -> PoseParams:
    """Turning on the spot (a full turn in about 6 s)."""
    p = initial_pose()
    p.heading = 2 * np.pi * _ramp(t) * (t - 1.0) / 6.0 if t > 1 else 0.0
    return p


def squat(t: float) -> PoseParams:
    """Bending and squatting, reaching forward with both arms."""
    p, k = initial_pose(), _ramp(t)
    w = k * (0.5 - 0.5 * np.cos(0.8 * (t - 1.0)))
    p.knee = (0.18 + 1.0 * w, 0.18 + 1.0 * w)
    p.hip_flex = (0.55 * w, 0.55 * w)
    p.squat = 0.22 * w
    p.bend = 0.35 * w
    p.shoulder_flex = (0.9 * w, 0.9 * w)
    return p


def hard(t: float) -> PoseParams:
    """Arms against the body, legs together, then a fast half turn (pi in 1.25 s)."""
    p = PoseParams(shoulder_abd=(0.06, 0.06), elbow=(0.05, 0.05), hip_abd=(0.0, 0.0), knee=(0.02, 0.02))
    if t > 1.0:
        p.heading = min(np.pi, (t - 1.0) * 2.5)
    return p


MOTIONS: dict[str, Callable[[float], PoseParams]] = {
    "slow": slow, "walk": walk, "arms": arms, "turn": turn, "squat": squat, "hard": hard,
}
