"""A placeholder background subtractor: mean of the training frames, per-pixel difference.

Stands in until the statistical method of Horprasert et al. (issue 4) replaces it.
"""

from __future__ import annotations

import numpy as np


class MeanDifferenceBackground:
    """Trains on the first N frames; foreground where a channel differs by more than threshold."""

    def __init__(self, training_frames: int = 20, threshold: float = 40.0) -> None:
        self.training_frames = int(training_frames)
        self.threshold = float(threshold)
        self._sum: np.ndarray | None = None
        self._count = 0
        self.mean: np.ndarray | None = None

    @property
    def trained(self) -> bool:
        return self.mean is not None

    def reset(self) -> None:
        self._sum, self._count, self.mean = None, 0, None

    def train(self, image: np.ndarray) -> None:
        img = image.astype(np.float32)
        if self._sum is None or self._sum.shape != img.shape:
            self._sum, self._count = np.zeros_like(img), 0
        self._sum += img
        self._count += 1
        if self._count >= self.training_frames:
            self.mean = self._sum / self._count

    def apply(self, image: np.ndarray) -> np.ndarray:
        """uint8 silhouette (255 = person)."""
        assert self.mean is not None
        diff = np.abs(image.astype(np.float32) - self.mean)
        if diff.ndim == 3:
            diff = diff.max(axis=2)
        return np.where(diff > self.threshold, 255, 0).astype(np.uint8)
