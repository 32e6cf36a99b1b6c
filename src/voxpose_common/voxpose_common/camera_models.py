"""Camera models of the rig file: Tsai with kappa1 (paper eqs. 1, 2) and pinhole + plumb_bob.

Both split projection the way the paper's lookup table needs it:
  world -> camera -> undistorted normalised coordinates (X_u/f, Y_u/f)      (eq. 2)
  (X_u/f, Y_u/f) -> distorted sensor plane -> pixels (X_f, Y_f)             (eq. 1)
The second half does not depend on R and T, so a pan/tilt camera only changes R, T.
"""

from __future__ import annotations

import numpy as np

from voxpose_common.rig import CameraSpec


class CameraModel:
    """Extrinsics shared by both models: x_c = R x_w + T (optical frame, z forward)."""

    def __init__(self, spec: CameraSpec) -> None:
        self.spec = spec
        self.name = spec.name
        self.width, self.height = spec.width, spec.height
        self.set_extrinsics(spec.R, spec.T)

    def set_extrinsics(self, R: np.ndarray, T: np.ndarray) -> None:
        """New pose (pan/tilt); the intrinsic half of the projection stays as it is."""
        self.R = np.asarray(R, dtype=float).reshape(3, 3)
        self.T = np.asarray(T, dtype=float).reshape(3)

    def to_camera(self, xw: np.ndarray) -> np.ndarray:
        return np.asarray(xw, dtype=float) @ self.R.T + self.T

    def normalized(self, xw: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Eq. 2: (X_u/f, Y_u/f) = (x_c/z_c, y_c/z_c), and z_c (<= 0 means behind the camera)."""
        xc = self.to_camera(xw)
        z = xc[..., 2]
        with np.errstate(divide="ignore", invalid="ignore"):
            return xc[..., 0] / z, xc[..., 1] / z, z

    def normalized_to_pixel(self, xn: np.ndarray, yn: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def pixel_to_normalized(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        raise NotImplementedError

    def project(self, xw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """World points (N, 3) -> pixel coordinates (N, 2) and depth z_c (N,)."""
        xn, yn, z = self.normalized(xw)
        u, v = self.normalized_to_pixel(xn, yn)
        return np.stack([u, v], axis=-1), z

    def ray(self, u: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera centre and unit world directions of the rays through pixels (u, v)."""
        xn, yn = self.pixel_to_normalized(np.asarray(u, float), np.asarray(v, float))
        d = np.stack([xn, yn, np.ones_like(xn)], axis=-1) @ self.R  # R^T d_c
        return self.spec.centre, d / np.linalg.norm(d, axis=-1, keepdims=True)


class TsaiCamera(CameraModel):
    """Tsai (1987) with one radial term: X_u = X_d (1 + kappa1 (X_d^2 + Y_d^2)) (eq. 1)."""

    def __init__(self, spec: CameraSpec) -> None:
        super().__init__(spec)
        p = spec.intrinsics
        self.f, self.kappa1 = p["f"], p["kappa1"]
        self.cx, self.cy, self.sx, self.dx, self.dy = p["cx"], p["cy"], p["sx"], p["dx"], p["dy"]

    def undistorted_to_distorted(self, xu: np.ndarray, yu: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Invert eq. 1 on the sensor plane (metres): solve r_u = r_d (1 + kappa1 r_d^2) by Newton."""
        ru = np.hypot(xu, yu)
        rd = ru.copy()
        k = self.kappa1
        tol = 1e-14 * (1.0 + float(np.max(ru, initial=0.0)))  # m: 1e-9 px; Newton converges quadratically
        for _ in range(20):
            g = rd * (1 + k * rd * rd) - ru
            step = g / (1 + 3 * k * rd * rd)
            rd = rd - step
            if not np.any(np.abs(step) > tol):  # (NaN steps, points at infinity, stop too)
                break
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(ru > 0, rd / ru, 1.0)
        return xu * s, yu * s

    def normalized_to_pixel(self, xn, yn):
        xd, yd = self.undistorted_to_distorted(np.asarray(xn) * self.f, np.asarray(yn) * self.f)
        return self.sx * xd / self.dx + self.cx, yd / self.dy + self.cy  # eq. 1, last two lines

    def pixel_to_normalized(self, u, v):
        xd = (np.asarray(u) - self.cx) * self.dx / self.sx
        yd = (np.asarray(v) - self.cy) * self.dy
        s = 1 + self.kappa1 * (xd * xd + yd * yd)
        return xd * s / self.f, yd * s / self.f


class PinholeCamera(CameraModel):
    """OpenCV / CameraInfo plumb_bob: k1, k2, p1, p2, k3 on normalised coordinates."""

    def __init__(self, spec: CameraSpec) -> None:
        super().__init__(spec)
        K = np.asarray(spec.intrinsics["K"], float).reshape(3, 3)
        self.fx, self.fy, self.cx, self.cy, self.skew = K[0, 0], K[1, 1], K[0, 2], K[1, 2], K[0, 1]
        D = list(spec.intrinsics["D"]) + [0.0] * 5
        self.k1, self.k2, self.p1, self.p2, self.k3 = D[:5]

    def _distort(self, x, y):
        r2 = x * x + y * y
        radial = 1 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3))
        xd = x * radial + 2 * self.p1 * x * y + self.p2 * (r2 + 2 * x * x)
        yd = y * radial + self.p1 * (r2 + 2 * y * y) + 2 * self.p2 * x * y
        return xd, yd

    def normalized_to_pixel(self, xn, yn):
        xd, yd = self._distort(np.asarray(xn, float), np.asarray(yn, float))
        return self.fx * xd + self.skew * yd + self.cx, self.fy * yd + self.cy

    def pixel_to_normalized(self, u, v):
        yd = (np.asarray(v, float) - self.cy) / self.fy
        xd = (np.asarray(u, float) - self.cx - self.skew * yd) / self.fx
        x, y = xd.copy(), yd.copy()
        for _ in range(30):  # fixed-point undistortion, as cv2.undistortPoints
            ex, ey = self._distort(x, y)
            x, y = x - (ex - xd), y - (ey - yd)
        return x, y


def make_camera(spec: CameraSpec) -> CameraModel:
    """The model named by the rig file's 'model' field."""
    return TsaiCamera(spec) if spec.model == "tsai" else PinholeCamera(spec)
