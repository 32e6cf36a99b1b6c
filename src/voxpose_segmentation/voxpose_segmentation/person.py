"""A learned person model for one camera: BlazePose (MediaPipe's pose detector and full landmark
model, Apache-2.0, run with LiteRT) gives the person's 33 landmarks and silhouette in each frame,
without any empty background.

Tracking as MediaPipe's pose_landmark_cpu.pbtxt does it: the crop of a frame comes from the
previous frame's auxiliary landmarks (33, 34: the body's centre and its size and direction); the
detector runs only on the first frame and when the person is lost (the landmark model's pose
presence below `presence_threshold`). The auxiliary points are smoothed by a One Euro filter
before they place the crop, as MediaPipe always does (roi_filter.py); the landmarks and the mask
returned are the model's own (MediaPipe's optional smoothing of those is not applied). Unlike
MediaPipe, which waits for the next frame, a frame whose tracked crop lost the person is detected
again at once. The crop is taken from the image at the camera's resolution, so the person fills
the 256x256 model input whatever the frame's size."""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import cv2
import numpy as np

from voxpose_common.params import param
from voxpose_segmentation.pose_detection import PoseDetector
from voxpose_segmentation.pose_landmarks import (
    AUX_CENTRE,
    AUX_SCALE,
    NUM_LANDMARKS,
    CropLandmarks,
    PoseLandmarker,
    mask_to_silhouette,
)
from voxpose_segmentation.pose_roi import Roi, roi_from_alignment
from voxpose_segmentation.roi_filter import OneEuroFilter

MIN_ROI_PX = 16.0  # a crop smaller than this (px) cannot hold a person: lost
MODEL = "blazepose_full"  # what the keypoints say they come from (Keypoints2D.model)
# MediaPipe Pose's landmark names by index (mediapipe.solutions.pose.PoseLandmark, lower case);
# "left" is the person's left
LANDMARK_NAMES = (
    "nose", "left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye", "right_eye_outer",
    "left_ear", "right_ear", "mouth_left", "mouth_right", "left_shoulder", "right_shoulder", "left_elbow",
    "right_elbow", "left_wrist", "right_wrist", "left_pinky", "right_pinky", "left_index", "right_index",
    "left_thumb", "right_thumb", "left_hip", "right_hip", "left_knee", "right_knee", "left_ankle", "right_ankle",
    "left_heel", "right_heel", "left_foot_index", "right_foot_index",
)
assert len(LANDMARK_NAMES) == NUM_LANDMARKS


@dataclass
class PersonParams:
    """The person model's parameters (thresholds from MediaPipe's pose graphs)."""

    detection_score: float = param(0.5, "detector: lowest person score (probability) a detection needs "
                                        "(pose_detection_cpu.pbtxt min_score_thresh)", minimum=0.0, maximum=1.0)
    nms_iou: float = param(0.3, "detector: detections overlapping by more than this intersection over union are "
                                "merged (weighted non-max suppression)", minimum=0.0, maximum=1.0)
    presence_threshold: float = param(0.5, "landmark model: pose presence (probability) below which the person "
                                           "is lost and the detector runs", minimum=0.0, maximum=1.0)
    mask_threshold: float = param(0.5, "person probability above which a pixel is in the silhouette",
                                  minimum=0.0, maximum=1.0)
    smooth_roi: bool = param(True, "smooth the points that place the next frame's crop (One Euro filter, as "
                                   "MediaPipe's pose_landmark_filtering.pbtxt)")
    frame_rate: float = param(30.0, "frames per second assumed when process() is given no time stamp (the crop "
                                    "filter's time base), Hz", minimum=1e-3)
    detector_model: str = param("", "the detector's .tflite file (default: pose_detection.tflite as setup "
                                    "installs it)")
    landmark_model: str = param("", "the landmark model's .tflite file (default: pose_landmark_full.tflite as "
                                    "setup installs it)")


@dataclass
class PersonResult:
    """One frame's answer. landmarks: (33, 3) image pixels x, y and relative depth z (scaled as
    x), MediaPipe Pose's order (11/12 shoulders, 13/14 elbows, 15/16 wrists, 23/24 hips, 25/26
    knees, 27/28 ankles, the person's left first); (0, 3) when no person was found, as are
    visibility and presence (probabilities). silhouette: (H, W) uint8, 255 on the person.
    score: the landmark model's pose presence (0 when no person). roi: the crop the landmarks
    came from. detected: the detector ran on this frame. timings_ms: detector, landmarks, mask
    and total, milliseconds."""

    found: bool
    silhouette: np.ndarray
    landmarks: np.ndarray
    visibility: np.ndarray
    presence: np.ndarray
    score: float
    roi: Roi | None
    detected: bool
    timings_ms: dict[str, float] = field(default_factory=dict)


@dataclass
class PersonCounts:
    """Frames processed, with a person found, without one; detector and landmark model runs."""

    frames: int = 0
    found: int = 0
    not_found: int = 0
    detector_runs: int = 0
    landmark_runs: int = 0


@dataclass
class Keypoints:
    """A frame's keypoints as Keypoints2D carries them: names, pixel u (right) and v (down),
    confidence (visibility x presence) per keypoint, and the person's presence score; every array
    empty and score 0 when no person was found."""

    names: list[str]
    u: np.ndarray
    v: np.ndarray
    confidence: np.ndarray
    score: float
    model: str = MODEL


def keypoints_of(result: PersonResult) -> Keypoints:
    """The keypoints of one frame's answer."""
    if not result.found:
        empty = np.zeros(0, np.float32)
        return Keypoints([], empty, empty.copy(), empty.copy(), 0.0)
    lm = result.landmarks
    conf = np.clip(result.visibility * result.presence, 0.0, 1.0)
    return Keypoints(list(LANDMARK_NAMES), lm[:, 0].astype(np.float32), lm[:, 1].astype(np.float32),
                     conf.astype(np.float32), float(result.score))


def as_rgb(image: np.ndarray) -> np.ndarray:
    """An (H, W, 3) uint8 RGB view of an RGB or mono uint8 image."""
    img = np.asarray(image)
    if img.dtype != np.uint8 or img.ndim not in (2, 3) or (img.ndim == 3 and img.shape[2] != 3):
        raise ValueError(f"expected an (H, W, 3) or (H, W) uint8 image, got {img.shape} {img.dtype}")
    return cv2.cvtColor(img, cv2.COLOR_GRAY2RGB) if img.ndim == 2 else img


class PersonModel:
    """process(rgb) -> PersonResult, frame after frame of one camera; reset() forgets the track."""

    def __init__(self, params: PersonParams | None = None) -> None:
        """Loads both models (ModelFileError, naming the file, if one is missing or corrupt)."""
        self.p = params or PersonParams()
        self.detector = PoseDetector(self.p.detector_model or None, self.p.detection_score, self.p.nms_iou)
        self.landmarker = PoseLandmarker(self.p.landmark_model or None)
        self.counts = PersonCounts()
        self.aux_filter = OneEuroFilter()
        self._roi: Roi | None = None

    def reset(self) -> None:
        """Forget the tracked crop: the next frame starts with the detector."""
        self._roi = None
        self.aux_filter.reset()

    def _next_roi(self, crop: CropLandmarks | None, stamp: float) -> Roi | None:
        """The next frame's crop from this frame's auxiliary points (pose_landmarks_to_roi.pbtxt),
        smoothed first; None when the person is lost."""
        if crop is None:
            self.aux_filter.reset()  # LandmarksSmoothingCalculator resets on empty landmarks
            return None
        aux = crop.points[[AUX_CENTRE, AUX_SCALE], :2]
        if self.p.smooth_roi:
            scale = 2.0 * float(np.linalg.norm(aux[1] - aux[0]))  # the unscaled alignment box's side
            if scale > 1e-6:  # min_allowed_object_scale
                aux = self.aux_filter.apply(stamp, aux.ravel(), 1.0 / scale).reshape(2, 2)
        roi = roi_from_alignment(aux[0], aux[1])
        return roi if roi.width >= MIN_ROI_PX else None

    def _landmarks(self, rgb: np.ndarray, roi: Roi, t: dict[str, float]) -> CropLandmarks | None:
        """The landmark model on one crop; None if it sees no person there."""
        t0 = time.perf_counter()
        crop = self.landmarker.run(rgb, roi)
        t["landmarks"] += (time.perf_counter() - t0) * 1e3
        self.counts.landmark_runs += 1
        return crop if crop.pose_presence >= self.p.presence_threshold else None

    def _detect(self, rgb: np.ndarray, t: dict[str, float]) -> Roi | None:
        t0 = time.perf_counter()
        people = self.detector.detect(rgb)
        t["detector"] += (time.perf_counter() - t0) * 1e3
        self.counts.detector_runs += 1
        if not people:
            return None
        best = people[0]  # the highest score, as SplitDetectionVectorCalculator takes it
        return roi_from_alignment(best.keypoints[0], best.keypoints[1])

    def process(self, image: np.ndarray, stamp: float | None = None) -> PersonResult:
        """The person in one (H, W, 3) RGB (or mono) uint8 frame taken at `stamp` seconds (None:
        frame number / frame_rate)."""
        t_start = time.perf_counter()
        stamp = self.counts.frames / self.p.frame_rate if stamp is None else float(stamp)
        rgb = as_rgb(image)
        h, w = rgb.shape[:2]
        t = {"detector": 0.0, "landmarks": 0.0, "mask": 0.0}
        self.counts.frames += 1
        crop = self._landmarks(rgb, self._roi, t) if self._roi is not None else None
        detected = crop is None
        if crop is None:
            self.aux_filter.reset()  # a new track (MediaPipe detects only after a frame without landmarks)
            roi = self._detect(rgb, t)
            crop = self._landmarks(rgb, roi, t) if roi is not None else None
        self._roi = self._next_roi(crop, stamp)
        if crop is None:
            self.counts.not_found += 1
            t["total"] = (time.perf_counter() - t_start) * 1e3
            return PersonResult(False, np.zeros((h, w), np.uint8), np.zeros((0, 3)), np.zeros(0), np.zeros(0), 0.0,
                                None, detected, t)
        t0 = time.perf_counter()
        silhouette = mask_to_silhouette(crop.mask, crop.roi, w, h, self.p.mask_threshold)
        t["mask"] = (time.perf_counter() - t0) * 1e3
        self.counts.found += 1
        n = NUM_LANDMARKS
        t["total"] = (time.perf_counter() - t_start) * 1e3
        return PersonResult(True, silhouette, crop.points[:n].copy(), crop.visibility[:n].copy(),
                            crop.presence[:n].copy(), crop.pose_presence, crop.roi, detected, t)
