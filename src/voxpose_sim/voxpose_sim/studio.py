"""The studio: room, Tsai cameras at the corners, lighting, and the renderer.

Rendering per camera: a static textured floor and walls (ray cast once), a cast shadow on them
that darkens without changing chromaticity, the person drawn capsule by capsule far to near with
simple shading and a specular highlight, sensor noise and a slight illumination flicker. The
person mask is the exact ground-truth silhouette of what was drawn.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from voxpose_carving.camera_models import TsaiCamera
from voxpose_common.rig import CameraSpec, Rig
from voxpose_sim.body import Capsule

ROOM_HALF = 2.6  # walls at x, y = +-2.6 m; capture area about 3.5 m x 3.5 m
LIGHT_DIR = np.array([0.35, 0.2, -1.0]) / np.linalg.norm([0.35, 0.2, -1.0])  # direction light travels


def look_at(eye: np.ndarray, target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """R, T (x_c = R x_w + T) of an optical frame at eye looking at target, image y down."""
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    return R, -R @ eye


def default_rig(n_cameras: int = 4, width: int = 320, height: int = 240, height_m: float = 2.5,
                radius: float = 3.1) -> Rig:
    """N Tsai cameras on a circle through the room's corners, about 2.5 m high, aimed at the centre."""
    cams = []
    scale = width / 320.0
    for i in range(n_cameras):
        a = np.pi / 4 + 2 * np.pi * i / n_cameras
        eye = np.array([radius * np.cos(a), radius * np.sin(a), height_m])
        R, T = look_at(eye, np.array([0.0, 0.0, 0.95]))
        intr = {"f": 0.0030, "kappa1": 2500.0, "cx": width / 2 + 1.5 * (-1) ** i, "cy": height / 2 - 1.0,
                "sx": 1.0, "dx": 1.6e-5 / scale, "dy": 1.6e-5 / scale}
        cams.append(CameraSpec(f"cam{i}", width, height, "tsai", intr, R, T))
    return Rig("world", cams)


def _texture(p: np.ndarray, normal_axis: int) -> np.ndarray:
    """Colour of floor (normal z) or wall points: tiles with a fine pattern, as RGB floats."""
    uvw = np.delete(p, normal_axis, axis=1)
    tiles = (np.floor(uvw[:, 0] / 0.5) + np.floor(uvw[:, 1] / 0.5)) % 2
    fine = 0.5 + 0.5 * np.sin(uvw[:, 0] * 23.0) * np.cos(uvw[:, 1] * 19.0)
    if normal_axis == 2:
        base = np.where(tiles[:, None] > 0, [[150, 140, 120]], [[120, 110, 95]])
    else:
        base = np.where(tiles[:, None] > 0, [[185, 185, 175]], [[170, 175, 180]])
    return base * (0.9 + 0.1 * fine[:, None])


@dataclass
class CameraView:
    """One camera with its precomputed background (colour and world point of every pixel)."""

    model: TsaiCamera
    background: np.ndarray  # (H, W, 3) float32
    world: np.ndarray  # (H, W, 3) the floor/wall point seen by each pixel


def make_view(spec: CameraSpec) -> CameraView:
    cam = TsaiCamera(spec)
    v, u = np.mgrid[0: spec.height, 0: spec.width].astype(float)
    centre, d = cam.ray(u.ravel() + 0.5 - 0.5, v.ravel())
    t_best = np.full(d.shape[0], np.inf)
    axis_best = np.zeros(d.shape[0], int)
    with np.errstate(divide="ignore", invalid="ignore"):
        planes = [(2, 0.0)] + [(ax, s * ROOM_HALF) for ax in (0, 1) for s in (1, -1)] + [(2, 3.2)]
        for ax, val in planes:
            t = (val - centre[ax]) / d[:, ax]
            ok = (t > 1e-6) & (t < t_best)
            t_best[ok] = t[ok]
            axis_best[ok] = ax
    pts = centre + d * t_best[:, None]
    col = np.zeros_like(pts)
    for ax in (0, 1, 2):
        m = axis_best == ax
        col[m] = _texture(pts[m], ax)
    # soft fall-off of the room light towards the walls
    col *= (1.0 - 0.08 * np.clip(np.linalg.norm(pts[:, :2], axis=1) / ROOM_HALF, 0, 1.5))[:, None]
    h, w = spec.height, spec.width
    return CameraView(cam, col.reshape(h, w, 3).astype(np.float32), pts.reshape(h, w, 3))


def _capsule_polygon(view: CameraView, a: np.ndarray, b: np.ndarray, r: float, n: int = 14) -> np.ndarray | None:
    """Projected outline of a capsule: hull of circles sampled around both end spheres."""
    cam = view.model
    pts = []
    for c in (a, b):
        xc = cam.to_camera(c[None])[0]
        if xc[2] <= 0.05:
            return None
        # a circle of radius r perpendicular to the viewing ray approximates the sphere's outline
        ray = xc / np.linalg.norm(xc)
        e1 = np.cross(ray, [0.0, 1.0, 0.0])
        e1 /= np.linalg.norm(e1)
        e2 = np.cross(ray, e1)
        ang = np.linspace(0, 2 * np.pi, n, endpoint=False)
        circ = xc + r * (np.cos(ang)[:, None] * e1 + np.sin(ang)[:, None] * e2)
        pts.append((circ - cam.T) @ cam.R)  # back to world for the full (distorting) projection
    uv, z = cam.project(np.concatenate(pts))
    if np.any(z <= 0):
        return None
    return cv2.convexHull(np.round(uv * 16).astype(np.int32))


def render(view: CameraView, caps: list[Capsule], rng: np.random.Generator, gain: float = 1.0,
           noise_sigma: float = 2.0, shadow_strength: float = 0.45) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Image (H, W, 3 uint8 RGB), ground-truth silhouette (uint8 255) and shadow mask (bool)."""
    h, w = view.background.shape[:2]
    img = view.background.copy()
    # cast shadow: each capsule's end spheres projected along the light onto floor and walls
    shadow = np.zeros((h, w), np.uint8)
    for c in caps:
        ends = []
        for p in (c.a, c.b):
            t = -p[2] / LIGHT_DIR[2]  # onto the floor z = 0
            ends.append(p + t * LIGHT_DIR)
        ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
        ring = np.stack([np.cos(ang), np.sin(ang), np.zeros_like(ang)], 1) * c.radius
        floor_pts = np.concatenate([ends[0] + ring, ends[1] + ring])
        uv, z = view.model.project(floor_pts)
        if np.all(z > 0):
            cv2.fillConvexPoly(shadow, cv2.convexHull(np.round(uv * 16).astype(np.int32)), 1, cv2.LINE_8, 4)
    shadow_mask = shadow.astype(bool) & (view.world[..., 2] < 0.02)
    img[shadow_mask] *= 1.0 - shadow_strength
    # the person, far to near
    cam = view.model
    depth = [float(cam.to_camera((0.5 * (c.a + c.b))[None])[0, 2]) for c in caps]
    person = np.zeros((h, w), np.uint8)
    layer = np.zeros((h, w), np.uint8)
    for i in np.argsort(depth)[::-1]:
        c = caps[i]
        poly = _capsule_polygon(view, c.a, c.b, c.radius)
        if poly is None:
            continue
        layer[:] = 0
        cv2.fillConvexPoly(layer, poly, 1, cv2.LINE_8, 4)
        m = layer.astype(bool)
        axis = c.b - c.a
        axis = axis / (np.linalg.norm(axis) + 1e-9)
        lit = 0.55 + 0.45 * np.sqrt(max(0.0, 1.0 - float(axis @ LIGHT_DIR) ** 2))
        ys, xs = np.nonzero(m)
        if len(xs):
            # shading across the part: brighter towards the side facing the light, plus a highlight
            cx, cy = xs.mean(), ys.mean()
            span = max(1.0, float(np.ptp(xs) + np.ptp(ys)) / 4)
            fall = np.clip(1.0 - 0.25 * ((xs - cx) / span) ** 2 - 0.25 * ((ys - cy) / span) ** 2, 0.6, 1.0)
            colour = np.asarray(c.colour, np.float32)[None, :] * (lit * fall)[:, None]
            spec = np.exp(-(((xs - cx + 0.4 * span) ** 2 + (ys - cy + 0.4 * span) ** 2) / (0.18 * span**2 + 1)))
            colour += 60.0 * spec[:, None]
            img[ys, xs] = colour
        person |= layer
    img = img * gain + rng.normal(0.0, noise_sigma, img.shape)
    return np.clip(img, 0, 255).astype(np.uint8), person * np.uint8(255), shadow_mask & ~person.astype(bool)
