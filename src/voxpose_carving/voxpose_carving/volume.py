"""Whether a carved person touches the capture volume's faces (a limb cut off). The volume itself:
voxpose_common.volume."""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike


def touches_faces(centres: np.ndarray, lo: ArrayLike, hi: ArrayLike, voxel_size: float) -> list[str]:
    """The faces of the volume lo..hi (x-, x+, y-, y+, z+; the floor z- is where feet belong) that
    an occupied voxel (its centre in `centres`, (N, 3)) lies against."""
    if len(centres) == 0:
        return []
    lo_a, hi_a = np.asarray(lo, float), np.asarray(hi, float)
    near_lo = centres.min(axis=0) < lo_a + voxel_size
    near_hi = centres.max(axis=0) > hi_a - voxel_size
    faces = [("x-", near_lo[0]), ("x+", near_hi[0]), ("y-", near_lo[1]), ("y+", near_hi[1]), ("z+", near_hi[2])]
    return [name for name, hit in faces if hit]
