"""OpenCV's MOG2 background subtraction, for comparison with the Horprasert model."""

from __future__ import annotations

import cv2
import numpy as np

from voxpose_segmentation.horprasert import BACKGROUND, FOREGROUND, SHADOW


class Mog2Segmenter:
    """OpenCV's MOG2 with shadow detection, for comparison: trained on the same empty frames,
    then frozen (learning rate 0), so a still person is not absorbed into the background."""

    def __init__(self, history: int = 100, var_threshold: float = 16.0) -> None:
        self.mog = cv2.createBackgroundSubtractorMOG2(history=history, varThreshold=var_threshold, detectShadows=True)
        self.trained = False

    def train(self, frames: np.ndarray) -> None:
        self.shape = np.asarray(frames[0]).shape[:2]
        for f in frames:
            self.mog.apply(np.ascontiguousarray(f), learningRate=-1)
        self.trained = True

    def foreground(self, image: np.ndarray) -> np.ndarray:
        return self.classify(image) == FOREGROUND

    def classify(self, image: np.ndarray) -> np.ndarray:
        out = self.mog.apply(np.ascontiguousarray(image), learningRate=0)
        cls = np.full(out.shape, BACKGROUND, np.uint8)
        cls[out == 127] = SHADOW
        cls[out == 255] = FOREGROUND
        return cls
