"""Hostile VoxelGrid messages (issue 32): a grid whose voxel size, origin or dimensions are not finite
or beyond the limits (the capture volume when known) is refused from its header before its
occupancy is read; a grid naming more cameras than its uint8 fields count is refused; and
(property-based) nothing but ValueError out of msg_to_grid whatever the message, with bounded memory."""

from __future__ import annotations

import math
import tracemalloc
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from voxpose_common.rig import STUDIO_VOLUME
from voxpose_common.voxel_conversions import (
    Grid,
    GridLimitError,
    GridLimits,
    grid_to_msg,
    msg_to_grid,
    pack_occupancy,
)

STUDIO = GridLimits(volume=(np.array(STUDIO_VOLUME[0]), np.array(STUDIO_VOLUME[1])),
                    cameras=frozenset({"cam0", "cam1", "cam2", "cam3"}))


class Untouchable:
    """Occupancy that must not be read (the grid is refused from its header first)."""

    def __bytes__(self) -> bytes:
        raise AssertionError("the occupancy was read")

    def tobytes(self) -> bytes:
        raise AssertionError("the occupancy was read")


def grid_msg(shape=(4, 4, 4), origin=(0.0, 0.0, 0.0), voxel_size=0.05, occupancy=None, cameras=("cam0", "cam1"),
             labels=b"") -> SimpleNamespace:
    """A VoxelGrid as the conversions see it (duck typed), all voxels occupied unless `occupancy`."""
    occ = pack_occupancy(np.ones(shape, bool)) if occupancy is None else occupancy
    return SimpleNamespace(
        encoding=0, voxel_size=voxel_size, size_x=shape[0], size_y=shape[1], size_z=shape[2],
        origin=SimpleNamespace(x=origin[0], y=origin[1], z=origin[2]), occupancy=occ, labels=labels,
        cameras_used=list(cameras), cameras_expected=len(cameras), camera_stamps=[],
        header=SimpleNamespace(stamp=SimpleNamespace(sec=1, nanosec=0)))


def test_the_issues_200_cubed_grid_is_refused_from_its_header_in_the_studio() -> None:
    """200^3 voxels of 50 mm all occupied (a 1 MB message): 10 m a side, not inside the studio's
    3.5 x 3.5 x 2.2 m volume; refused before its occupancy is read."""
    msg = grid_msg((200, 200, 200), origin=(-5.0, -5.0, 0.0), occupancy=Untouchable())
    with pytest.raises(GridLimitError, match=r"grid \[-5, -5, 0\] to \[5, 5, 10\] m is not inside the "
                                             r"capture volume \[-1.75, -1.75, 0\] to \[1.75, 1.75, 2.2\] m"):
        msg_to_grid(msg, STUDIO)


def test_the_issues_200_cubed_grid_without_a_volume_costs_little() -> None:
    """Without a capture volume it is within the sane maxima (8 M of at most 16 M voxels): unpacked
    in well under a second and 20 MB (the tracker refuses it as no person: its test_hostile_grids)."""
    msg = grid_msg((200, 200, 200), origin=(-5.0, -5.0, 0.0))
    assert len(msg.occupancy) == 1_000_000
    tracemalloc.start()
    try:
        grid = msg_to_grid(msg)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert grid.shape == (200, 200, 200) and peak < 20e6, peak


@pytest.mark.parametrize(("field", "value", "needle"), [
    ("voxel_size", math.nan, "voxel_size nan m outside 0.005..0.25 m"),
    ("voxel_size", math.inf, "voxel_size inf m outside"),
    ("voxel_size", 0.0, "voxel_size 0 m outside"),
    ("voxel_size", -0.05, "voxel_size -0.05 m outside"),
    ("voxel_size", 1.0, "voxel_size 1 m outside 0.005..0.25 m"),
    ("voxel_size", 1e-9, "voxel_size 1e-09 m outside"),
    ("origin", (math.nan, 0.0, 0.0), "origin [nan, 0.0, 0.0] is not finite"),
    ("origin", (0.0, -math.inf, 0.0), "is not finite"),
    ("origin", (1e30, 0.0, 0.0), "not inside the capture volume"),
    ("shape", (100_000, 100_000, 100_000), "grid 100000x100000x100000: more than 16000000 voxels"),
    ("shape", (2**32 - 1, 1, 1), "more than 16000000 voxels"),
    ("cameras", [f"c{i}" for i in range(300)], "names 300 cameras: more than the uint8 cameras_expected"),
    ("cameras", ["cam0", "cam0"], "names a camera more than once"),
    ("cameras", ["cam0", "intruder"], "names cameras that are not the rig's: intruder"),
])
def test_a_header_beyond_the_limits_is_refused_before_the_occupancy_is_read(field, value, needle) -> None:
    kwargs = {field: value, "occupancy": Untouchable()}
    with pytest.raises(GridLimitError, match=needle.replace("[", r"\[").replace("]", r"\]").replace(".", r"\.")):
        msg_to_grid(grid_msg(**kwargs), STUDIO)


def test_without_a_volume_the_grid_must_stay_near_the_world_origin() -> None:
    with pytest.raises(GridLimitError, match="reaches farther than 1000 m from the world origin"):
        msg_to_grid(grid_msg(origin=(1e30, 0.0, 0.0), occupancy=Untouchable()))
    assert msg_to_grid(grid_msg(origin=(900.0, 0.0, 0.0))).occupancy.all()


def test_carvings_grids_fit_the_limits_to_the_last_voxel() -> None:
    """A box of the volume rounded up to whole voxels (carving's) passes; one more voxel beyond the
    margin does not."""
    lo, hi = np.array(STUDIO_VOLUME[0]), np.array(STUDIO_VOLUME[1])
    shape = tuple(int(n) for n in np.ceil((hi - lo) / 0.05 - 1e-9))
    assert msg_to_grid(grid_msg(shape, tuple(lo), 0.05), STUDIO).shape == shape
    with pytest.raises(GridLimitError):
        msg_to_grid(grid_msg(shape, tuple(lo - 0.55), 0.05), STUDIO)


def test_grid_to_msg_refuses_what_a_voxel_grids_unsigned_fields_cannot_hold() -> None:
    grid = Grid(np.zeros((2, 2, 2), bool), np.zeros(3), 0.05, cameras_used=[f"c{i}" for i in range(300)],
                cameras_expected=300)
    with pytest.raises(ValueError, match="from 300 of 300 cameras does not fit a VoxelGrid"):
        grid_to_msg(grid, grid_msg())


# -- property-based: any message ------------------------------------------------------------------

SMALL = GridLimits(max_voxels=200_000)
any_float = st.floats(allow_nan=True, allow_infinity=True)
MUTATIONS = {
    "encoding": st.integers(1, 255),
    "voxel_size": any_float,
    "x": any_float, "y": any_float, "z": any_float,
    "size_x": st.integers(0, 2**32 - 1), "size_y": st.integers(0, 2**32 - 1), "size_z": st.integers(0, 1000),
    "occupancy": st.binary(max_size=5000),
    "labels": st.binary(max_size=2000),
    "cameras_used": st.lists(st.text(max_size=8), max_size=300),
}


@st.composite
def voxel_grids(draw) -> SimpleNamespace:
    """A valid grid of the studio (random occupancy) with up to three fields made hostile."""
    shape = (draw(st.integers(0, 30)), draw(st.integers(0, 30)), draw(st.integers(0, 40)))
    occ = np.random.default_rng(draw(st.integers(0, 2**32 - 1))).random(shape) < draw(st.floats(0, 1))
    origin = tuple(draw(st.floats(lo, hi - 1.5)) for lo, hi in zip(*STUDIO_VOLUME, strict=True))
    cams = draw(st.lists(st.sampled_from(sorted(STUDIO.cameras)), min_size=1, max_size=4, unique=True))
    msg = grid_msg(shape, origin, 0.05, pack_occupancy(occ), cams)
    for name in draw(st.sets(st.sampled_from(sorted(MUTATIONS)), max_size=3)):
        value = draw(MUTATIONS[name])
        setattr(msg.origin if name in "xyz" else msg, name, value)
    return msg


PROPERTY = settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])


@PROPERTY
@given(voxel_grids(), st.booleans())
def test_any_voxel_grid_converts_within_the_limits_or_is_a_value_error(msg, in_studio) -> None:
    limits = GridLimits(max_voxels=SMALL.max_voxels, volume=STUDIO.volume, cameras=STUDIO.cameras) if in_studio \
        else SMALL
    tracemalloc.start()
    try:
        try:
            grid = msg_to_grid(msg, limits)
        except ValueError:
            grid = None
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 4e6, peak  # at most 200 000 voxels: 25 kB packed, 200 kB as bools, and copies
    if grid is not None:
        assert math.prod(grid.shape) <= limits.max_voxels
        assert np.all(np.isfinite(grid.origin)) and limits.min_voxel_size <= grid.voxel_size <= limits.max_voxel_size
        assert len(grid.cameras_used) == len(set(grid.cameras_used)) <= 255
        if in_studio:
            assert set(grid.cameras_used) <= STUDIO.cameras
            assert np.all(grid.origin >= STUDIO.volume[0] - limits.volume_margin)
        assert grid.labels is None or grid.labels.size == int(grid.occupancy.sum())
