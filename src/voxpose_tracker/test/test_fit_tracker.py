"""The whole-body fit tracker around the fit: the prediction's velocity across a change of model,
and a fresh fit spread over frames (`fresh_fits_per_frame`)."""

from __future__ import annotations

import dataclasses
import math

import cv2
import numpy as np
import pytest

from voxpose_common.body import JOINT_ID
from voxpose_common.camera_models import make_camera
from voxpose_common.rig import CameraSpec
from voxpose_common.voxel_conversions import Grid
from voxpose_sim.studio import look_at
from voxpose_tracker.contract import TRACKING, Views
from voxpose_tracker.fit.capsules import body_forward, capsule_coefficients
from voxpose_tracker.fit.hypotheses import template
from voxpose_tracker.fit.params import FitTrackerParams
from voxpose_tracker.fit.tracker import MIRROR, FitTracker

H = 1.75
VS = 0.05
STEP = np.array([0.05, 0.0, 0.0])  # the person walks a voxel (50 mm) a frame along x


def _pose() -> np.ndarray:
    return template(np.array([0.0, 0.0, 0.870 * H]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.3, 0.0]), H,
                    arm_abd=0.5, elbow=0.6)


def _grid(X: np.ndarray, vs: float = VS) -> Grid:
    """The grid of the voxel centres inside the skeleton's own capsules (brute force)."""
    caps = capsule_coefficients(body_forward(X), H)
    a, b = caps.ends(X)
    lo = np.round((np.minimum(a, b).min(axis=0) - 0.15) / vs) * vs
    shape = np.ceil((np.maximum(a, b).max(axis=0) + 0.15 - lo) / vs).astype(int)
    c = lo + (np.argwhere(np.ones(shape, bool)) + 0.5) * vs
    inside = np.zeros(len(c), bool)
    for k in range(len(a)):
        ab = b[k] - a[k]
        t = np.clip((c - a[k]) @ ab / max(ab @ ab, 1e-12), 0, 1)
        inside |= np.linalg.norm(c - (a[k] + t[:, None] * ab), axis=1) <= caps.radius[k]
    return Grid(inside.reshape(shape), lo, vs)


def _pinhole(eye, D=(0.0, 0.0, 0.0, 0.0, 0.0), size=(320, 240)):
    R, T = look_at(np.array(eye, float), np.array([0.0, 0.0, 1.0]))
    w, h = size
    return make_camera(CameraSpec("c", w, h, "pinhole", {"K": [0.95 * w, 0, w / 2, 0, 0.95 * w, h / 2, 0, 0, 1],
                                                          "D": list(D)}, R, T))


def _views(X: np.ndarray) -> Views:
    """Three cameras' silhouettes of the skeleton's capsules (their 20 mm voxels projected, closed)."""
    fine = _grid(X, 0.02)
    surface = fine.origin + (np.argwhere(fine.occupancy) + 0.5) * 0.02
    models, sils = [], []
    for eye in ([3.0, 1.0, 2.2], [-1.0, 3.0, 2.0], [-2.5, -2.0, 1.8]):
        cam = _pinhole(eye)
        uv = np.round(cam.project(surface)[0]).astype(int)
        ok = (uv[:, 0] >= 0) & (uv[:, 0] < 320) & (uv[:, 1] >= 0) & (uv[:, 1] < 240)
        sil = np.zeros((240, 320), np.uint8)
        sil[uv[ok, 1], uv[ok, 0]] = 255
        models.append(cam)
        sils.append(cv2.morphologyEx(sil, cv2.MORPH_CLOSE, np.ones((3, 3), np.uint8)))
    return Views(models, sils)


# -- the prediction's velocity ------------------------------------------------------------------

def _tracking(check_every: int = 0, **kw) -> tuple[FitTracker, list[np.ndarray]]:
    """A tracker that acquired frame 0 of the walking person and tracked frame 1 (its X_prev the
    first frame's X, the model moving); the truth of each frame."""
    truth = [_pose() + k * STEP for k in range(4)]
    tr = FitTracker(FitTrackerParams(headings=2, check_every=check_every, reacquire_every=0, **kw))
    tr.process(_grid(truth[0]), 1.0)
    X0 = np.array(tr.X)
    assert tr.process(_grid(truth[1]), 1.0 + 1 / 15).state == TRACKING
    np.testing.assert_array_equal(tr.X_prev, X0)  # ordinary tracking: the previous frame's X
    assert np.abs(tr.X - X0).max() > 0.01
    return tr, truth


def _prediction_of_next_frame(tr: FitTracker, grid: Grid, stamp: float) -> np.ndarray:
    """The prediction the tracking fit of the next frame starts from."""
    fit, preds = tr.fitter.fit, []

    def spy(*a, **k):
        if k.get("pred") is not None:
            preds.append(k["pred"].copy())
        return fit(*a, **k)

    tr.fitter.fit = spy  # type: ignore[method-assign]
    tr.process(grid, stamp)
    tr.fitter.fit = fit  # type: ignore[method-assign]
    return preds[0]


def test_ordinary_tracking_carries_the_velocity_on() -> None:
    tr, truth = _tracking()
    X1, X0 = np.array(tr.X), np.array(tr.X_prev)
    pred = _prediction_of_next_frame(tr, _grid(truth[2]), 1.0 + 2 / 15)
    hips = [JOINT_ID["hip_left"], JOINT_ID["hip_right"]]
    assert np.abs(pred - X1).max() > 0.01  # the last step carried on
    # one frame interval (1/15 s): the mid-hip moves on by its last step
    moved = X1[hips].mean(axis=0) - X0[hips].mean(axis=0)
    np.testing.assert_allclose(pred[hips].mean(axis=0) - X1[hips].mean(axis=0), moved, atol=1e-12)


@pytest.mark.parametrize("how", ["switch", "re-acquisition"])
def test_no_velocity_across_a_switch_or_a_reacquisition(how: str) -> None:
    tr, truth = _tracking(check_every=1)
    X_old = np.array(tr.X)
    taken = []

    def other(r):
        alt = dataclasses.replace(r, X=r.X[MIRROR].copy(), cost=0.5 * r.cost)  # a jump: left and right exchanged
        taken.append(alt)
        return alt

    if how == "switch":
        tr._alternatives = lambda r, d: (other(r), "switched to the mirrored model")  # type: ignore[method-assign]
    else:
        tr._alternatives = lambda r, d: None  # type: ignore[method-assign]
        tr._fresh = lambda d, r: other(r)  # type: ignore[method-assign]
    res = tr.process(_grid(truth[2]), 1.0 + 2 / 15)
    assert res.state == TRACKING and ("switched" if how == "switch" else "re-acquired") in res.event, res.event
    np.testing.assert_array_equal(tr.X, taken[0].X)
    np.testing.assert_array_equal(tr.X_prev, tr.X)  # not X_old: the jump is no motion
    assert np.abs(X_old - tr.X).max() > 0.1
    for name in ("_alternatives", "_fresh"):  # back to the class's own
        vars(tr).pop(name, None)
    tr.p.check_every = 0
    X2 = np.array(tr.X)
    np.testing.assert_array_equal(_prediction_of_next_frame(tr, _grid(truth[3]), 1.0 + 3 / 15), X2)


def test_a_fresh_fit_not_taken_leaves_the_velocity() -> None:
    tr, truth = _tracking()
    X1 = np.array(tr.X)
    tr._fresh = lambda d, r: dataclasses.replace(r, X=r.X[MIRROR].copy())  # type: ignore[method-assign]
    res = tr.process(_grid(truth[2]), 1.0 + 2 / 15)  # (the same cost: not better by switch_margin)
    assert "re-acquired" not in res.event
    np.testing.assert_array_equal(tr.X_prev, X1)


# -- a fresh fit spread over frames -------------------------------------------------------------

@pytest.mark.parametrize(("k", "silhouettes"), [(1, False), (5, False), (5, True)])
def test_a_spread_fresh_fit_takes_k_candidates_a_frame_and_ends_on_the_current_frame(k: int,
                                                                                     silhouettes: bool) -> None:
    """With n candidates the fresh result comes on the ceil(n / k)-th frame of the fit (the one it
    starts on counted as the first), after at most k hull fits on each frame before; it is fitted
    on that frame even when the earlier frames' hulls gave their fits lower costs. (With the
    silhouettes the person stands still: one set of views.)"""
    p = FitTrackerParams(headings=2, check_every=0, reacquire_every=1, fresh_fits_per_frame=k, refine_iterations=5,
                         min_coverage=0.0)
    tr = FitTracker(p)
    truth = [_pose() + (0 if silhouettes else j) * STEP for j in range(20)]
    views = _views(truth[0]) if silhouettes else None
    tr.process(_grid(truth[0]), 1.0, views)
    n_cands: list[int] = []
    candidates, fresh_of, fit = tr._candidates, tr._fresh, tr.fitter.fit
    frame, last = [0], [0]
    calls: list[tuple[int, dict, object]] = []  # (frame, the call's arguments, its result)
    fresh: dict[int, object] = {}

    def spy(X0, H0, pts, field, vs, cams=None, **kw):
        res = fit(X0, H0, pts, field, vs, cams, **kw)
        if kw.get("pred") is None and frame[0] < last[0]:
            res = dataclasses.replace(res, cost=1e-3 * res.cost)  # an earlier, "easier" hull
        calls.append((frame[0], dict(kw, pts=pts, cams=cams), res))
        return res

    def candidates_spy(d, tracking):
        out = candidates(d, tracking)
        n_cands.append(len(out))
        return out

    def fresh_spy(d, r):
        if frame[0] == 1:
            last[0] = math.ceil(n_cands[0] / k)
        fresh[frame[0]] = fresh_of(d, r)
        return fresh[frame[0]]

    tr.fitter.fit = spy  # type: ignore[method-assign, assignment]
    tr._fresh, tr._candidates = fresh_spy, candidates_spy  # type: ignore[method-assign]
    for j in range(1, 20):
        frame[0] = j
        tr.process(_grid(truth[j]), 1.0 + j / 15, views)
        if fresh.get(j) is not None:
            break
    n = n_cands[0]
    assert n > k and len(n_cands) == 1
    assert [j for j, f in fresh.items() if f is not None] == [math.ceil(n / k)]
    hull_fits = [sum(1 for f, kw, _ in calls if f == j and kw.get("pred") is None and kw["cams"] is None
                     and kw["iterations"] == (p.hull_iterations if views else p.acquire_iterations))
                 for j in range(1, last[0] + 1)]
    assert hull_fits == [k] * (last[0] - 1) + [n - k * (last[0] - 1) + 2]  # + the tracked model and its mirror
    # the result is fitted on the last frame, not an earlier one: on the hull alone the refined fit
    # of the best on that frame's hull; with the silhouettes one of the best fitted again with them
    on_last = [(kw, res) for f, kw, res in calls if f == last[0]]
    tracked_pts = next(kw["pts"] for kw, _ in on_last if kw.get("pred") is not None)
    kw = next(kw for kw, res in on_last if res is fresh[last[0]])
    assert kw["pts"] is tracked_pts
    if silhouettes:
        assert kw["cams"] is not None
        assert sum(1 for kw, _ in on_last if kw["cams"] is not None and kw.get("pred") is None) == \
            p.camera_hypotheses + 1  # the best few again with the silhouettes, and the refined fit
    else:
        assert kw is on_last[-1][0] and kw["iterations"] == p.refine_iterations


# -- a gap -------------------------------------------------------------------------------------

@pytest.mark.parametrize("moved", [0.0, 0.6])
def test_after_a_gap_the_last_model_is_fitted_afresh_not_the_standing_hypotheses(moved: float) -> None:
    """A gap longer than max_dt (frame sets a slow graph dropped): the last model (carried across the
    floor with the hull) and its mirror image fitted to the frame, no whole acquisition; the pose
    as near the truth as a tracked frame's, and no velocity carried across the gap."""
    tr, truth = _tracking()
    far = truth[1] + np.array([moved, 0.0, 0.0])
    fits = []
    fit = tr.fitter.fit

    def counted(*a, **k):
        fits.append(1)
        return fit(*a, **k)

    tr.fitter.fit = counted  # type: ignore[method-assign]
    r = tr.process(_grid(far), 1.0 + 1 / 15 + 1.0)
    tr.fitter.fit = fit  # type: ignore[method-assign]
    assert r.reacquired and "model regained from the last one" in r.event
    assert tr.counters["regained"] == 1 and tr.counters["acquisitions"] == 1
    assert len(fits) == 2 + 1  # the two candidates fitted to the hull (no views here), the best refined
    err = np.mean([np.linalg.norm(r.joints[n] - far[JOINT_ID[n]]) for n in r.joints])
    assert err < 0.06, err
    np.testing.assert_array_equal(tr.X_prev, tr.X)


def test_after_a_gap_a_model_that_explains_nothing_is_acquired_anew() -> None:
    tr, truth = _tracking()
    other = template(np.array([0.0, 0.0, 0.870 * H]), np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), H,
                     arm_abd=1.4, elbow=0.0)
    tr.X = tr.X + np.array([0.0, 0.0, 1.5])  # a model far above anyone: it regains nothing
    tr.process(_grid(other), 1.0 + 1 / 15 + 1.0)
    assert tr.counters["acquisitions"] == 2
