"""VoxelGrid occupancy <-> numpy (the encoding documented in VoxelGrid.msg), surface voxels,
and PointCloud2 of voxel centres. Duck typed over rclpy and rosbags messages; no rclpy import.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

ENCODING_PACKED_BITS = 0
LABEL_UNLABELLED = 255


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
    """Fill a voxpose_msgs/VoxelGrid (rclpy or rosbags-constructed fields) from a Grid."""
    nx, ny, nz = grid.shape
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


def msg_to_grid(msg: Any) -> Grid:
    """voxpose_msgs/VoxelGrid -> Grid, validating encoding, sizes and label count."""
    if int(msg.encoding) != ENCODING_PACKED_BITS:
        raise ValueError(f"unsupported VoxelGrid encoding {msg.encoding}")
    if not msg.voxel_size > 0:
        raise ValueError(f"voxel_size must be positive, got {msg.voxel_size}")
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
    stamps = [int(t.sec) * 1_000_000_000 + int(t.nanosec) for t in getattr(msg, "camera_stamps", [])]
    if len(stamps) != len(msg.cameras_used):
        header = int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)
        return [header] * len(msg.cameras_used)
    return stamps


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

