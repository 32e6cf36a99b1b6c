"""The One Euro filter (Casiez, Roussel and Vogel, CHI 2012) as MediaPipe applies it to the
auxiliary landmarks that place the next frame's crop: pose_landmark_filtering.pbtxt always smooths
them (LandmarksSmoothingCalculator, one_euro_filter min_cutoff 0.01, beta 10, derivate_cutoff 1),
with values scaled by the inverse of the object's size, so that the crop follows the person
without jitter. Code after mediapipe/util/filtering/one_euro_filter.cc and low_pass_filter.cc."""

from __future__ import annotations

import math

import numpy as np

# pose_landmark_filtering.pbtxt, the auxiliary landmarks' LandmarksSmoothingCalculator
AUX_MIN_CUTOFF = 0.01  # Hz
AUX_BETA = 10.0
AUX_DERIVATE_CUTOFF = 1.0  # Hz
DEFAULT_FREQUENCY = 30.0  # Hz, OneEuroFilterOptions' default until two time stamps are seen


def smoothing_factor(cutoff: float, frequency: float) -> float:
    """The low-pass filter's alpha for a cutoff (Hz) at a sampling frequency (Hz)."""
    tau = 1.0 / (2 * math.pi * cutoff)
    return 1.0 / (1.0 + tau * frequency)


class OneEuroFilter:
    """apply(t, values, value_scale) -> filtered values; each element is filtered on its own."""

    def __init__(self, min_cutoff: float = AUX_MIN_CUTOFF, beta: float = AUX_BETA,
                 derivate_cutoff: float = AUX_DERIVATE_CUTOFF) -> None:
        self.min_cutoff, self.beta, self.derivate_cutoff = min_cutoff, beta, derivate_cutoff
        self.reset()

    def reset(self) -> None:
        """Forget the history: the next value passes unfiltered."""
        self.frequency = DEFAULT_FREQUENCY
        self.last_time: float | None = None
        self.last_raw: np.ndarray | None = None
        self.x: np.ndarray | None = None
        self.dx: np.ndarray | None = None

    def apply(self, t: float, values: np.ndarray, value_scale: float = 1.0) -> np.ndarray:
        """values at time t (seconds); value_scale multiplies the speed that sets the cutoff (MediaPipe:
        1 / object size). A time not after the last one returns the values as they are."""
        v = np.asarray(values, float)
        if self.last_time is not None:
            if t <= self.last_time:
                return v.copy()
            self.frequency = 1.0 / (t - self.last_time)
        self.last_time = t
        dvalue = np.zeros_like(v) if self.last_raw is None else (v - self.last_raw) * value_scale * self.frequency
        a_d = smoothing_factor(self.derivate_cutoff, self.frequency)
        self.dx = dvalue if self.dx is None else a_d * dvalue + (1 - a_d) * self.dx
        cutoff = self.min_cutoff + self.beta * np.abs(self.dx)
        a = 1.0 / (1.0 + self.frequency / (2 * np.pi * cutoff))
        self.x = v.copy() if self.x is None else a * v + (1 - a) * self.x
        self.last_raw = v.copy()
        return self.x.copy()
