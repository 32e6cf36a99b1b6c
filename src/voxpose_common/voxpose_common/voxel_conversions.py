"""VoxelGrid occupancy <-> numpy (the encoding documented in VoxelGrid.msg), surface voxels,
and PointCloud2 of voxel centres. Duck typed over rclpy and rosbags messages; no rclpy import.

A VoxelGrid from the network is checked against `GridLimits` before its occupancy is unpacked:
voxel size, origin and dimensions finite and within limits (the capture volume when known), the
cameras it names countable by its uint8 fields.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from voxpose_common.params import param

ENCODING_PACKED_BITS = 0
LABEL_UNLABELLED = 255
UINT8_MAX, UINT32_MAX = 255, 2**32 - 1


class GridLimitError(ValueError):
    """A VoxelGrid beyond the limits (refused before its occupancy is unpacked)."""


@dataclass
class GridLimits:
    """What a VoxelGrid may be; `volume` and `cameras` (not parameters) come from the rig."""

    max_voxels: int = param(16_000_000, "most voxels a grid may hold (size_x * size_y * size_z): 16 M is the "
                                        "studio's volume at 12 mm voxels, 2 MB of packed bits", minimum=1)
    min_voxel_size: float = param(0.005, "smallest voxel edge accepted, m", minimum=0.0)
    max_voxel_size: float = param(0.25, "largest voxel edge accepted, m (a person must span several voxels)",
                                  minimum=0.0)
    volume_margin: float = param(0.5, "a grid must lie inside the capture volume widened by this on every side, m",
                                 minimum=0.0)
    max_distance: float = param(1000.0, "without a capture volume: the farthest a grid's corner may lie from the "
                                        "world origin, m", minimum=0.0)
    volume: tuple[np.ndarray, np.ndarray] | None = None  # the capture volume (min, max corners), m
    cameras: frozenset[str] | None = None  # the rig's camera names: a grid may name no other


def check_grid_header(msg: Any, limits: GridLimits | None = None) -> None:
    """GridLimitError when the grid's encoding, voxel size, origin, dimensions or cameras are not
    what `limits` (default: GridLimits()) allow; reads nothing but the header fields."""
    lim = limits or GridLimits()
    if int(msg.encoding) != ENCODING_PACKED_BITS:
        raise GridLimitError(f"unsupported VoxelGrid encoding {msg.encoding}")
    vs = float(msg.voxel_size)
    if not (math.isfinite(vs) and lim.min_voxel_size <= vs <= lim.max_voxel_size and vs > 0):
        raise GridLimitError(f"voxel_size {vs:g} m outside {lim.min_voxel_size:g}..{lim.max_voxel_size:g} m")
    origin = [float(msg.origin.x), float(msg.origin.y), float(msg.origin.z)]
    if not all(math.isfinite(v) for v in origin):
        raise GridLimitError(f"origin {origin} is not finite")
    shape = [int(msg.size_x), int(msg.size_y), int(msg.size_z)]
    if min(shape) < 0 or math.prod(shape) > lim.max_voxels:
        raise GridLimitError(f"grid {shape[0]}x{shape[1]}x{shape[2]}: more than {lim.max_voxels} voxels "
                             "(grid.max_voxels)")
    lo = np.array(origin)
    hi = lo + np.array(shape) * vs
    if lim.volume is not None:
        vlo, vhi = np.asarray(lim.volume[0], float), np.asarray(lim.volume[1], float)
        # carving's grids are boxes of its volume, rounded up to whole voxels
        if np.any(lo < vlo - lim.volume_margin) or np.any(hi > vhi + vs + lim.volume_margin):
            raise GridLimitError(f"grid {_metres(lo)} to {_metres(hi)} m is not inside the capture volume "
                                 f"{_metres(vlo)} to {_metres(vhi)} m")
    elif max(np.abs(lo).max(), np.abs(hi).max()) > lim.max_distance:
        raise GridLimitError(f"grid {_metres(lo)} to {_metres(hi)} m reaches farther than {lim.max_distance:g} m from "
                             "the world origin (grid.max_distance)")
    _check_cameras(list(msg.cameras_used), lim.cameras)


def _metres(v: np.ndarray) -> str:
    return "[" + ", ".join(f"{float(x):.4g}" for x in v) + "]"


def _check_cameras(names: list[str], rig: frozenset[str] | None) -> None:
    # VoxelGrid.cameras_expected and BodyPose.cameras_used are uint8: more cannot be counted
    if len(names) > UINT8_MAX:
        raise GridLimitError(f"names {len(names)} cameras: more than the uint8 cameras_expected of a VoxelGrid "
                             f"can count ({UINT8_MAX})")
    if len(set(names)) != len(names):
        raise GridLimitError("names a camera more than once")
    unknown = sorted(set(names) - rig) if rig is not None else []
    if unknown:
        raise GridLimitError(f"names cameras that are not the rig's: {', '.join(unknown[:3])}"
                             f"{' ...' if len(unknown) > 3 else ''}")


@dataclass
class Grid:
    """A voxel grid: occ[i, j, k] (x, y, z) with voxel (0,0,0)'s min corner at origin."""

    occupancy: np.ndarray  # bool, shape (nx, ny, nz)
    origin: np.ndarray  # (3,) metres
    voxel_size: float
    labels: np.ndarray | None = None  # uint8 per occupied voxel (flat index order) or None
    cameras_used: list[str] = field(default_factory=list)
    cameras_expected: int = 0
    camera_stamps_ns: list[int] = field(default_factory=list)  # per camera used: its silhouette's stamp

    @property
    def shape(self) -> tuple[int, int, int]:
        return tuple(int(s) for s in self.occupancy.shape)  # type: ignore[return-value]

    def occupied_indices(self) -> np.ndarray:
        """(M, 3) integer (i, j, k) of occupied voxels in increasing flat index (x fastest)."""
        flat = np.flatnonzero(self.occupancy.ravel(order="F"))
        return np.stack(np.unravel_index(flat, self.occupancy.shape, order="F"), axis=1)

    def centres(self, indices: np.ndarray | None = None) -> np.ndarray:
        """World coordinates of voxel centres, (M, 3)."""
        idx = self.occupied_indices() if indices is None else indices
        return self.origin[None, :] + (idx + 0.5) * self.voxel_size


def pack_occupancy(occ: np.ndarray) -> bytes:
    """bool (nx, ny, nz) -> packed bits, x fastest, least significant bit first."""
    return np.packbits(np.asarray(occ, dtype=bool).ravel(order="F"), bitorder="little").tobytes()


def unpack_occupancy(data: Any, shape: tuple[int, int, int]) -> np.ndarray:
    """Packed bits -> bool (nx, ny, nz). Raises ValueError when data has the wrong length."""
    n = int(np.prod(shape))
    buf = np.frombuffer(bytes(data) if not isinstance(data, np.ndarray) else data.tobytes(), np.uint8)
    if buf.size != (n + 7) // 8:
        raise ValueError(f"occupancy has {buf.size} bytes, expected {(n + 7) // 8} for grid {shape}")
    bits = np.unpackbits(buf, bitorder="little", count=n).astype(bool)
    return bits.reshape(shape, order="F")


def surface_voxels(occ: np.ndarray) -> np.ndarray:
    """Occupied voxels with at least one empty (or out-of-grid) face neighbour (VoxelGrid.msg)."""
    occ = np.asarray(occ, dtype=bool)
    padded = np.pad(occ, 1, constant_values=False)
    interior = occ.copy()
    for axis in range(3):
        for shift in (-1, 1):
            interior &= np.roll(padded, shift, axis=axis)[1:-1, 1:-1, 1:-1]
    return occ & ~interior


def grid_to_msg(grid: Grid, msg: Any) -> Any:
    """Fill a voxpose_msgs/VoxelGrid (rclpy or rosbags-constructed fields) from a Grid; ValueError
    for a grid its unsigned fields cannot hold."""
    nx, ny, nz = grid.shape
    if max(nx, ny, nz) > UINT32_MAX or len(grid.cameras_used) > UINT8_MAX or not 0 <= grid.cameras_expected <= UINT8_MAX:
        raise ValueError(f"a grid of {nx}x{ny}x{nz} voxels from {len(grid.cameras_used)} of "
                         f"{grid.cameras_expected} cameras does not fit a VoxelGrid")
    msg.origin.x, msg.origin.y, msg.origin.z = (float(v) for v in grid.origin)
    msg.voxel_size = float(grid.voxel_size)
    msg.size_x, msg.size_y, msg.size_z = nx, ny, nz
    msg.encoding = ENCODING_PACKED_BITS
    msg.occupancy = pack_occupancy(grid.occupancy)
    msg.occupied_count = int(np.count_nonzero(grid.occupancy))
    msg.labels = b"" if grid.labels is None else np.asarray(grid.labels, np.uint8).tobytes()
    msg.cameras_used = list(grid.cameras_used)
    msg.cameras_expected = int(grid.cameras_expected)
    return msg


def msg_to_grid(msg: Any, limits: GridLimits | None = None) -> Grid:
    """voxpose_msgs/VoxelGrid -> Grid: GridLimitError for a header beyond `limits` (default:
    GridLimits(), sane maxima) before anything is unpacked, ValueError for occupancy or labels
    that do not match it."""
    check_grid_header(msg, limits)
    shape = (int(msg.size_x), int(msg.size_y), int(msg.size_z))
    occ = unpack_occupancy(msg.occupancy, shape)
    labels = None
    raw = bytes(msg.labels) if not isinstance(msg.labels, np.ndarray) else msg.labels.tobytes()
    if len(raw):
        labels = np.frombuffer(raw, np.uint8).copy()
        if labels.size != int(np.count_nonzero(occ)):
            raise ValueError(f"{labels.size} labels for {np.count_nonzero(occ)} occupied voxels")
    return Grid(
        occupancy=occ,
        origin=np.array([msg.origin.x, msg.origin.y, msg.origin.z], dtype=float),
        voxel_size=float(msg.voxel_size),
        labels=labels,
        cameras_used=list(msg.cameras_used),
        cameras_expected=int(msg.cameras_expected),
        camera_stamps_ns=camera_stamps_ns(msg),
    )


def camera_stamps_ns(msg: Any) -> list[int]:
    """The VoxelGrid's per-camera silhouette stamps (ns), in the order of cameras_used; for a grid
    that does not carry them (an older producer), the header's stamp for every camera."""
    given = getattr(msg, "camera_stamps", [])
    if len(given) != len(msg.cameras_used):  # (counted before any is read: a list of any length may come)
        header = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        return [header] * len(msg.cameras_used)
    return [int(t.sec) * 1_000_000_000 + int(t.nanosec) for t in given]


# PointCloud2 field datatypes (sensor_msgs/PointField)
FLOAT32, UINT8 = 7, 2


def points_cloud_fields(with_label: bool) -> list[tuple[str, int, int]]:
    """(name, offset, datatype) of the point layout: x, y, z float32 and optionally a uint8 label."""
    fields = [("x", 0, FLOAT32), ("y", 4, FLOAT32), ("z", 8, FLOAT32)]
    if with_label:
        fields.append(("label", 12, UINT8))
    return fields


def fill_point_cloud(msg: Any, point_field_cls: Any, xyz: np.ndarray, labels: np.ndarray | None = None) -> Any:
    """Fill a sensor_msgs/PointCloud2 with unorganised points (and labels when given)."""
    n = int(xyz.shape[0])
    with_label = labels is not None
    step = 16 if with_label else 12
    buf = np.zeros((n, step), np.uint8)
    buf[:, :12] = np.ascontiguousarray(xyz, dtype="<f4").view(np.uint8).reshape(n, 12)
    if labels is not None:
        buf[:, 12] = labels
    msg.height, msg.width = 1, n
    msg.fields = [point_field_cls(name=nm, offset=off, datatype=dt, count=1) for nm, off, dt in points_cloud_fields(with_label)]
    msg.is_bigendian = False
    msg.point_step = step
    msg.row_step = step * n
    msg.is_dense = True
    msg.data = buf.tobytes()
    return msg

