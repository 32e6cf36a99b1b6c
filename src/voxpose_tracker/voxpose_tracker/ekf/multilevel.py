"""The multilevel body model (paper section 6): per limb region, the level of detail the voxels
support. Full: upper and lower part measured apart; intermediate (a straight limb, its elbow or
knee not visible): one whole-limb measurement and an orientation tie between the two parts;
coarse (the limb inside the torso's blob): no measurement, a tie to the torso. A region changes
level after `level_frames` frames of consistent evidence; no ROS.
"""

from __future__ import annotations

import numpy as np

from voxpose_common.body import CYLINDER, PART_ID
from voxpose_common.body import REGIONS as BODY_REGIONS
from voxpose_common.rotations import matrix_to_quaternion
from voxpose_tracker.contract import LEVEL_COARSE, LEVEL_FULL, LEVEL_INTERMEDIATE, Configuration
from voxpose_tracker.ekf.body_model import JOINT_OF, TORSO, BodyModel
from voxpose_tracker.ekf.filter import PartObservation
from voxpose_tracker.ekf.measurement import measure
from voxpose_tracker.ekf.params import EkfParams

# region -> (upper part id, lower part id)
REGIONS = {r.name: (PART_ID[r.upper], PART_ID[r.lower]) for r in BODY_REGIONS}
DISTAL_JOINTS = {r.name: r.distal_joints for r in BODY_REGIONS}


def evidence(points: np.ndarray, labels: np.ndarray, region: str, joints: dict, current: int,
             p: EkfParams) -> int:
    """The level this frame's voxels support for a region: coarse when (almost) none of them are
    the limb's; intermediate when the limb is straight, so that its elbow or knee is not visible:
    the middle fifth of its voxels (by distance from the proximal joint) lies within
    `straight_deviation` of the limb's length from the line through its two end fifths; else full.
    `current` is the region's level now (a dead band keeps a limb near the threshold where it is)."""
    u, lo = REGIONS[region]
    sel = (labels == u) | (labels == lo)
    if sel.sum() < p.min_region_voxels:
        return LEVEL_COARSE
    if min(int(np.sum(labels == u)), int(np.sum(labels == lo))) < p.min_part_voxels:
        return LEVEL_INTERMEDIATE
    pts = points[sel]
    pts = pts[np.argsort(np.linalg.norm(pts - joints[JOINT_OF[u]], axis=1))]
    n5 = len(pts) // 5
    if n5 == 0:
        return LEVEL_INTERMEDIATE
    a, b, m = pts[:n5].mean(axis=0), pts[-n5:].mean(axis=0), pts[2 * n5:len(pts) - 2 * n5].mean(axis=0)
    ab = b - a
    length = float(np.linalg.norm(ab))
    if length < 1e-6:
        return LEVEL_INTERMEDIATE
    off = np.linalg.norm(a + ((m - a) @ ab) / length**2 * ab - m) / length
    band = p.straight_band if current == LEVEL_FULL else -p.straight_band
    return LEVEL_FULL if off >= p.straight_deviation - band else LEVEL_INTERMEDIATE


class RegionLevels:
    """The levels of the four limb regions and the evidence pending for a change."""

    def __init__(self) -> None:
        self.levels = dict.fromkeys(REGIONS, LEVEL_FULL)
        self.pending: dict[str, tuple[int, int]] = {}  # region -> (evidence level, frames seen)

    def set_found(self, measured: set[int] | dict) -> None:
        """After acquisition: both parts of a limb found (full), one (intermediate), none (coarse)."""
        self.pending = {}
        for region, (u, lo) in REGIONS.items():
            self.levels[region] = (LEVEL_COARSE, LEVEL_INTERMEDIATE, LEVEL_FULL)[(u in measured) + (lo in measured)]

    def update(self, points: np.ndarray, labels: np.ndarray, joints: dict, p: EkfParams) -> None:
        """A region changes level after `level_frames` frames of consistent evidence (section 6:
        refined region by region as the data reveals detail)."""
        for region in REGIONS:
            ev = evidence(points, labels, region, joints, self.levels[region], p)
            if ev == self.levels[region]:
                self.pending.pop(region, None)
                continue
            lev, n = self.pending.get(region, (ev, 0))
            n = n + 1 if lev == ev else 1
            if n >= p.level_frames:
                self.levels[region] = ev
                self.pending.pop(region, None)
            else:
                self.pending[region] = (ev, n)

    def measurement(self, points: np.ndarray, labels: np.ndarray, obs: dict[int, PartObservation],
                    model: BodyModel, cfg: Configuration, p: EkfParams):
        """The measurement for the current levels: (observations, whole-limb observations, ties).
        Rows of a full region's two parts; one whole-limb measurement and an orientation tie for an
        intermediate one; a tie to the torso for a coarse one (its rows removed: the limb inside
        the torso blob is not measurable)."""
        if not p.multilevel:
            return obs, {}, []
        obs = dict(obs)
        limbs, ties = {}, []
        joints = None
        for region, (u, lo) in REGIONS.items():
            lev = self.levels[region]
            if lev == LEVEL_FULL:
                # a weak prior towards the straight limb: a 50 mm hull is as deep as it is wide at
                # the knees, and a free knee swings forwards or backwards in it
                sigma = p.leg_bend_prior if region.startswith("leg") else p.arm_bend_prior
                if sigma > 0:
                    ties.append((lo, u, sigma))
                continue
            obs.pop(u, None)
            obs.pop(lo, None)
            if lev == LEVEL_INTERMEDIATE:
                sel = (labels == u) | (labels == lo)
                if sel.sum() >= p.min_part_voxels:
                    joints = joints or model.joints(cfg)
                    R_pred = model.rotations(cfg)[u]
                    m = measure(region, points[sel], CYLINDER, toward=joints[JOINT_OF[u]], forward=R_pred[:, 0],
                                keep_roll=True)
                    limbs[(u, lo)] = PartObservation(m.centroid, matrix_to_quaternion(m.R), m.half_lengths)
                ties.append((lo, u, p.tie_straight))
            else:
                ties += [(u, TORSO, p.tie_coarse), (lo, TORSO, p.tie_coarse)]
        return obs, limbs, ties

    def reported(self, p: EkfParams) -> dict[str, int]:
        """The levels a result reports (all full without the multilevel model)."""
        return dict(self.levels) if p.multilevel else dict.fromkeys(REGIONS, LEVEL_FULL)

    def snapshot(self) -> tuple[dict, dict]:
        return dict(self.levels), dict(self.pending)

    def restore(self, snap: tuple[dict, dict]) -> None:
        self.levels, self.pending = dict(snap[0]), dict(snap[1])
