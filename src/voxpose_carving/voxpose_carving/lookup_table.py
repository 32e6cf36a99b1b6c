"""The paper's lookup table (section 2, eq. 1): quantised undistorted sensor-plane coordinates
(X_u/f, Y_u/f) -> pixel (X_f, Y_f), built once per camera and independent of R and T.

At run time only eq. 2 is computed (world -> camera -> X_u/f, Y_u/f), then one table look-up
replaces the distortion inversion. A pan/tilt camera changes R and T, never the table.

The table holds the continuous pixel position (X_f, Y_f) at the nodes of a grid with one-pixel
spacing; a look-up interpolates bilinearly between the four nodes around (X_u/f, Y_u/f) and then
rounds to the pixel. Eq. 1 is smooth, so the interpolation is exact to far below 0.01 px, and the
table gives the same pixel as the full model except at rounding ties (a nearest-cell table with
quarter-pixel cells disagreed with the model on about 12 % of points).
"""

from __future__ import annotations

import numpy as np

from voxpose_common.camera_models import CameraModel

OUTSIDE = -1  # table value for coordinates that fall outside the image


class LookupTable:
    """Per camera: (X_f, Y_f) at grid nodes over the image's (X_u/f, Y_u/f) range."""

    def __init__(self, camera: CameraModel, spacing_px: float = 1.0, margin_px: float = 2.0) -> None:
        self.camera = camera
        w, h = camera.width, camera.height
        # extent of the normalised coordinates that the image sees (its border, undistorted)
        border_u = np.concatenate([np.arange(w), np.full(h, w - 1), np.arange(w), np.zeros(h)]).astype(float)
        border_v = np.concatenate([np.zeros(w), np.arange(h), np.full(w, h - 1), np.arange(h)]).astype(float)
        bu = border_u + np.sign(border_u - (w - 1) / 2) * margin_px
        bv = border_v + np.sign(border_v - (h - 1) / 2) * margin_px
        xn, yn = camera.pixel_to_normalized(bu, bv)
        # node spacing: spacing_px times the smallest pixel footprint in normalised coordinates
        cu, cv = np.meshgrid(np.linspace(0, w - 1, 9), np.linspace(0, h - 1, 9))
        x0, y0 = camera.pixel_to_normalized(cu.ravel(), cv.ravel())
        x1, _ = camera.pixel_to_normalized(cu.ravel() + 1, cv.ravel())
        _, y1 = camera.pixel_to_normalized(cu.ravel(), cv.ravel() + 1)
        self.step = float(spacing_px * min(np.abs(x1 - x0).min(), np.abs(y1 - y0).min()))
        self.x0, self.y0 = float(xn.min()), float(yn.min())
        self.nx = int(np.ceil((xn.max() - self.x0) / self.step)) + 2
        self.ny = int(np.ceil((yn.max() - self.y0) / self.step)) + 2
        # eq. 1 at every node
        gx = self.x0 + np.arange(self.nx) * self.step
        gy = self.y0 + np.arange(self.ny) * self.step
        u, v = camera.normalized_to_pixel(gx[None, :], gy[:, None])
        self.table = np.stack([u, v], axis=-1).astype(np.float64)  # (ny, nx, 2): X_f, Y_f

    @property
    def nbytes(self) -> int:
        return int(self.table.nbytes)

    def lookup_continuous(self, xn: np.ndarray, yn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Bilinear interpolation of the table: (X_f, Y_f), NaN off the table."""
        fx = (np.asarray(xn, float) - self.x0) / self.step
        fy = (np.asarray(yn, float) - self.y0) / self.step
        ok = (fx >= 0) & (fx < self.nx - 1) & (fy >= 0) & (fy < self.ny - 1)
        ix = np.where(ok, np.floor(fx), 0).astype(np.int64)
        iy = np.where(ok, np.floor(fy), 0).astype(np.int64)
        ax, ay = (fx - ix)[..., None], (fy - iy)[..., None]
        t = self.table
        val = ((1 - ay) * ((1 - ax) * t[iy, ix] + ax * t[iy, ix + 1])
               + ay * ((1 - ax) * t[iy + 1, ix] + ax * t[iy + 1, ix + 1]))
        val[~ok] = np.nan
        return val[..., 0], val[..., 1]

    def lookup(self, xn: np.ndarray, yn: np.ndarray, z: np.ndarray | None = None) -> np.ndarray:
        """Flat pixel index (v * width + u) of normalised coordinates; OUTSIDE off the image or behind."""
        u, v = self.lookup_continuous(xn, yn)
        w, h = self.camera.width, self.camera.height
        with np.errstate(invalid="ignore"):
            ui, vi = np.round(u), np.round(v)
            ok = (ui >= 0) & (ui < w) & (vi >= 0) & (vi < h)
        if z is not None:
            ok &= np.asarray(z) > 0
        out = np.full(np.shape(u), OUTSIDE, np.int32)
        out[ok] = (vi[ok] * w + ui[ok]).astype(np.int32)
        return out

    def pixels_of(self, points_w: np.ndarray) -> np.ndarray:
        """Eq. 2 then the table: flat pixel index of world points (..., 3) with the current R, T."""
        xn, yn, z = self.camera.normalized(points_w)
        return self.lookup(xn, yn, z)
