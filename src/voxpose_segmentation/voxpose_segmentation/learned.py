"""A learned person segmentation for footage without an empty background: MediaPipe's selfie
segmentation model (Apache-2.0; fetched from its pinned wheel by `voxpose setup`), run with
OpenCV's DNN module. No training: every frame is segmented on its own.

The model takes a 256x256 RGB image in [0, 1] and gives a person probability per pixel; the
whole frame is resized to it (no crop), the mask resized back and thresholded."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from voxpose_segmentation.tflite_model import models_dir

MODEL_NAME = "selfie_segmentation.tflite"
INPUT_SIZE = 256


def default_model_path() -> Path:
    """$VOXPOSE_MODELS_DIR/<model>, else <sys.prefix>/share/voxpose_models/<model> (setup puts it there)."""
    return models_dir() / MODEL_NAME


class LearnedSegmenter:
    """foreground(image) -> bool mask, like HorprasertModel's; nothing to train."""

    trained = True

    def __init__(self, model_path: str | Path | None = None, threshold: float = 0.5) -> None:
        path = Path(model_path) if model_path else default_model_path()
        if not path.is_file():
            raise FileNotFoundError(f"learned segmentation model {path} not found (run `voxpose setup`)")
        self.net = cv2.dnn.readNetFromTFLite(str(path))
        self.threshold = float(threshold)

    def train(self, frames: np.ndarray) -> None:
        """Nothing to learn (the interface of the background models)."""

    def probability(self, image: np.ndarray) -> np.ndarray:
        """(H, W) float32 person probability of an (H, W, 3) RGB (or (H, W) mono) uint8 image."""
        img = image if image.ndim == 3 else cv2.cvtColor(image, cv2.COLOR_GRAY2RGB)
        x = cv2.resize(img, (INPUT_SIZE, INPUT_SIZE), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
        self.net.setInput(np.ascontiguousarray(x.transpose(2, 0, 1)[None]))
        out = self.net.forward()[0, 0]
        return cv2.resize(out, (image.shape[1], image.shape[0]), interpolation=cv2.INTER_LINEAR)

    def foreground(self, image: np.ndarray) -> np.ndarray:
        return self.probability(image) > self.threshold
