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

from voxpose_common.camera_models import TsaiCamera
from voxpose_common.rig import STUDIO_VOLUME, CameraSpec, Rig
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
        # principal point a little off centre, as calibrations find it
        intr = {"f": 0.0030, "kappa1": 2500.0, "cx": width / 2 + 1.37 * (-1) ** i, "cy": height / 2 - 0.83,
                "sx": 1.0, "dx": 1.6e-5 / scale, "dy": 1.6e-5 / scale}
        cams.append(CameraSpec(f"cam{i}", width, height, "tsai", intr, R, T))
    return Rig("world", cams, volume=(np.array(STUDIO_VOLUME[0]), np.array(STUDIO_VOLUME[1])))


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
    rays: np.ndarray  # (H, W, 3) unit world direction of each pixel centre's ray


def make_view(spec: CameraSpec, room_half: float = ROOM_HALF) -> CameraView:
    """A camera's view of the empty room (walls at x, y = +-room_half)."""
    cam = TsaiCamera(spec)
    v, u = np.mgrid[0: spec.height, 0: spec.width].astype(float)
    centre, d = cam.ray(u.ravel(), v.ravel())  # pixel centres at integer coordinates
    t_best = np.full(d.shape[0], np.inf)
    axis_best = np.zeros(d.shape[0], int)
    with np.errstate(divide="ignore", invalid="ignore"):
        planes = [(2, 0.0)] + [(ax, s * room_half) for ax in (0, 1) for s in (1, -1)] + [(2, 3.2)]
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
    col *= (1.0 - 0.08 * np.clip(np.linalg.norm(pts[:, :2], axis=1) / room_half, 0, 1.5))[:, None]
    h, w = spec.height, spec.width
    return CameraView(cam, col.reshape(h, w, 3).astype(np.float32), pts.reshape(h, w, 3), d.reshape(h, w, 3))


def ray_cast_capsules(origin: np.ndarray, d: np.ndarray, caps: list[Capsule]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest capsule hit along each ray: (index or -1, entry distance, surface normal).

    Closest approach of the ray o + s d (s > 0) and each capsule axis a + t (b - a); a ray hits
    when that distance is within the radius; the entry point is s - sqrt(r^2 - dist^2) back.
    """
    n = d.shape[0]
    best = np.full(n, np.inf)
    idx = np.full(n, -1)
    normal = np.zeros((n, 3))
    w0 = origin - np.stack([c.a for c in caps]) if caps else np.zeros((0, 3))
    for i, c in enumerate(caps):
        ab = c.b - c.a
        B, C = d @ ab, float(ab @ ab) + 1e-12
        D, E = d @ w0[i], float(ab @ w0[i])
        den = C - B * B
        t = np.clip((E - B * D) / np.where(den > 1e-12, den, 1e-12), 0, 1)
        sd = np.maximum(t * B - D, 0)
        t = np.clip((sd * B + E) / C, 0, 1)
        sd = np.maximum(t * B - D, 0)
        p = origin + sd[:, None] * d
        q = c.a + t[:, None] * ab
        dist2 = np.sum((p - q) ** 2, axis=1)
        hit = dist2 <= c.radius**2
        entry = sd - np.sqrt(np.maximum(c.radius**2 - dist2, 0))
        closer = hit & (entry < best)
        best[closer], idx[closer] = entry[closer], i
        surf = origin + entry[closer, None] * d[closer] - q[closer]
        normal[closer] = surf / (np.linalg.norm(surf, axis=1, keepdims=True) + 1e-12)
    return idx, best, normal


def _person_box(view: CameraView, caps: list[Capsule]) -> tuple[int, int, int, int] | None:
    """Pixel bounding box (u0, v0, u1, v1) that contains the projection of every capsule."""
    cam = view.model
    pts = np.concatenate([[c.a, c.b] for c in caps])
    rad = np.repeat([c.radius for c in caps], 2)
    uv, z = cam.project(pts)
    if np.any(z <= 0.05):
        return None
    r_px = rad * cam.f / (z * min(cam.dx, cam.dy)) * 1.3 + 3
    h, w = view.background.shape[:2]
    u0, v0 = np.floor(np.min(uv - r_px[:, None], axis=0)).astype(int)
    u1, v1 = np.ceil(np.max(uv + r_px[:, None], axis=0)).astype(int)
    u0, v0, u1, v1 = max(u0, 0), max(v0, 0), min(u1, w - 1), min(v1, h - 1)
    return (u0, v0, u1, v1) if u1 >= u0 and v1 >= v0 else None


# Planes that catch the cast shadow: (axis, value) of the floor and the four walls.
SHADOW_PLANES = [(2, 0.0)] + [(ax, sgn * ROOM_HALF) for ax in (0, 1) for sgn in (1.0, -1.0)]


def shadow_mask(view: CameraView, caps: list[Capsule]) -> np.ndarray:
    """Background pixels in the person's cast shadow (on the floor and walls), bool (H, W)."""
    h, w = view.background.shape[:2]
    out = np.zeros((h, w), bool)
    ang = np.linspace(0, 2 * np.pi, 12, endpoint=False)
    layer = np.zeros((h, w), np.uint8)
    for ax, val in SHADOW_PLANES:
        if abs(LIGHT_DIR[ax]) < 1e-6:
            continue
        # the two axes spanning the plane, for the rings around the shadow end points
        e = [np.eye(3)[i] for i in range(3) if i != ax]
        ring = (np.cos(ang)[:, None] * e[0] + np.sin(ang)[:, None] * e[1])
        layer[:] = 0
        for c in caps:
            ends = []
            for p in (c.a, c.b):
                t = (val - p[ax]) / LIGHT_DIR[ax]
                if t > 0:
                    ends.append(p + t * LIGHT_DIR)
            if len(ends) < 2:
                continue
            pts = np.concatenate([ends[0] + c.radius * ring, ends[1] + c.radius * ring])
            uv, z = view.model.project(pts)
            if np.all(z > 0):
                cv2.fillConvexPoly(layer, cv2.convexHull(np.round(uv * 16).astype(np.int32)), 1, cv2.LINE_8, 4)
        on_plane = np.abs(view.world[..., ax] - val) < 1e-3
        out |= layer.astype(bool) & on_plane
    return out


def _cast_person(view: CameraView, caps: list[Capsule]):
    """The pixel-centre ray cast of the person inside its bounding box: (box, ray directions,
    capsule index or -1, surface normal) per pixel of the box, or None when nothing is in view."""
    box = _person_box(view, caps) if caps else None
    if box is None:
        return None
    u0, v0, u1, v1 = box
    d = view.rays[v0: v1 + 1, u0: u1 + 1].reshape(-1, 3)
    idx, _, nrm = ray_cast_capsules(view.model.spec.centre, d, caps)
    return box, d, idx, nrm


def person_silhouette(view: CameraView, caps: list[Capsule]) -> np.ndarray:
    """The exact ground-truth silhouette (uint8, 255 = person) of the capsules, without rendering
    the image: the same ray cast as `render`."""
    h, w = view.background.shape[:2]
    person = np.zeros((h, w), np.uint8)
    cast = _cast_person(view, caps)
    if cast is not None:
        (u0, v0, u1, v1), _, idx, _ = cast
        person[v0: v1 + 1, u0: u1 + 1] = (idx >= 0).reshape(v1 - v0 + 1, u1 - u0 + 1) * np.uint8(255)
    return person


def render(view: CameraView, caps: list[Capsule], gain: float = 1.0, noise: np.ndarray | None = None,
           shadow_strength: float = 0.45) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Image (H, W, 3 uint8 RGB), ground-truth silhouette (uint8 255) and shadow mask (bool).

    The shadow multiplies the background by (1 - shadow_strength): darker, same chromaticity.
    """
    h, w = view.background.shape[:2]
    img = view.background.copy()
    shadow = shadow_mask(view, caps) if caps else np.zeros((h, w), bool)
    img[shadow] *= 1.0 - shadow_strength
    # the person: ray cast, so the silhouette is exact (pixel-centre sampling) and occlusion right
    person = np.zeros((h, w), np.uint8)
    cast = _cast_person(view, caps)
    if cast is not None:
        (u0, v0, u1, v1), d, idx, nrm = cast
        hit = idx >= 0
        if np.any(hit):
            base = np.array([c.colour for c in caps], np.float32)[idx[hit]]
            diffuse = np.clip(-(nrm[hit] @ LIGHT_DIR), 0, 1)
            half = -LIGHT_DIR - d[hit]
            half /= np.linalg.norm(half, axis=1, keepdims=True)
            spec = np.clip(np.sum(nrm[hit] * half, axis=1), 0, 1) ** 24  # Blinn-Phong highlight
            colour = base * (0.45 + 0.6 * diffuse)[:, None] + 90.0 * spec[:, None]
            block = img[v0: v1 + 1, u0: u1 + 1].reshape(-1, 3)
            block[hit] = colour
            img[v0: v1 + 1, u0: u1 + 1] = block.reshape(v1 - v0 + 1, u1 - u0 + 1, 3)
            person[v0: v1 + 1, u0: u1 + 1] = hit.reshape(v1 - v0 + 1, u1 - u0 + 1)
    img = img * gain
    if noise is not None:
        img += noise
    return np.clip(np.round(img), 0, 255).astype(np.uint8), person * np.uint8(255), shadow & ~person.astype(bool)
