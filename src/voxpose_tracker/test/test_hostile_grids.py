"""Hostile grids against every tracking method (issue 32): a grid that cannot be one person (the
issue's 200^3 all occupied, a random half-full grid, a checkerboard, a 1 m voxel, an origin of
1e30) is LOST with the reason and counted, cheaply, and the valid frames that follow give the same
poses as without it; a result with a number that is not finite is not a pose; (property-based)
random grids of every kind never raise and never change what the valid frames give when refused."""

from __future__ import annotations

import copy
import dataclasses
import math
import time

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from voxpose_common.rig import STUDIO_VOLUME
from voxpose_common.voxel_conversions import Grid
from voxpose_tracker import LOST, METHODS, TRACKING, TrackResult, make_tracker
from voxpose_tracker.contract import Configuration, FrameStart
from voxpose_tracker.plausibility import PlausibilityParams, implausible, solid_fraction


@pytest.fixture(scope="module")
def frames() -> list[Grid]:
    """Four frames of a studio body (motion `slow`, 15 Hz) carved at 50 mm from true silhouettes."""
    from voxpose_carving.carve import VoxelCarver
    from voxpose_common.camera_models import make_camera
    from voxpose_sim.record import RecordingSpec, body_at
    from voxpose_sim.studio import default_rig, make_view, render

    rig = default_rig()
    views = [make_view(c) for c in rig.cameras]
    carver = VoxelCarver([make_camera(c) for c in rig.cameras], *STUDIO_VOLUME, 0.05)
    spec = RecordingSpec("t", motion="slow", frames=40, empty_frames=0)
    out = []
    for k in range(4):
        _, _, caps = body_at(spec, 2 * k)
        out.append(carver.carve({c.name: render(v, caps)[1] for c, v in zip(rig.cameras, views, strict=True)}))
    return out


def hostile_grids(person: Grid) -> dict[str, Grid]:
    rng = np.random.default_rng(0)
    box = np.array([-0.5, -0.5, 0.0])
    return {
        "200^3 all occupied": Grid(np.ones((200, 200, 200), bool), np.array([-5.0, -5.0, 0.0]), 0.05),
        "random half-full": Grid(rng.random((20, 20, 36)) < 0.5, box, 0.05),
        "checkerboard": Grid(np.indices((20, 20, 36)).sum(axis=0) % 2 == 0, box, 0.05),
        "scattered": Grid(rng.random((60, 60, 44)) < 0.02, np.array([-1.5, -1.5, 0.0]), 0.05),
        "1 m voxels": dataclasses.replace(person, voxel_size=1.0),
        "origin 1e30": dataclasses.replace(person, origin=np.array([1e30, 0.0, 0.0])),
    }


REASONS = {"200^3 all occupied": "8000000 voxels occupy 1e+03 m^3, more than one person (hull.max_volume 1.5 m^3)",
           "random half-full": "not a solid: 5 % of its voxels in full 2x2x2 blocks",
           "checkerboard": "not a solid: 0 % of its voxels in full 2x2x2 blocks",
           "scattered": "not a solid: 0 %",
           "1 m voxels": "voxels occupy 1.09e+03 m^3, more than one person",
           "origin 1e30": "the grid reaches 1e+30 m from the world origin (hull.max_distance 1000 m)"}


@pytest.mark.slow
@pytest.mark.parametrize("method", METHODS)
def test_no_hostile_grid_is_a_person_and_the_valid_frames_after_it_are_as_before(method, frames) -> None:
    reference = make_tracker(method)
    expected = [reference.process(g, k / 7.5) for k, g in enumerate(frames)]
    assert expected[-1].state == TRACKING
    tracker = make_tracker(method)
    results = [tracker.process(frames[0], 0.0), tracker.process(frames[1], 1 / 7.5)]
    for i, (name, grid) in enumerate(hostile_grids(frames[1]).items()):
        t0 = time.perf_counter()
        res = tracker.process(grid, 1 / 7.5 + 0.01 * (i + 1))
        assert time.perf_counter() - t0 < 1.0, name  # the 200^3 grid took 3.1 s and 1.2 GB
        assert res.state == LOST and not res.joints, name
        assert res.event.startswith("not one person: ") and REASONS[name] in res.event, res.event
    assert tracker.counters["implausible"] == len(REASONS)
    results += [tracker.process(g, k / 7.5) for k, g in enumerate(frames[2:], start=2)]
    for got, want in zip(results, expected, strict=True):
        assert got.state == want.state
        assert got.joints.keys() == want.joints.keys()
        for name in want.joints:
            np.testing.assert_array_equal(got.joints[name], want.joints[name])


def test_the_plausibility_check_keeps_real_hulls(frames) -> None:
    """Carved bodies are solid (>= 60 % in full 2x2x2 blocks at 50 mm) and far below the volume;
    the recordings' and the varied suite's every frame: voxpose_bench's test_tracker_on_recordings."""
    p = PlausibilityParams()
    for g in frames:
        n = int(g.occupancy.sum())
        assert implausible(g, n, p) == ""
        assert solid_fraction(g.occupancy) > 0.6 and n * g.voxel_size**3 < 0.2


def test_solid_fraction_against_a_direct_count() -> None:
    rng = np.random.default_rng(3)
    occ = rng.random((7, 6, 5)) < 0.6
    covered = np.zeros_like(occ)
    for i, j, k in np.ndindex(6, 5, 4):
        if occ[i:i + 2, j:j + 2, k:k + 2].all():
            covered[i:i + 2, j:j + 2, k:k + 2] = True
    assert solid_fraction(occ) == pytest.approx(covered.sum() / occ.sum())
    assert solid_fraction(np.ones((2, 2, 2), bool)) == 1.0 and solid_fraction(np.zeros((3, 3, 3), bool)) == 0.0


def test_a_result_that_is_not_finite_is_lost_and_the_model_reset() -> None:
    """The issue's voxel_size >= 1 m gave TRACKING poses with NaN joints: whatever number is not
    finite (joints, centroids, covariance, scores), the result is LOST and the method reset."""
    counters: dict[str, int] = {}
    start = FrameStart(counters)
    resets = []
    cfg = Configuration(np.zeros(3), np.tile([1.0, 0, 0, 0], (10, 1)), np.full((10, 3), 0.1))
    good = TrackResult(TRACKING, config=cfg, centroids=np.zeros((10, 3)), joints={"head": np.array([0, 0, 1.7])},
                       covariance={0: np.ones(9)}, head_score=0.5)
    assert start.finish(good, lambda: resets.append(1)) is good and not resets
    for change, needle in ((("joints", {"head": np.full(3, math.nan)}), "joint head not finite"),
                           (("centroids", np.full((10, 3), math.inf)), "centroids not finite"),
                           (("covariance", {3: np.full(9, math.nan)}), "covariance of part 3 not finite"),
                           (("head_score", math.nan), "head_score not finite"),
                           (("joints", {"head": np.array([1e30, 0, 0])}), "joint head 1e+30 m from the world origin")):
        res = start.finish(dataclasses.replace(good, **dict([change])), lambda: resets.append(1))
        assert res.state == LOST and not res.joints and res.config is None
        assert res.event == f"{needle}: no pose published, model reset" if "origin" not in needle else needle in res.event
    assert counters["non_finite"] == 5 and len(resets) == 5


@pytest.mark.slow
def test_a_metre_voxel_without_the_plausibility_check_is_lost_not_nan(frames) -> None:
    """The issue's case behind the volume check: a body at 1 m voxels gives NaN numbers; with the
    check off the result is still LOST (not finite), never TRACKING."""
    off = PlausibilityParams(max_volume=math.inf, min_solid_fraction=0.0)
    for method in ("ekf", "fit"):
        tracker = make_tracker(method, {"hull": off})
        for k, g in enumerate(frames[:2]):
            tracker.process(g, k / 7.5)
        res = tracker.process(dataclasses.replace(frames[2], voxel_size=1.0), 2 / 7.5)
        assert res.state == LOST and "not finite" in res.event, (method, res.event)


# -- property-based -------------------------------------------------------------------------------

PROPERTY = settings(max_examples=150, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])


@st.composite
def random_grids(draw) -> tuple[Grid, bool]:
    """Noise of any density, checkerboards, stripes and solid blocks at any voxel size the grid
    limits allow; and whether it is noise no person's hull is (random at most half full with 400
    voxels or more, checkerboards, stripes) of at least a torso's volume at voxels up to 110 mm."""
    shape = tuple(draw(st.integers(1, 60)) for _ in range(3))
    kind = draw(st.sampled_from(["random", "checkerboard", "stripes", "block"]))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    density = draw(st.floats(0.0, 1.0))
    if kind == "random":
        occ = rng.random(shape) < density
    elif kind == "checkerboard":
        occ = np.indices(shape).sum(axis=0) % draw(st.integers(2, 3)) == 0
    elif kind == "stripes":
        occ = np.indices(shape)[draw(st.integers(0, 2))] % 2 == 0
    else:
        occ = np.ones(shape, bool)
    vs = draw(st.floats(0.005, 0.25))
    origin = np.array([draw(st.floats(-1.75, 1.0)), draw(st.floats(-1.75, 1.0)), draw(st.floats(0.0, 1.0))])
    n = int(occ.sum())
    noisy = kind in ("checkerboard", "stripes") or (kind == "random" and density <= 0.5 and n >= 400)
    return Grid(occ, origin, vs), noisy and vs <= 0.11 and n * vs**3 >= 0.02


@pytest.fixture(scope="module")
def primed(frames):
    """The paper's tracker tracking the body after two frames."""
    tracker = make_tracker("ekf")
    tracker.process(frames[0], 0.0)
    assert tracker.process(frames[1], 1 / 7.5).state == TRACKING
    return tracker


@pytest.mark.slow
@PROPERTY
@given(random_grids())
def test_a_random_grid_never_raises_and_when_refused_changes_nothing(primed, case) -> None:
    grid, noise = case
    tracker = copy.deepcopy(primed)
    x, P = tracker.ekf.x.copy(), tracker.ekf.P.copy()
    res = tracker.process(grid, 1 / 7.5 + 0.01)
    assert all(np.all(np.isfinite(p)) for p in res.joints.values())
    volume = int(grid.occupancy.sum()) * grid.voxel_size**3
    if noise or volume > 1.5:
        assert res.state == LOST and res.event.startswith("not one person"), res.event
    if res.event.startswith("not one person"):  # as if it had not come
        assert tracker.start.last_stamp == 1 / 7.5 and tracker.tracking
        assert np.array_equal(tracker.ekf.x, x) and np.array_equal(tracker.ekf.P, P)
