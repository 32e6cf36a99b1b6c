"""Statistical background subtraction with shadow and highlight detection, after Horprasert,
Harwood and Davis (ICCV'99 FRAME-RATE workshop), the segmentation the paper cites as [17].

Per pixel i, from the training frames of the empty scene: expected colour E_i = (mu_R, mu_G, mu_B)
and spread sigma_i per channel (floored). For an observed colour I_i:
  brightness distortion    alpha_i = sum_c(I_c mu_c / sigma_c^2) / sum_c (mu_c / sigma_c)^2
  chromaticity distortion  CD_i = sqrt(sum_c ((I_c - alpha_i mu_c) / sigma_c)^2)
normalised per pixel by their RMS over the training frames, a_i = RMS(alpha_i - 1) and
b_i = RMS(CD_i):  alpha_hat = (alpha - 1) / a_i,  CD_hat = CD / b_i.
Classes: foreground when CD_hat > tau_CD or alpha < alpha_min (darker than any shadow: a dark
object); else background when tau_alpha2 < alpha_hat < tau_alpha1; else shadow when darker,
highlight when brighter. tau_CD, tau_alpha1, tau_alpha2 come from the training histograms so that
`detection_rate` of the background samples are background.

Pixels too dark to judge: where the expected background is darker than `dark_level` (sum of the
channel means), chromaticity is meaningless; such pixels are judged by the normalised colour
distance sqrt(sum_c ((I_c - mu_c)/sigma_c)^2) alone (threshold from training the same way), and
are never called shadow or highlight.

Compressed input (COMPRESSED_INPUT, chroma_bleed_px): JPEG keeps brightness at full resolution but
halves the chromaticity (4:2:0) and smears it a few pixels past the person's outline. Foreground
pixels at the background's brightness that lie between a pixel whose brightness changed and the
background are that bleed, and are taken for background.

mono8 (intensity-only fallback): CD does not exist; alpha = I / mu. Foreground when alpha is below
alpha_min or above `highlight_max`, shadow / highlight when alpha_hat is outside the background
band but within those limits, background otherwise.

Implementation note: with x_c = I_c / sigma_c and m_c = mu_c / sigma_c, alpha = (x . m) / (m . m)
and CD^2 = x . x - alpha^2 (m . m), so a frame costs a few vectorised passes.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from voxpose_common.params import param
from voxpose_segmentation.cleanup import without_chroma_bleed

BACKGROUND, SHADOW, HIGHLIGHT, FOREGROUND = 0, 1, 2, 3
CLASS_COLOURS = np.array([[0, 0, 0], [60, 60, 200], [230, 230, 60], [255, 255, 255]], np.uint8)


@dataclass
class HorprasertParams:
    """The background model's parameters (segmentation_node parameters of the same names)."""

    detection_rate: float = param(0.999, "fraction (0 to 1) of the training's background samples that must stay "
                                   "background (sets the thresholds)")
    alpha_min: float = param(0.4, "brightness below this fraction (0 to 1) of the background's: foreground, not shadow")
    highlight_max: float = param(1.6, "mono8: brighter than this many times the background: foreground, not highlight")
    sigma_floor: float = param(1.0, "lowest per-channel standard deviation, grey levels")
    dark_level: float = param(45.0, "background darker than this sum of the channel means, grey levels: judged on "
                                       "intensity only, no chromaticity")
    update_rate: float = param(0.0, "slow update of the model on background pixels: fraction (0 to 1) of the "
                                      "difference taken each frame (0: off)")
    # floors on the per-pixel RMS of the training distortions (a_i of alpha - 1, b_i of CD, the
    # latter in units of sigma): pixels that barely varied in training (compressed images, whose
    # codec removed the sensor noise) would otherwise flag any small change as foreground
    a_floor: float = param(1e-3, "lowest per-pixel RMS brightness distortion of the training, a fraction of the "
                                 "background's brightness (compressed input: 0.02)")
    b_floor: float = param(1e-3, "lowest per-pixel RMS chromaticity distortion of the training, in sigmas "
                                 "(compressed input: 1.0)")
    # a darker pixel (a shadow candidate, alpha < 1) is foreground only beyond this many times the
    # chromaticity threshold: a codec changes a shadow's chromaticity a little (1: Horprasert's test)
    shadow_cd_factor: float = param(1.0, "a darker pixel is foreground only beyond this many times the "
                                         "chromaticity threshold (compressed input: 2.0)")
    # JPEG (and most video codecs) keep brightness at full resolution but halve the chromaticity
    # (4:2:0), which the decoder's upsampling and the 16 px blocks smear a few pixels past the
    # person's outline: a band of changed chromaticity at the background's brightness
    chroma_bleed_px: int = param(0, "a foreground pixel at the background's brightness this close (px) to one "
                                    "whose brightness changed is codec chroma bleed: background (0: off; "
                                    "compressed input: 4)", minimum=0)
    chroma_bleed_band: float = param(2.0, "at the background's brightness, for chroma_bleed_px: within this many "
                                          "times the background's brightness band (tau_alpha)", minimum=0.0)


# The parameters for compressed (lossy) input: floors on sigma and on the training distortions, so
# that what a codec changes near the person (which it never showed in training) is not foreground,
# a looser chromaticity test for darker pixels (a codec moves a shadow's chromaticity), and the
# removal of chroma bleed. Tuned on JPEG q90 frames of the benchmarks' tuning half.
COMPRESSED_INPUT: dict[str, Any] = {"sigma_floor": 3.0, "a_floor": 0.02, "b_floor": 1.0,
                                    "shadow_cd_factor": 2.0, "chroma_bleed_px": 4}


def for_lossy_input(params: HorprasertParams) -> HorprasertParams:
    """params with COMPRESSED_INPUT's value for each parameter still at its default (a value
    somebody chose is kept)."""
    default = HorprasertParams()
    return dataclasses.replace(params, **{k: v for k, v in COMPRESSED_INPUT.items()
                                          if getattr(params, k) == getattr(default, k)})


class HorprasertModel:
    """Background model of one camera; train() on empty-scene frames, then classify()."""

    def __init__(self, params: HorprasertParams | None = None) -> None:
        self.p = params or HorprasertParams()
        self.trained = False

    # -- training ---------------------------------------------------------------------------
    def train(self, frames: np.ndarray) -> None:
        """frames: (N, H, W, 3) or (N, H, W) uint8 of the empty scene (N >= 2)."""
        raw = np.asarray(frames)
        if raw.ndim == 3:
            raw = raw[..., None]
        if raw.shape[0] < 2:
            raise ValueError("training needs at least two frames")
        n = raw.shape[0]
        self.channels = raw.shape[-1]
        self.shape = raw.shape[1:3]
        # mean and spread from exact integer sums (no float copy of every frame)
        if raw.dtype == np.uint8:
            s1 = raw.sum(axis=0, dtype=np.uint32).astype(np.float64)
            s2 = np.square(raw, dtype=np.uint16).sum(axis=0, dtype=np.uint32).astype(np.float64)
        else:
            s1, s2 = raw.sum(axis=0, dtype=np.float64), np.square(raw, dtype=np.float64).sum(axis=0)
        self.mu = (s1 / n).astype(np.float32)
        self.sigma = np.maximum(np.sqrt(np.maximum(s2 / n - (s1 / n) ** 2, 0)), self.p.sigma_floor).astype(np.float32)
        self._derive()
        # alpha and CD^2 of every training frame, frame by frame on the classification's own path
        alpha = np.empty((n, *self.shape), np.float32)
        cd2 = np.empty((n, *self.shape), np.float32)
        for k in range(n):
            alpha[k], cd2[k] = self._frame_distortions(raw[k])
        np.maximum(cd2, 0, out=cd2)  # >= 0 despite rounding
        self.a = np.maximum(np.sqrt(np.mean(np.square(alpha - 1), axis=0)), self.p.a_floor)
        alpha_hat = (alpha - 1) / self.a
        lo_q, hi_q = (1 - self.p.detection_rate) / 2, 1 - (1 - self.p.detection_rate) / 2
        self.tau_alpha2, self.tau_alpha1 = (float(v) for v in np.quantile(alpha_hat, [lo_q, hi_q]))
        if self.channels == 3:
            self.b = np.maximum(np.sqrt(np.mean(cd2, axis=0)), self.p.b_floor)
            self.tau_cd = float(np.quantile(np.sqrt(cd2) / self.b, self.p.detection_rate))
            # normalised colour distance: |(I - E) / sigma|^2 = CD^2 + (alpha - 1)^2 (m . m)
            dist = np.sqrt(cd2 + np.square(alpha - 1) * self.mm)
            self.tau_dark = float(np.quantile(dist, self.p.detection_rate))
        self._thresholds()
        self.trained = True

    def set_params(self, params: HorprasertParams) -> None:
        """New parameters for a trained model: the classification's apply from the next frame; the
        training's (the floors on sigma, a and b) stay those the model was learned with."""
        self.p = params
        if self.trained:
            self._derive()
            self._thresholds()

    def _derive(self) -> None:
        self.inv_sigma = (1.0 / self.sigma).astype(np.float32)
        self.m = (self.mu * self.inv_sigma).astype(np.float32)  # mu_c / sigma_c
        self.mm = np.maximum(np.sum(self.m * self.m, axis=-1), 1e-6).astype(np.float32)  # sum (mu_c / sigma_c)^2
        self.inv_mm = (1.0 / self.mm).astype(np.float32)
        # planar copies for the per-frame path: one contiguous plane per channel
        self._s = [np.ascontiguousarray(self.inv_sigma[..., c]) for c in range(self.channels)]
        self._m = [np.ascontiguousarray(self.m[..., c]) for c in range(self.channels)]
        self.dark = np.sum(self.mu, axis=-1) < self.p.dark_level if self.channels == 3 else np.zeros(self.shape, bool)

    def _thresholds(self) -> None:
        # per-pixel thresholds on the raw alpha and CD^2, so classification needs no division
        self.alpha_hi = (1 + self.tau_alpha1 * self.a).astype(np.float32)
        self.alpha_lo = (1 + self.tau_alpha2 * self.a).astype(np.float32)
        if self.channels == 3:
            self.cd2_max = ((self.tau_cd * self.b) ** 2).astype(np.float32)
            self.cd2_max_dark = (self.cd2_max * self.p.shadow_cd_factor ** 2).astype(np.float32)
        w = self.p.chroma_bleed_band  # the brightness band that counts as the background's, for chroma bleed
        self.bleed_lo = (1 + w * (self.alpha_lo - 1)).astype(np.float32)
        self.bleed_hi = (1 + w * (self.alpha_hi - 1)).astype(np.float32)

    # -- classification ---------------------------------------------------------------------
    def _frame_distortions(self, image: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """alpha and CD^2 of one frame, channel plane by channel plane (the hot path)."""
        num = xx = None
        for c in range(self.channels):
            x = image[..., c].astype(np.float32) if image.ndim == 3 else image.astype(np.float32)
            x *= self._s[c]
            xm = x * self._m[c]
            x *= x
            num = xm if num is None else num + xm
            xx = x if xx is None else xx + x
        alpha = num * self.inv_mm
        cd2 = xx - alpha * num  # x.x - alpha^2 (m.m), as alpha (m.m) = x.m
        return alpha, cd2

    def _check(self, image: np.ndarray) -> np.ndarray:
        if not self.trained:
            raise RuntimeError("the background model is not trained")
        img = np.asarray(image)
        ch = 1 if img.ndim == 2 else img.shape[-1]
        if img.shape[:2] != self.shape or ch != self.channels:
            raise ValueError(f"image {img.shape} does not match the model {self.shape + (self.channels,)}")
        return img

    def foreground(self, image: np.ndarray) -> np.ndarray:
        """Boolean foreground mask (the silhouette before clean-up): the fast path for the node."""
        img = self._check(image)
        alpha, cd2 = self._frame_distortions(img)
        fg = self._foreground(img, alpha, cd2)
        if self.p.update_rate > 0:
            self.update(img.astype(np.float32) if img.ndim == 3 else img.astype(np.float32)[..., None],
                        ~fg & (alpha > self.alpha_lo) & (alpha < self.alpha_hi))
        return fg

    def _foreground(self, img: np.ndarray, alpha: np.ndarray, cd2: np.ndarray) -> np.ndarray:
        fg = alpha < self.p.alpha_min
        if self.channels == 3:
            fg |= self._chroma_foreground(alpha, cd2)
            if self.dark.any():
                self._judge_dark(img, fg)
            if self.p.chroma_bleed_px > 0:  # codec chroma bleed: background
                fg = without_chroma_bleed(fg, alpha, self.bleed_lo, self.bleed_hi, self.dark, self.p.chroma_bleed_px)
        else:
            fg |= alpha > self.p.highlight_max
        return fg

    def _chroma_foreground(self, alpha: np.ndarray, cd2: np.ndarray) -> np.ndarray:
        """CD^2 beyond the pixel's threshold (eq. of the chromaticity test), looser where darker."""
        if self.p.shadow_cd_factor == 1.0:
            return cd2 > self.cd2_max
        return cd2 > np.where(alpha < 1, self.cd2_max_dark, self.cd2_max)

    def _judge_dark(self, img: np.ndarray, fg: np.ndarray) -> None:
        d = np.sqrt(np.sum(((img[self.dark].astype(np.float32) - self.mu[self.dark]) * self.inv_sigma[self.dark]) ** 2, axis=-1))
        fg[self.dark] = d > self.tau_dark

    def classify(self, image: np.ndarray) -> np.ndarray:
        """(H, W) uint8 classes BACKGROUND, SHADOW, HIGHLIGHT, FOREGROUND."""
        img = self._check(image)
        alpha, cd2 = self._frame_distortions(img)
        f = img.astype(np.float32) if img.ndim == 3 else img.astype(np.float32)[..., None]
        fg = self._foreground(img, alpha, cd2)
        bg = (alpha > self.alpha_lo) & (alpha < self.alpha_hi)
        out = np.full(self.shape, HIGHLIGHT, np.uint8)
        out[alpha < 1] = SHADOW
        out[bg] = BACKGROUND
        out[self.dark & ~fg] = BACKGROUND
        out[fg] = FOREGROUND
        if self.p.update_rate > 0:
            self.update(f, out == BACKGROUND)
        return out

    def update(self, f: np.ndarray, where: np.ndarray) -> None:
        """Slow update of mu and sigma on background pixels (illumination drift)."""
        r = self.p.update_rate
        w = where[..., None]
        diff = f - self.mu
        self.mu = np.where(w, self.mu + r * diff, self.mu)
        var = np.where(w, (1 - r) * self.sigma**2 + r * diff * diff, self.sigma**2)
        self.sigma = np.maximum(np.sqrt(var), self.p.sigma_floor)
        self._derive()

    # -- persistence ------------------------------------------------------------------------
    def save(self, path: str | Path) -> None:
        arrays = {"mu": self.mu, "sigma": self.sigma, "a": self.a,
                  "taus": np.array([self.tau_alpha1, self.tau_alpha2, getattr(self, "tau_cd", 0.0),
                                    getattr(self, "tau_dark", 0.0)])}
        if self.channels == 3:
            arrays["b"] = self.b
        np.savez_compressed(path, **arrays)

    @classmethod
    def load(cls, path: str | Path, params: HorprasertParams | None = None) -> HorprasertModel:
        z = np.load(path)
        m = cls(params)
        m.mu, m.sigma, m.a = z["mu"], z["sigma"], z["a"]
        m.channels, m.shape = m.mu.shape[-1], m.mu.shape[:2]
        m.tau_alpha1, m.tau_alpha2, m.tau_cd, m.tau_dark = (float(v) for v in z["taus"])
        if m.channels == 3:
            m.b = z["b"]
        m._derive()
        m._thresholds()
        m.trained = True
        return m
