"""What every tracking method gives and takes: the states, the result of a frame, the views (the
silhouettes a grid was carved from), the shared start and end of a frame and the `Tracker`
protocol; no ROS.

States follow voxpose_msgs/BodyPose: NO_PERSON (too few voxels), INITIALIZING (this frame's model
was acquired afresh), TRACKING, LOST (frame skipped: no model explains the voxels, the grid cannot
be one person (voxpose_tracker.plausibility), the stamp was not after the previous frame's, or the
result had a non-finite number).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from voxpose_common.voxel_conversions import Grid
from voxpose_tracker.plausibility import PlausibilityParams, implausible, pose_fault

NO_PERSON, INITIALIZING, TRACKING, LOST = 0, 1, 2, 3  # BodyPose.STATE_*
STATE_NAMES = {NO_PERSON: "no person", INITIALIZING: "initializing", TRACKING: "tracking", LOST: "lost"}
# a limb region's level of detail (paper section 6; BodyPose.region_levels)
LEVEL_COARSE, LEVEL_INTERMEDIATE, LEVEL_FULL = 1, 2, 3


@dataclass
class Configuration:
    """The 10 parts of the paper's model as its non-redundant parameters: the torso centroid, the
    parts' quaternions [w, x, y, z] (local frames in the world, Figure 5) and half-lengths l_i."""

    mu0: np.ndarray  # (3,)
    q: np.ndarray  # (10, 4)
    l: np.ndarray  # (10, 3)  # noqa: E741 - the paper's symbol for the half-lengths

    def copy(self) -> Configuration:
        return Configuration(self.mu0.copy(), self.q.copy(), self.l.copy())


@dataclass
class TrackResult:
    """One frame's outcome: the state, the 10-part configuration with its centroids, the
    contract's joints, the voxel labels and the figures a BodyPose carries."""

    state: int
    config: Configuration | None = None
    centroids: np.ndarray | None = None  # (10, 3) part centroids of the model (eq. 3)
    joints: dict[str, np.ndarray] = field(default_factory=dict)
    measured: dict[int, int] = field(default_factory=dict)  # part id -> voxels labelled
    labels: np.ndarray | None = None  # per occupied voxel (flat order): part id or UNLABELLED
    head_score: float = 0.0
    unexplained_fraction: float = 0.0
    covariance: dict[int, np.ndarray] = field(default_factory=dict)  # part id -> 9 diagonal terms
    reacquired: bool = False
    stale: bool = False  # skipped: the stamp was not after the previous frame's
    implausible: bool = False  # skipped: the grid cannot be one person (its voxels are not worth publishing)
    event: str = ""
    levels: dict[str, int] = field(default_factory=dict)  # region -> LEVEL_* (multilevel model)


@dataclass
class Keypoints:
    """One camera's 2D keypoints of the person (a learned pose model's landmarks): names, pixel
    coordinates (u right, v down) in the rig camera's image, and a confidence in [0, 1] each."""

    names: Sequence[str]
    uv: np.ndarray  # (N, 2) px
    confidence: np.ndarray  # (N,)


@dataclass
class Views:
    """The silhouettes one grid was carved from, each with its camera model (an object with
    `project(points) -> (uv, depth)` and `ray(u, v)`, voxpose_common.camera_models), and, where a
    person model runs per camera, each camera's keypoints of the same image (None: none)."""

    models: Sequence[Any]
    silhouettes: Sequence[np.ndarray]
    keypoints: Sequence[Keypoints | None] | None = None


class Tracker(Protocol):
    """A tracking method: one voxel grid (and, where the method uses them, its views) per call."""

    counters: dict[str, int]

    def process(self, grid: Grid, stamp: float, views: Views | None = None) -> TrackResult:
        """The frame's result; `stamp` in seconds."""
        ...

    def reset(self) -> None:
        """Forget the model: the next person is acquired from scratch."""
        ...


def jumped_back(dt: float | None, clock_jump: float) -> str:
    """The event when a frame's stamp is more than clock_jump seconds before the previous
    frame's (a reset, not a stale frame), else ""."""
    if dt is not None and dt < -clock_jump:
        return f"stamps jumped back by {-dt:.3f} s (clock reset?): tracker reset"
    return ""


@dataclass
class Frame:
    """A frame past the shared checks: its occupied voxels' indices and centres, the time since the
    previous frame (None: no previous frame) and why the model was reset, if it was."""

    idx: np.ndarray
    points: np.ndarray
    dt: float | None
    reset_event: str = ""


class FrameStart:
    """The start and end every method shares. Start: too few voxels is no person (and a reset); a
    grid that cannot be one person is skipped (LOST, counted as `implausible`) as if it had not
    come, the model kept; a stamp that jumped back by more than `clock_jump` resets the model, one
    not after the previous is stale. End: a result with a number that is not finite (or a joint
    out of the world) is not a pose: LOST, counted as `non_finite`, and the model reset."""

    def __init__(self, counters: dict[str, int], plausibility: PlausibilityParams | None = None) -> None:
        self.counters = counters
        self.plausibility = plausibility or PlausibilityParams()
        self.last_stamp: float | None = None
        for key in ("frames", "clock_jumps", "implausible", "non_finite"):
            counters.setdefault(key, 0)

    def begin(self, grid: Grid, stamp: float, min_voxels: int, clock_jump: float,
              reset: Any) -> Frame | TrackResult:
        """The frame, or the result that ends it here; `reset()` forgets the method's model."""
        self.counters["frames"] += 1
        occupied = int(np.count_nonzero(grid.occupancy))
        if occupied < min_voxels:
            reset()
            return TrackResult(NO_PERSON, event="no person in view")
        why = implausible(grid, occupied, self.plausibility)
        if why:
            self.counters["implausible"] += 1
            return TrackResult(LOST, implausible=True, event=f"not one person: {why}: frame skipped")
        idx = grid.occupied_indices()
        dt = None if self.last_stamp is None else stamp - self.last_stamp
        jump = jumped_back(dt, clock_jump)
        if jump:  # a clock corrected, a recording restarted: start again
            self.counters["clock_jumps"] += 1
            reset()
            dt = None
        if dt is not None and dt <= 0:
            return TrackResult(LOST, stale=True, event=f"stamp not after the previous one (dt {dt:.3f} s): frame skipped")
        self.last_stamp = stamp
        return Frame(idx, grid.centres(idx), dt, jump)

    def finish(self, res: TrackResult, reset: Any) -> TrackResult:
        """The method's result, or LOST (the model reset) when a number of it is not finite."""
        values: dict[str, object] = {"head_score": res.head_score, "unexplained_fraction": res.unexplained_fraction,
                                     "centroids": res.centroids}
        if res.config is not None:
            values.update({"centroid of the torso": res.config.mu0, "orientations": res.config.q, "half-lengths": res.config.l})
        values.update({f"joint {n}": p for n, p in res.joints.items()})
        values.update({f"covariance of part {i}": c for i, c in res.covariance.items()})
        why = pose_fault(values, self.plausibility.max_distance)
        if not why:
            return res
        self.counters["non_finite"] += 1
        reset()
        return TrackResult(LOST, event=f"{why}: no pose published, model reset")
