"""Keypoints as evidence of the contract's joints, shared by the methods that use them: which of a
person model's landmarks stand for which joint (in one place), a camera's joint observations, and
the joints triangulated from the largest agreeing subset of cameras; no ROS."""

from __future__ import annotations

import functools
import itertools
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from voxpose_common.body import ANTHROPOMETRY, JOINT_ID, JOINT_NAMES, mirror_name
from voxpose_tracker.contract import Keypoints

# contract joint -> the landmarks (MediaPipe Pose's names) whose mean stands for it; the neck has
# none (the skeleton places it); the head's centre is between the ears
LANDMARK_JOINTS: dict[str, tuple[str, ...]] = {
    "head": ("left_ear", "right_ear"),
    **{f"{j}_{s}": (f"{s}_{j}",) for j in ("shoulder", "elbow", "wrist", "hip", "knee", "ankle")
       for s in ("left", "right")},
}
# the neck between the shoulders' midpoint and the head's centre (anthropometry: chin height)
NECK_FROM_SHOULDERS = (ANTHROPOMETRY["neck_z"] - ANTHROPOMETRY["shoulder_z"]) / (
    ANTHROPOMETRY["neck_z"] + ANTHROPOMETRY["head_neck"] - ANTHROPOMETRY["shoulder_z"])


MIRROR_JOINT = np.array([JOINT_ID[mirror_name(n)] for n in JOINT_NAMES])


@dataclass
class JointObservations:
    """One camera's observations of contract joints: joint ids, pixels (k, 2), confidences (k,)."""

    joints: np.ndarray
    uv: np.ndarray
    confidence: np.ndarray

    def mirrored(self) -> JointObservations:
        """The same with left and right exchanged (a model that took the person's back for the front)."""
        return JointObservations(MIRROR_JOINT[self.joints], self.uv, self.confidence)

    def scaled(self, scale: float) -> JointObservations:
        """The same at a working resolution `scale` times the camera's (pixel centres kept)."""
        return JointObservations(self.joints, (self.uv + 0.5) * scale - 0.5, self.confidence)


@functools.lru_cache(maxsize=16)
def _landmark_pairs(names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """For keypoints of these names: the joints all of whose landmarks are among them, and each
    joint's first and last landmark's index (the same one for a joint of one landmark)."""
    index = {n: i for i, n in enumerate(names)}
    rows = [(JOINT_ID[name], index[marks[0]], index[marks[-1]]) for name, marks in LANDMARK_JOINTS.items()
            if all(m in index for m in marks)]
    joints, a, b = (np.array(col, int) for col in zip(*rows, strict=True)) if rows else (np.zeros(0, int),) * 3
    return joints, a, b


def joint_observations(kp: Keypoints | None, min_confidence: float) -> JointObservations | None:
    """The joints a camera's keypoints observe (each the mean of its landmarks, its confidence
    their least), those at least `min_confidence`; None without any."""
    if kp is None or len(kp.names) == 0:
        return None
    joints, a, b = _landmark_pairs(tuple(kp.names))
    conf = np.asarray(kp.confidence, float)
    uvs = np.asarray(kp.uv, float)
    c = np.minimum(conf[a], conf[b])
    p = (uvs[a] + uvs[b]) / 2.0
    keep = (c >= min_confidence) & np.isfinite(p).all(axis=1)
    if not keep.any():
        return None
    return JointObservations(joints[keep], p[keep], c[keep])


def triangulate(models: Sequence[Any], observations: Sequence[JointObservations | None],
                agree: float) -> dict[int, tuple[np.ndarray, int]]:
    """Joint id -> (position, cameras used): for each joint seen by two cameras or more, the point
    nearest (least squares) the rays of the largest subset of cameras whose rays all pass within
    `agree` metres of it (of equal subsets, the one of least mean distance)."""
    rays: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}  # joint -> (centre, unit direction) per camera
    for ci, obs in enumerate(observations):
        if obs is None or len(obs.joints) == 0:
            continue
        c, d = models[ci].ray(np.asarray(obs.uv[:, 0], float), np.asarray(obs.uv[:, 1], float))
        for j, dj in zip(obs.joints, d, strict=True):
            rays.setdefault(int(j), []).append((np.asarray(c, float), dj))
    out: dict[int, tuple[np.ndarray, int]] = {}
    for j, seen in rays.items():
        n = len(seen)
        if n < 2:
            continue
        C = np.array([c for c, _ in seen])
        D = np.array([d for _, d in seen])
        M = np.eye(3)[None] - D[:, :, None] * D[:, None, :]  # each ray's projector across it
        Mc = np.einsum("nij,nj->ni", M, C)
        for k in range(n, 1, -1):  # the largest agreeing subset first
            subs = np.array(list(itertools.combinations(range(n), k)))
            X = np.einsum("sij,sj->si", np.linalg.pinv(M[subs].sum(axis=1)), Mc[subs].sum(axis=1))
            diff = X[:, None, :] - C[subs]
            along = np.einsum("skj,skj->sk", diff, D[subs])
            err = np.linalg.norm(diff - along[..., None] * D[subs], axis=2)  # each ray's distance
            ok = err.max(axis=1) <= agree
            if ok.any():
                i = int(np.argmin(np.where(ok, err.mean(axis=1), np.inf)))
                out[j] = (X[i], k)
                break
    return out


def skeleton_from_triangulated(tri: dict[int, tuple[np.ndarray, int]], template: np.ndarray) -> np.ndarray:
    """A (14, 3) skeleton: the triangulated joints, the neck between the shoulders and the head,
    and the rest from `template` (a standing skeleton placed at the same neck)."""
    X = template.copy()
    for j, (p, _) in tri.items():
        X[j] = p
    head, neck, sh = JOINT_ID["head"], JOINT_ID["neck"], [JOINT_ID["shoulder_left"], JOINT_ID["shoulder_right"]]
    if all(j in tri for j in sh):
        mid = 0.5 * (X[sh[0]] + X[sh[1]])
        if head in tri:
            X[neck] = mid + NECK_FROM_SHOULDERS * (X[head] - mid)
        else:
            X[neck] = mid + template[neck] - 0.5 * (template[sh[0]] + template[sh[1]])
    return X


assert JOINT_NAMES[0] == "head" and JOINT_NAMES[1] == "neck"


def mirrored_cameras(models: Sequence[Any], observations: Sequence[JointObservations | None], X: np.ndarray,
                     margin: float) -> list[int]:
    """The cameras whose keypoints the mirrored labelling (left and right exchanged) explains
    better, by the fraction `margin` of the confidence-weighted reprojection distance, for the
    skeleton X (a prediction)."""
    out = []
    for i, (model, obs) in enumerate(zip(models, observations, strict=True)):
        if obs is None:
            continue
        uv, _ = model.project(X)
        mirrored = obs.mirrored()
        same = float(np.sum(obs.confidence * np.linalg.norm(uv[obs.joints] - obs.uv, axis=1)))
        other = float(np.sum(mirrored.confidence * np.linalg.norm(uv[mirrored.joints] - mirrored.uv, axis=1)))
        if other < (1.0 - margin) * same:
            out.append(i)
    return out


def exchange_sides(observations: list[JointObservations | None], cameras: Sequence[int]) -> None:
    """Exchange left and right in these cameras' keypoints (in place)."""
    for i in cameras:
        obs = observations[i]
        assert obs is not None
        observations[i] = obs.mirrored()


def mirror_if_swapped(models: Sequence[Any], observations: list[JointObservations | None], X: np.ndarray,
                      margin: float) -> int:
    """Exchange left and right in the cameras of `mirrored_cameras`; returns how many were exchanged."""
    swapped = mirrored_cameras(models, observations, X, margin)
    exchange_sides(observations, swapped)
    return len(swapped)


def most_mirrored(mirrored: Sequence[int], observations: Sequence[JointObservations | None]) -> bool:
    """Whether the cameras of `mirrored_cameras` are most of those with keypoints (at least two):
    then the skeleton, not each camera's person model, took the back for the front."""
    seen = sum(o is not None for o in observations)
    return seen >= 2 and 2 * len(mirrored) > seen


def model_mirrored(models: Sequence[Any], observations: Sequence[JointObservations | None], X: np.ndarray,
                   margin: float) -> bool:
    """Whether most cameras with keypoints (at least two) see the skeleton X with left and right
    exchanged (`most_mirrored` of `mirrored_cameras`)."""
    return most_mirrored(mirrored_cameras(models, observations, X, margin), observations)
