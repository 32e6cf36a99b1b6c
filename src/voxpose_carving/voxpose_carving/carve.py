"""Voxel carving (paper section 2): a voxel is occupied when its centre projects inside the
silhouette of every camera used. Pixels come from the lookup table (eq. 1) after eq. 2.

For fixed cameras the pixel of every voxel of the volume of interest is cached per camera (eq. 2
+ table, recomputed only when that camera's extrinsics change), so a frame set costs one gather
per camera over the person's bounding volume, found from the silhouettes' bounding boxes.
A coarse-to-fine option decides whole blocks of voxels from summed-area tables first (octree-like:
empty when a camera sees no silhouette pixel in the block's footprint, full when every camera sees
only silhouette) and tests single voxels only in the mixed blocks.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence

import cv2
import numpy as np
from numpy.typing import ArrayLike

from voxpose_carving.lookup_table import LookupTable
from voxpose_common.camera_models import CameraModel
from voxpose_common.voxel_conversions import Grid


class VoxelCarver:
    """Carves silhouettes of named cameras into a voxel grid over a volume of interest.

    The volume is split into blocks of block^3 voxels. Per frame set the silhouettes' bounding
    boxes select the blocks that can hold the person (the paper's bounding volume), and the voxels
    of those blocks are looked up (one contiguous row of pixel indices per block and camera).
    With coarse_to_fine (for small voxels), a summed-area table per silhouette first rejects every
    block whose footprint holds no silhouette pixel in some camera and accepts whole every block
    whose footprint is entirely silhouette in every camera; only the mixed blocks' voxels are
    looked up. carve() reuses per-frame buffers: one carver per thread.
    """

    def __init__(self, cameras: Sequence[CameraModel], room_min: ArrayLike, room_max: ArrayLike,
                 voxel_size: float = 0.05, block: int = 4) -> None:
        if voxel_size <= 0:
            raise ValueError("voxel_size must be positive")
        if len(cameras) > 255:  # VoxelGrid.cameras_expected is a uint8
            raise ValueError(f"{len(cameras)} cameras: a VoxelGrid counts at most 255")
        self.cameras = {c.name: c for c in cameras}
        self.tables = {c.name: LookupTable(c) for c in cameras}
        self.voxel_size = float(voxel_size)
        self.origin = np.asarray(room_min, float)
        extent = np.asarray(room_max, float) - self.origin
        if np.any(extent <= 0):
            raise ValueError("room_max must exceed room_min on every axis")
        self.shape = tuple(int(n) for n in np.maximum(np.ceil(extent / voxel_size - 1e-9).astype(int), 1))
        self.block = int(block)
        self.nblocks = tuple(-(-n // self.block) for n in self.shape)
        for name in self.cameras:
            self._cache(name)

    # -- caches -----------------------------------------------------------------------------
    def voxel_centres(self, sl: tuple[slice, slice, slice] | None = None, padded: bool = False) -> np.ndarray:
        """(nx, ny, nz, 3) world centres of the volume's voxels (padded to whole blocks, or a sub-box)."""
        shape = tuple(n * self.block for n in self.nblocks) if padded else self.shape
        axes = [self.origin[a] + (np.arange(shape[a]) + 0.5) * self.voxel_size for a in range(3)]
        if sl is not None:
            axes = [ax[s] for ax, s in zip(axes, sl, strict=True)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)

    def _cache(self, name: str) -> None:
        """Eq. 2 + table for every voxel centre (in block order); block footprints in the image.

        Everything is stored stacked over cameras, with each camera's pixel and summed-area
        indices offset into one concatenation of all cameras' images, so that a frame set costs
        a few array operations whatever the number of cameras.
        """
        if not hasattr(self, "_order"):
            self._order = list(self.cameras)
            sizes = [(c.height * c.width + 1, (c.height + 1) * (c.width + 1)) for c in self.cameras.values()]
            self._pix_off = np.cumsum([0] + [a for a, _ in sizes])[:-1]
            self._sat_off = np.cumsum([0] + [b for _, b in sizes])[:-1]
            nb, b3 = int(np.prod(self.nblocks)), self.block**3
            self._pix_all = np.zeros((len(sizes), nb, b3), np.int64)
            self._box_all = np.zeros((len(sizes), *self.nblocks, 4))
            self._corner_all = np.zeros((len(sizes), 4, *self.nblocks), np.int64)
            self._area_all = np.zeros((len(sizes), *self.nblocks), np.int64)
            self._inimg_all = np.zeros((len(sizes), *self.nblocks), bool)
            # per-frame buffers: every camera's silhouette (+ one False) and summed-area table
            self._sil_buf = np.zeros(int(sum(a for a, _ in sizes)), bool)
            self._sat_buf = np.zeros(int(sum(b for _, b in sizes)), np.int32)
        ci = self._order.index(name)
        cam, table, b = self.cameras[name], self.tables[name], self.block
        w, h = cam.width, cam.height
        pix = table.pixels_of(self.voxel_centres(padded=True)).astype(np.int64)
        inside = np.zeros(pix.shape, bool)
        inside[: self.shape[0], : self.shape[1], : self.shape[2]] = True
        pix[~inside | (pix < 0)] = h * w  # padding and OUTSIDE read the appended False
        bx, by, bz = self.nblocks
        self._pix_all[ci] = pix.reshape(bx, b, by, b, bz, b).transpose(0, 2, 4, 1, 3, 5).reshape(bx * by * bz, b**3) \
            + self._pix_off[ci]
        corners = []
        for c in range(8):
            d = ((c >> 2) & 1, (c >> 1) & 1, c & 1)
            axes = [self.origin[a] + (np.arange(self.nblocks[a]) + d[a]) * b * self.voxel_size for a in range(3)]
            corners.append(np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1))
        uv, z = cam.project(np.stack(corners, axis=-2))  # (bx, by, bz, 8, 2)
        box = np.concatenate([np.floor(uv.min(axis=-2)) - 1, np.ceil(uv.max(axis=-2)) + 1], axis=-1)
        visible = np.all(z > 0, axis=-1)
        box[~visible] = (np.inf, np.inf, -np.inf, -np.inf)  # behind the camera: meets no bounding box
        self._box_all[ci] = box  # u0, v0, u1, v1 (inclusive), may exceed the image
        ib = np.where(visible[..., None], box, 0).astype(np.int64)
        u0, v0 = np.clip(ib[..., 0], 0, w), np.clip(ib[..., 1], 0, h)
        u1, v1 = np.clip(ib[..., 2] + 1, 0, w), np.clip(ib[..., 3] + 1, 0, h)
        off = self._sat_off[ci]
        self._corner_all[ci] = np.stack([v1 * (w + 1) + u1, v0 * (w + 1) + u1, v1 * (w + 1) + u0, v0 * (w + 1) + u0]) + off
        self._area_all[ci] = (u1 - u0) * (v1 - v0)
        self._inimg_all[ci] = visible & (ib[..., 0] >= 0) & (ib[..., 1] >= 0) & (ib[..., 2] < w) & (ib[..., 3] < h)

    def set_extrinsics(self, name: str, R: np.ndarray, T: np.ndarray) -> None:
        """A camera moved (pan/tilt): new R, T; its lookup table stays, its caches are recomputed."""
        self.cameras[name].set_extrinsics(R, T)
        self._cache(name)

    def set_camera(self, camera: CameraModel) -> None:
        """New intrinsics for a camera of the same name and image size: its lookup table and caches
        are recomputed, the other cameras' stay. ValueError for another name or size."""
        old = self.cameras.get(camera.name)
        if old is None or (old.width, old.height) != (camera.width, camera.height):
            raise ValueError(f"{camera.name}: not a camera of this carver at {camera.width}x{camera.height}")
        self.cameras[camera.name] = camera
        self.tables[camera.name] = LookupTable(camera)
        self._cache(camera.name)

    # -- per frame set ----------------------------------------------------------------------
    def _bbox(self, sil: np.ndarray) -> tuple[int, int, int, int]:
        x, y, w, h = cv2.boundingRect(np.ascontiguousarray(sil, dtype=np.uint8))
        return x, y, w, h

    def bounding_blocks(self, silhouettes: Mapping[str, np.ndarray]) -> tuple[slice, slice, slice] | None:
        """Block sub-box of the person: blocks whose footprint meets every silhouette's bounding box."""
        rects = np.array([self._bbox(silhouettes[n]) for n in silhouettes], float)  # x, y, w, h
        if np.any(rects[:, 2] == 0) or np.any(rects[:, 3] == 0):
            return None
        box = self._box_all[[self._order.index(n) for n in silhouettes]]
        r = rects[:, None, None, None, :]
        keep = np.all((box[..., 2] >= r[..., 0]) & (box[..., 0] <= r[..., 0] + r[..., 2] - 1)
                      & (box[..., 3] >= r[..., 1]) & (box[..., 1] <= r[..., 1] + r[..., 3] - 1), axis=0)
        if not keep.any():
            return None
        idx = np.nonzero(keep)
        return tuple(slice(int(i.min()), int(i.max()) + 1) for i in idx)  # type: ignore[return-value]

    def carve(self, silhouettes: Mapping[str, np.ndarray], coarse_to_fine: bool = False,
              bounding: bool = True) -> Grid:
        """Occupancy from the given cameras' silhouettes (k-of-N: only those given are used)."""
        names = list(silhouettes)
        if not names:
            raise ValueError("no silhouettes to carve")
        for n in names:
            cam = self.cameras[n]
            if silhouettes[n].shape[:2] != (cam.height, cam.width):
                raise ValueError(f"{n}: silhouette {silhouettes[n].shape[:2]} does not match the camera {cam.height}x{cam.width}")
        used = [self._order.index(n) for n in names]
        fg = {n: (silhouettes[n] > 0).view(np.uint8) for n in names}
        whole = tuple(slice(0, n) for n in self.nblocks)
        if coarse_to_fine:
            # block decisions over the whole volume; the person's blocks are the non-empty ones
            sat_cat = self._sat_buf
            for n, c in self.cameras.items():
                i = self._order.index(n)
                view = sat_cat[self._sat_off[i]: self._sat_off[i] + (c.height + 1) * (c.width + 1)]
                if n in fg:
                    cv2.integral(fg[n], sum=view.reshape(c.height + 1, c.width + 1), sdepth=cv2.CV_32S)
                else:
                    view[:] = 0
            # every camera (the usual case): the stacked caches as they are, no fancy-index copy
            sel = slice(None) if len(used) == len(self._order) else used
            vals = sat_cat[self._corner_all[sel]]  # (k, 4, bx, by, bz)
            count = vals[:, 0] - vals[:, 1] - vals[:, 2] + vals[:, 3]
            inimg = self._inimg_all[sel]
            empty = np.any((count == 0) & inimg, axis=0)  # no silhouette pixel under a whole footprint
            full = np.all((count == self._area_all[sel]) & inimg, axis=0)
            idx = np.nonzero(~empty)
            bsl = tuple(slice(int(i.min()), int(i.max()) + 1) for i in idx) if idx[0].size else None
        else:
            bsl = self.bounding_blocks(silhouettes) if bounding else whole
        if bsl is None:  # some camera sees nobody: nothing is occupied
            return Grid(np.zeros((0, 0, 0), bool), self.origin.copy(), self.voxel_size, cameras_used=names,
                        cameras_expected=len(self.cameras))
        sil_cat = self._sil_buf
        for n, c in self.cameras.items():
            i = self._order.index(n)
            seg = sil_cat[self._pix_off[i]: self._pix_off[i] + c.height * c.width]  # the next one stays False
            seg[:] = fg[n].reshape(-1).view(bool) if n in fg else False
        sub = tuple(s.stop - s.start for s in bsl)
        blk = self.block
        out = np.zeros(sub + (blk**3,), bool)
        if coarse_to_fine:
            out[full[bsl] & ~empty[bsl]] = True
            local = np.flatnonzero(~empty[bsl] & ~full[bsl])
        else:
            local = np.arange(int(np.prod(sub)))
        if local.size:
            li, lj, lk = np.unravel_index(local, sub)
            gflat = ((li + bsl[0].start) * self.nblocks[1] + (lj + bsl[1].start)) * self.nblocks[2] + (lk + bsl[2].start)
            # one gather for every used camera: (k, blocks, block^3) -> all cameras agree
            out.reshape(-1, blk**3)[local] = np.all(sil_cat[self._pix_all[np.ix_(np.asarray(used), gflat)]], axis=0)
        vox = out.reshape(sub + (blk, blk, blk)).transpose(0, 3, 1, 4, 2, 5).reshape(tuple(n * blk for n in sub))
        start = [s.start * blk for s in bsl]
        stop = [min(s.stop * blk, n) for s, n in zip(bsl, self.shape, strict=True)]
        vox = vox[tuple(slice(0, b - a) for a, b in zip(start, stop, strict=True))]
        origin = self.origin + np.array(start) * self.voxel_size
        return Grid(np.ascontiguousarray(vox), origin, self.voxel_size, cameras_used=names,
                    cameras_expected=len(self.cameras))


def brute_force_carve(cameras: Sequence[CameraModel], silhouettes: Mapping[str, np.ndarray], centres: np.ndarray) -> np.ndarray:
    """Reference: every voxel centre projected with the full distortion model into every silhouette."""
    occ = np.ones(centres.shape[:-1], bool)
    for cam in cameras:
        if cam.name not in silhouettes:
            continue
        uv, z = cam.project(centres.reshape(-1, 3))
        u, v = np.round(uv[:, 0]).astype(int), np.round(uv[:, 1]).astype(int)
        ok = (z > 0) & (u >= 0) & (u < cam.width) & (v >= 0) & (v < cam.height)
        inside = np.zeros(u.shape, bool)
        inside[ok] = silhouettes[cam.name][v[ok], u[ok]] > 0
        occ &= inside.reshape(occ.shape)
    return occ
