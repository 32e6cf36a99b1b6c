"""BlazePose's person detector (MediaPipe's pose_detection.tflite, Apache-2.0): the whole image,
letterboxed to 224x224, gives SSD box and keypoint regressors on 2254 anchors; decoded, thresholded
and merged by weighted non-max suppression into detections with 4 keypoints each:
0 mid-hip centre, 1 a point that sets the full body's size and rotation, 2 mid-shoulder centre,
3 the same for the upper body (pose_detection_cpu.pbtxt).

The numbers are those of MediaPipe's graph pose_detection_cpu.pbtxt (SsdAnchorsCalculator,
TensorsToDetectionsCalculator, NonMaxSuppressionCalculator options) and the calculators' code."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from voxpose_segmentation.pose_roi import Roi, image_to_crop, letterbox_roi
from voxpose_segmentation.tflite_model import TfliteModel, models_dir

MODEL_NAME = "pose_detection.tflite"
INPUT_SIZE = 224
NUM_BOXES = 2254
NUM_COORDS = 12  # box (4) + 4 keypoints x 2
NUM_KEYPOINTS = 4
# SsdAnchorsCalculatorOptions of pose_detection_cpu.pbtxt
ANCHOR_STRIDES = (8, 16, 32, 32, 32)
ANCHORS_PER_LAYER = 2  # aspect_ratios: [1.0] plus the interpolated scale (default ratio 1.0)
# TensorsToDetectionsCalculatorOptions: sigmoid_score, score_clipping_thresh 100, x/y/w/h_scale 224,
# reverse_output_order (x, y, w, h)
SCORE_CLIP = 100.0
COORD_SCALE = 224.0


@dataclass(frozen=True)
class PoseDetection:
    """One detected person in image pixels: score, the box (x0, y0, x1, y1, of the face in
    BlazePose's training) and the 4 keypoints (4, 2)."""

    score: float
    box: tuple[float, float, float, float]
    keypoints: np.ndarray


def ssd_anchors() -> np.ndarray:
    """(2254, 2) anchor centres (x, y) in [0, 1] of the 224x224 input; their size is fixed at 1
    (fixed_anchor_size: true), so only the centres matter. SsdAnchorsCalculator: layers of the
    same stride are merged, each cell gets one anchor per aspect ratio plus one interpolated."""
    centres = []
    layer = 0
    while layer < len(ANCHOR_STRIDES):
        stride = ANCHOR_STRIDES[layer]
        same = sum(1 for s in ANCHOR_STRIDES[layer:] if s == stride)
        per_cell = ANCHORS_PER_LAYER * same
        n = math.ceil(INPUT_SIZE / stride)
        ys, xs = np.meshgrid((np.arange(n) + 0.5) / n, (np.arange(n) + 0.5) / n, indexing="ij")  # anchor_offset 0.5
        cells = np.stack([xs.ravel(), ys.ravel()], axis=1)
        centres.append(np.repeat(cells, per_cell, axis=0))
        layer += same
    out = np.concatenate(centres)
    assert out.shape == (NUM_BOXES, 2), out.shape
    return out


def decode(raw_boxes: np.ndarray, raw_scores: np.ndarray, anchors: np.ndarray,
           min_score: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Regressors (2254, 12) and logits (2254,) -> scores (N,), boxes (N, 4) as x0, y0, x1, y1
    and keypoints (N, 4, 2), normalised to the 224x224 input, for the anchors whose score is at
    least min_score (TensorsToDetectionsCalculator::DecodeBoxes, XYWH)."""
    scores = 1.0 / (1.0 + np.exp(-np.clip(raw_scores.reshape(-1).astype(np.float64), -SCORE_CLIP, SCORE_CLIP)))
    keep = np.flatnonzero(scores >= min_score)
    raw = raw_boxes.reshape(-1, NUM_COORDS)[keep].astype(np.float64)
    a = anchors[keep]
    centre = raw[:, 0:2] / COORD_SCALE + a
    half = raw[:, 2:4] / COORD_SCALE / 2
    boxes = np.hstack([centre - half, centre + half])
    keypoints = raw[:, 4:].reshape(-1, NUM_KEYPOINTS, 2) / COORD_SCALE + a[:, None, :]
    ok = np.all(boxes[:, 2:] >= boxes[:, :2], axis=1)  # ConvertToDetections drops negative and NaN sizes
    return scores[keep][ok], boxes[ok], keypoints[ok]


def iou(box: np.ndarray, boxes: np.ndarray) -> np.ndarray:
    """Intersection over union of one (4,) box with (N, 4) boxes (x0, y0, x1, y1)."""
    lo = np.maximum(box[:2], boxes[:, :2])
    hi = np.minimum(box[2:], boxes[:, 2:])
    inter = np.prod(np.clip(hi - lo, 0, None), axis=1)
    area = np.prod(box[2:] - box[:2])
    areas = np.prod(boxes[:, 2:] - boxes[:, :2], axis=1)
    union = area + areas - inter
    return np.where(union > 0, inter / np.where(union > 0, union, 1), 0.0)


def weighted_nms(scores: np.ndarray, boxes: np.ndarray, keypoints: np.ndarray,
                 iou_threshold: float) -> list[tuple[float, np.ndarray, np.ndarray]]:
    """(score, box, keypoints) per person, best first: the highest-scoring box and every box
    overlapping it by more than iou_threshold are averaged, weighted by score, and removed
    (NonMaxSuppressionCalculator, algorithm WEIGHTED; the score kept is the best one's)."""
    order = np.argsort(-scores, kind="stable")
    out = []
    while order.size:
        best = order[0]
        overlap = iou(boxes[best], boxes[order]) > iou_threshold
        if not overlap.any():  # a box of zero area: kept as it is, and the rest with it stops
            out.append((float(scores[best]), boxes[best], keypoints[best]))
            break
        group, order = order[overlap], order[~overlap]
        w = scores[group][:, None]
        box = (boxes[group] * w).sum(axis=0) / w.sum()
        kps = (keypoints[group] * w[:, :, None]).sum(axis=0) / w.sum()
        out.append((float(scores[best]), box, kps))
    return out


class PoseDetector:
    """detect(rgb) -> the people BlazePose's detector finds in an RGB image, best first."""

    def __init__(self, model_path: str | Path | None = None, min_score: float = 0.5,
                 iou_threshold: float = 0.3) -> None:
        """min_score and iou_threshold: pose_detection_cpu.pbtxt's min_score_thresh and
        min_suppression_threshold."""
        path = Path(model_path) if model_path else models_dir() / MODEL_NAME
        self.model = TfliteModel(path, (1, INPUT_SIZE, INPUT_SIZE, 3),
                                 [(1, NUM_BOXES, NUM_COORDS), (1, NUM_BOXES, 1)])
        self.anchors = ssd_anchors()
        self.min_score = float(min_score)
        self.iou_threshold = float(iou_threshold)

    def input_tensor(self, rgb: np.ndarray) -> tuple[np.ndarray, Roi]:
        """The image letterboxed into 224x224 (zero border), in [-1, 1], and the crop it is
        (pose_detection_cpu.pbtxt: keep_aspect_ratio, output_tensor_float_range -1..1, BORDER_ZERO)."""
        h, w = rgb.shape[:2]
        roi = letterbox_roi(w, h)
        crop = cv2.warpAffine(rgb, image_to_crop(roi, INPUT_SIZE), (INPUT_SIZE, INPUT_SIZE), flags=cv2.INTER_LINEAR,
                              borderMode=cv2.BORDER_CONSTANT, borderValue=(0, 0, 0))
        return (crop.astype(np.float32) * (2.0 / 255.0) - 1.0)[None], roi

    def detect(self, rgb: np.ndarray) -> list[PoseDetection]:
        """People in an (H, W, 3) uint8 RGB image, best first, in image pixels."""
        x, roi = self.input_tensor(rgb)
        raw_boxes, raw_scores = self.model.run(x)
        scores, boxes, kps = decode(raw_boxes[0], raw_scores[0], self.anchors, self.min_score)
        # tensor [0, 1] -> image pixels: the inverse of the letterbox (DetectionLetterboxRemovalCalculator)
        side, x0, y0 = roi.width, roi.cx - roi.width / 2, roi.cy - roi.height / 2
        people = []
        for score, box, k in weighted_nms(scores, boxes, kps, self.iou_threshold):
            b = box * side + [x0, y0, x0, y0]
            people.append(PoseDetection(score, (float(b[0]), float(b[1]), float(b[2]), float(b[3])),
                                        k * side + [x0, y0]))
        return people
