"""The views as the whole-body fit uses them: the cameras at a working resolution, their
silhouettes' distance transforms and samples, and their keypoints' joint observations; no ROS."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import cv2
import numpy as np

from voxpose_tracker.contract import Views
from voxpose_tracker.keypoints import JointObservations, joint_observations


class ScaledCamera:
    """A camera model whose image is resampled by `scale` (pixel centres kept)."""

    def __init__(self, model: Any, scale: float) -> None:
        self.model, self.scale = model, float(scale)
        self.width, self.height = round(model.width * scale), round(model.height * scale)

    def project(self, pts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        uv, z = self.model.project(pts)
        return (uv + 0.5) * self.scale - 0.5, z


@dataclass
class Cameras:
    """Cameras (with .project(points) -> (uv, z)) and their silhouettes for the image terms."""

    models: list
    silhouettes: list[np.ndarray]
    keypoints: list[JointObservations | None] = field(default_factory=list)  # per camera, at the models' scale
    outside_edt: list[np.ndarray] = field(default_factory=list)  # px to the silhouette, per pixel
    samples: list[np.ndarray] = field(default_factory=list)  # (M, 2) silhouette pixels (u, v)

    def prepare(self, stride: int) -> None:
        self.outside_edt, self.samples = [], []
        for s in self.silhouettes:
            fg = s > 0
            # exact Euclidean distance to the silhouette (OpenCV's precise mask: scipy's EDT, faster)
            self.outside_edt.append(cv2.distanceTransform((~fg).astype(np.uint8), cv2.DIST_L2, cv2.DIST_MASK_PRECISE))
            v, u = np.nonzero(fg[::stride, ::stride])
            self.samples.append(np.stack([u * stride, v * stride], axis=1).astype(float))




def working_scale(width: int, height: int, working_px: int) -> float:
    """The factor that brings an image's longer side down to `working_px` (1: already smaller, or 0)."""
    longest = max(width, height)
    return 1.0 if working_px <= 0 or longest <= working_px else working_px / longest


def cameras_from_views(views: Views, working_px: int, min_confidence: float) -> Cameras:
    """The fit's Cameras of a grid's views: each camera at its working resolution (the silhouette
    resampled bilinearly and thresholded, the model's pixels scaled alike), and its keypoints'
    joint observations."""
    models, sils, kps = [], [], []
    keypoints = list(views.keypoints) if views.keypoints is not None else [None] * len(views.models)
    for model, sil, kp in zip(views.models, views.silhouettes, keypoints, strict=True):
        h, w = sil.shape[:2]
        s = working_scale(w, h, working_px)
        obs = joint_observations(kp, min_confidence)
        if s < 1.0:
            small = cv2.resize(sil, (round(w * s), round(h * s)), interpolation=cv2.INTER_LINEAR)
            sil = np.where(small >= 128, 255, 0).astype(np.uint8)
            model = ScaledCamera(model, s)
            obs = obs.scaled(s) if obs is not None else None
        models.append(model)
        sils.append(sil)
        kps.append(obs)
    return Cameras(models, sils, kps if any(k is not None for k in kps) else [])
