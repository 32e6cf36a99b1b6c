"""BlazePose's landmark model (MediaPipe's pose_landmark_full.tflite, Apache-2.0) on a rotated
square crop of the image: 39 points (the 33 pose landmarks, then auxiliary points; 33 and 34 are
the alignment pair that places the next frame's crop), a pose presence score, the crop's person
mask, 64x64 heatmaps that refine the points, and world points (not used here).

Numbers and steps from MediaPipe's pose_landmark_by_roi_cpu.pbtxt (crop 256x256, range 0..1,
BORDER_REPLICATE by default), tensors_to_pose_landmarks_and_segmentation.pbtxt (39 landmarks in
pixels of the 256 input, sigmoid visibility and presence, refinement from the heatmaps, sigmoid
mask) and pose_landmarks_and_segmentation_inverse_projection.pbtxt (points and mask back into the
image)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from voxpose_segmentation.pose_roi import Roi, crop_to_image_points, image_to_crop, roi_bounds
from voxpose_segmentation.tflite_model import TfliteModel, models_dir

MODEL_NAME = "pose_landmark_full.tflite"
INPUT_SIZE = 256
NUM_POINTS = 39  # 33 landmarks + auxiliary points
NUM_LANDMARKS = 33
AUX_CENTRE, AUX_SCALE = 33, 34  # tensors_to_pose_landmarks_and_segmentation.pbtxt: ranges 0-33, 33-35
HEATMAP_SIZE = 64
# RefineLandmarksFromHeatmapCalculator's kernel: tensors_to_pose_landmarks_and_segmentation.pbtxt
# sets 7, but the pinned mediapipe 0.10.14's own Pose solution behaves as 9 (the option's default):
# on a detected frame of the Pose2Sim recording in bags/ its landmarks and these agree to 0.04 px
# with 9 and differ by up to 8 px with 7
HEATMAP_KERNEL = 9
HEATMAP_MIN_CONFIDENCE = 0.5  # its min_confidence_to_refine (the option's default)
OUTPUT_SHAPES = [(1, NUM_POINTS * 5), (1, 1), (1, INPUT_SIZE, INPUT_SIZE, 1),
                 (1, HEATMAP_SIZE, HEATMAP_SIZE, NUM_POINTS), (1, NUM_POINTS * 3)]


def sigmoid(x: np.ndarray) -> np.ndarray:
    return 1.0 / (1.0 + np.exp(-np.clip(x, -80.0, 80.0)))


@dataclass
class CropLandmarks:
    """The landmark model's answer for one crop.

    points: (39, 3) image pixels x, y and z (depth relative to the hips, scaled as x);
    visibility, presence: (39,) probabilities; pose_presence: the probability that a person is
    in the crop; mask: (256, 256) float32 person probability of the crop; roi: the crop."""

    points: np.ndarray
    visibility: np.ndarray
    presence: np.ndarray
    pose_presence: float
    mask: np.ndarray
    roi: Roi


def refine_from_heatmaps(xy: np.ndarray, heatmaps: np.ndarray) -> np.ndarray:
    """(N, 2) points normalised to the crop -> the same refined by the heatmaps (64, 64, N):
    the sigmoid-weighted mean of the cells within the kernel about each point (cut at the
    heatmap's edges), where the largest weight there is at least 0.5
    (RefineLandmarksFromHeatmapCalculator; points off the heatmap stay)."""
    n = xy.shape[0]
    half = (HEATMAP_KERNEL - 1) // 2
    cell = np.trunc(xy * HEATMAP_SIZE).astype(int)  # (col, row), truncated as the C++ int conversion
    on = np.all((cell >= 0) & (cell < HEATMAP_SIZE), axis=1)
    offsets = np.arange(-half, half + 1)
    cols = cell[:, 0, None] + offsets  # (N, K)
    rows = cell[:, 1, None] + offsets
    inside = ((rows >= 0) & (rows < HEATMAP_SIZE))[:, :, None] & ((cols >= 0) & (cols < HEATMAP_SIZE))[:, None, :]
    r = np.clip(rows, 0, HEATMAP_SIZE - 1)[:, :, None]
    c = np.clip(cols, 0, HEATMAP_SIZE - 1)[:, None, :]
    conf = sigmoid(heatmaps[r, c, np.arange(n)[:, None, None]].astype(np.float64)) * inside  # (N, K, K)
    total = conf.sum(axis=(1, 2))
    refine = on & (conf.max(axis=(1, 2)) >= HEATMAP_MIN_CONFIDENCE) & (total > 0)
    safe = np.where(total > 0, total, 1.0)
    mean_col = (conf * cols[:, None, :]).sum(axis=(1, 2)) / safe
    mean_row = (conf * rows[:, :, None]).sum(axis=(1, 2)) / safe
    out = xy.copy()
    out[refine] = np.stack([mean_col, mean_row], axis=1)[refine] / HEATMAP_SIZE
    return out


class PoseLandmarker:
    """run(rgb, roi) -> CropLandmarks: the landmark model on one rotated crop of the image."""

    def __init__(self, model_path: str | Path | None = None) -> None:
        path = Path(model_path) if model_path else models_dir() / MODEL_NAME
        self.model = TfliteModel(path, (1, INPUT_SIZE, INPUT_SIZE, 3), OUTPUT_SHAPES)

    def input_tensor(self, rgb: np.ndarray, roi: Roi) -> np.ndarray:
        """The crop, 256x256, in [0, 1], edges replicated (ImageToTensorCalculator's default border)."""
        crop = cv2.warpAffine(rgb, image_to_crop(roi, INPUT_SIZE), (INPUT_SIZE, INPUT_SIZE), flags=cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_REPLICATE)
        return (crop.astype(np.float32) * (1.0 / 255.0))[None]

    def run(self, rgb: np.ndarray, roi: Roi) -> CropLandmarks:
        raw, flag, mask, heatmaps, _world = self.model.run(self.input_tensor(rgb, roi))
        values = raw.reshape(NUM_POINTS, 5).astype(np.float64)
        xy = refine_from_heatmaps(values[:, :2] / INPUT_SIZE, heatmaps[0])
        points = np.empty((NUM_POINTS, 3))
        points[:, :2] = crop_to_image_points(xy * INPUT_SIZE, roi, INPUT_SIZE)
        points[:, 2] = values[:, 2] / INPUT_SIZE * roi.width  # LandmarkProjectionCalculator: z scaled as x
        return CropLandmarks(points, sigmoid(values[:, 3]), sigmoid(values[:, 4]), float(flag.reshape(-1)[0]),
                             sigmoid(mask[0, :, :, 0]).astype(np.float32), roi)


def mask_to_silhouette(mask: np.ndarray, roi: Roi, width: int, height: int, threshold: float) -> np.ndarray:
    """A crop's (256, 256) person probability warped back into the (height, width) image and
    thresholded: uint8, 255 where the probability exceeds `threshold`, 0 elsewhere and outside the
    crop (WarpAffineCalculator with the inverse matrix, BORDER_ZERO). The probability is warped as
    uint8 (steps of 1/255) and only over the image pixels the crop covers."""
    out = np.zeros((height, width), np.uint8)
    bounds = roi_bounds(roi, width, height)
    if bounds is None:
        return out
    x0, y0, x1, y1 = bounds
    M = image_to_crop(roi, INPUT_SIZE)
    M[:, 2] += M[:, :2] @ [x0, y0]  # sub-image pixel (u, v) is image pixel (u + x0, v + y0)
    prob8 = np.rint(np.clip(mask, 0.0, 1.0) * 255.0).astype(np.uint8)
    warped = cv2.warpAffine(prob8, M, (x1 - x0, y1 - y0), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                            borderMode=cv2.BORDER_CONSTANT, borderValue=0)
    level = min(max(threshold * 255.0, 0.0), 255.0)  # prob > threshold <=> prob8 > threshold * 255
    _, out[y0:y1, x0:x1] = cv2.threshold(warped, level, 255, cv2.THRESH_BINARY)
    return out
