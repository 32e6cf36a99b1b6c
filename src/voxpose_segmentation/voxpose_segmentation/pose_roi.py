"""The person's region of interest as BlazePose places it: a rotated square crop in the image,
from two alignment points (the body's centre and a point that sets its size and direction), and
the affine maps between the image and the crop.

Conventions follow MediaPipe's calculators (google-ai-edge/mediapipe): image pixels, y down; a
rotation r turns the crop's x axis to (cos r, sin r) in the image; the crop's corners map to the
tensor's edges (0 and S), as ImageToTensorCalculator's OpenCV converter does."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# pose_detection_to_roi.pbtxt and pose_landmarks_to_roi.pbtxt: AlignmentPointsRectsCalculator
# (rotation_vector_target_angle_degrees: 90), then RectTransformationCalculator (scale 1.25,
# square_long)
TARGET_ANGLE = math.pi / 2
ROI_SCALE = 1.25


@dataclass(frozen=True)
class Roi:
    """A rotated rectangle in image pixels: centre, size, rotation (radians, see module doc)."""

    cx: float
    cy: float
    width: float
    height: float
    rotation: float

    def corners(self) -> np.ndarray:
        """(4, 2) image points of the crop's top-left, top-right, bottom-right, bottom-left."""
        c, s = math.cos(self.rotation), math.sin(self.rotation)
        local = np.array([[-0.5, -0.5], [0.5, -0.5], [0.5, 0.5], [-0.5, 0.5]]) * [self.width, self.height]
        return local @ np.array([[c, s], [-s, c]]) + [self.cx, self.cy]


def normalize_radians(a: float) -> float:
    """a wrapped to [-pi, pi)."""
    return a - 2 * math.pi * math.floor((a + math.pi) / (2 * math.pi))


def roi_from_alignment(centre: np.ndarray, scale_point: np.ndarray) -> Roi:
    """The crop around `centre` whose size is twice the distance to `scale_point` (x 1.25) and
    that turns the centre -> scale point direction upright; both points in image pixels.

    AlignmentPointsRectsCalculator: box size 2 |p1 - p0|, rotation target - atan2(-(y1 - y0), x1 - x0)
    (DetectionsToRectsCalculator::ComputeRotation); RectTransformationCalculator: square_long then
    scale 1.25 (no shift in the pose graphs)."""
    (x0, y0), (x1, y1) = (float(v) for v in centre[:2]), (float(v) for v in scale_point[:2])
    size = 2.0 * math.hypot(x1 - x0, y1 - y0) * ROI_SCALE
    rotation = normalize_radians(TARGET_ANGLE - math.atan2(-(y1 - y0), x1 - x0))
    return Roi(x0, y0, size, size, rotation)


def image_to_crop(roi: Roi, size: int) -> np.ndarray:
    """(2, 3) affine map from image pixels to the crop's pixels [0, size) (the inverse of
    GetRotatedSubRectToRectTransformMatrix scaled to the tensor)."""
    c, s = math.cos(roi.rotation), math.sin(roi.rotation)
    R_T = np.array([[c, s], [-s, c]])  # image offset -> crop axes
    A = np.diag([size / roi.width, size / roi.height]) @ R_T
    t = size / 2 - A @ np.array([roi.cx, roi.cy])
    return np.hstack([A, t[:, None]])


def crop_to_image_points(points: np.ndarray, roi: Roi, size: int) -> np.ndarray:
    """(N, 2) crop pixels -> (N, 2) image pixels (LandmarkProjectionCalculator)."""
    M = image_to_crop(roi, size)
    A_inv = np.linalg.inv(M[:, :2])
    return (np.asarray(points, float)[:, :2] - M[:, 2]) @ A_inv.T


def letterbox_roi(width: int, height: int) -> Roi:
    """The whole image padded to a square about its centre (ImageToTensorCalculator's
    keep_aspect_ratio without a given rect: PadRoi on the full image)."""
    side = float(max(width, height))
    return Roi(width / 2, height / 2, side, side, 0.0)


def roi_bounds(roi: Roi, width: int, height: int) -> tuple[int, int, int, int] | None:
    """(x0, y0, x1, y1): the image pixels the crop covers, clipped to the image; None if none."""
    c = roi.corners()
    x0, y0 = (max(int(math.floor(v)), 0) for v in c.min(axis=0))
    x1, y1 = int(math.ceil(c[:, 0].max())) + 1, int(math.ceil(c[:, 1].max())) + 1
    x1, y1 = min(x1, width), min(y1, height)
    return (x0, y0, x1, y1) if x1 > x0 and y1 > y0 else None
