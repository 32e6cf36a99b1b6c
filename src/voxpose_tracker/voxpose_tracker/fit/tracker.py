"""The whole-body fit tracker (node `method: fit`): acquisition by several skeleton hypotheses, each
fitted to the hull and scored by how well the whole articulated model explains it, then tracking by
fitting from the prediction, with checks of the mirrored and limb-swapped alternatives and
re-acquisition when the model stops explaining the data; no ROS. Results: voxpose_tracker.contract.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from voxpose_common.body import JOINT_ID, JOINT_NAMES, PARTS, UNLABELLED, mirror_name
from voxpose_common.voxel_conversions import Grid
from voxpose_tracker.contract import INITIALIZING, LOST, TRACKING, Frame, FrameStart, TrackResult, Views
from voxpose_tracker.fit.cameras import Cameras, cameras_from_views
from voxpose_tracker.fit.fitter import FitResult, HullField, SkeletonFitter
from voxpose_tracker.fit.hypotheses import keypoint_hypothesis, standing_hypotheses
from voxpose_tracker.fit.params import FitParams, FitTrackerParams
from voxpose_tracker.fit.pose import capsule_labels, configuration_from_joints
from voxpose_tracker.head import HeadParams, crust_score_at, find_head
from voxpose_tracker.keypoints import exchange_sides, joint_observations, mirrored_cameras, most_mirrored, triangulate
from voxpose_tracker.plausibility import PlausibilityParams

J = JOINT_ID
MIRROR = np.array([J[mirror_name(n)] for n in JOINT_NAMES])
ARMS = [J[f"{p}_{s}"] for p in ("elbow", "wrist") for s in ("left", "right")]
LEGS = [J[f"{p}_{s}"] for p in ("knee", "ankle") for s in ("left", "right")]
STEADY = ("head", "neck", "shoulder_left", "shoulder_right", "hip_left", "hip_right")  # sigma_motion_torso


@dataclasses.dataclass
class _Data:
    """One frame's data as the fit sees it."""

    grid: Grid
    all_pts: np.ndarray  # every occupied voxel's centre
    pts: np.ndarray  # the even subsample the fit's voxel term uses
    field: HullField
    cameras: Cameras | None
    views: Views | None  # as given (the cameras' own resolution: triangulation)
    triangulated: dict[int, tuple[np.ndarray, int]]  # joint id -> (position, cameras): from the keypoints

    @property
    def vs(self) -> float:
        return self.grid.voxel_size


@dataclasses.dataclass
class _FreshJob:
    """A fresh whole-body fit under way: the candidates still to fit, the hull fits so far (each on
    the frame it was fitted to) and the frames it has taken."""

    cands: list[np.ndarray]
    results: list[FitResult] = dataclasses.field(default_factory=list)
    frames: int = 0


class FitTracker:
    """One person, one voxel grid (and optionally the views it was carved from) per call."""

    def __init__(self, params: FitTrackerParams | None = None, fit: FitParams | None = None,
                 head: HeadParams | None = None, person: PlausibilityParams | None = None) -> None:
        self.p = params or FitTrackerParams()
        self.fitter = SkeletonFitter(fit)
        self.head_params = head or HeadParams()
        self.X: np.ndarray | None = None
        self.X_prev: np.ndarray | None = None
        self.H = 1.75
        self.girth = (1.0, 1.0)
        self.centre_xy = np.zeros(2)  # the last frame's voxels' centre on the floor
        self.bad = 0
        self.since_check = 0
        self.since_acquire = 0
        self._fresh_job: _FreshJob | None = None
        self.counters = {"frames": 0, "clock_jumps": 0, "acquisitions": 0, "acquisition_failures": 0, "losses": 0,
                         "switches": 0, "reacquisitions": 0, "keypoints_mirrored": 0,
                         "model_mirrored": 0, "regained": 0}
        self.start = FrameStart(self.counters, person)

    def reset(self) -> None:
        """Forget the model: the next person is acquired from scratch."""
        self.X = self.X_prev = None
        self.start.last_stamp = None
        self.bad = 0
        self._fresh_job = None

    # ------------------------------------------------------------------------------------
    def process(self, grid: Grid, stamp: float, views: Views | None = None) -> TrackResult:
        """The frame's result: the hull's fit, and the silhouettes' with `views`."""
        # origin and size on a micrometre lattice: a VoxelGrid message carries them in float32, and the
        # fit's choices (the highest voxel, near-equal hypotheses) must not hang on its last bits
        grid = dataclasses.replace(grid, origin=np.round(np.asarray(grid.origin, float), 6),
                                   voxel_size=round(float(grid.voxel_size), 6))
        frame = self.start.begin(grid, stamp, self.p.min_voxels, self.p.clock_jump, self.reset)
        if isinstance(frame, TrackResult):
            return frame
        return self.start.finish(self._process(self._data(grid, frame, views), frame), self.reset)

    def _data(self, grid: Grid, frame: Frame, views: Views | None) -> _Data:
        all_pts = frame.points
        # the fit's voxel term weighs as a fixed number of voxels: an even subsample is enough
        pts = all_pts[::max(1, int(np.ceil(len(all_pts) / self.p.max_fit_voxels)))]
        cameras = None
        tri: dict[int, tuple[np.ndarray, int]] = {}
        if views is not None:
            cameras = cameras_from_views(views, self.fitter.p.working_resolution, self.fitter.p.min_keypoint_confidence)
            cameras.prepare(self.fitter.p.pixel_stride)
            if views.keypoints:
                obs = [joint_observations(kp, self.fitter.p.min_keypoint_confidence) for kp in views.keypoints]
                tri = triangulate(views.models, obs, self.p.keypoint_agree)
        return _Data(grid, all_pts, pts, HullField(grid.occupancy, grid.origin, grid.voxel_size), cameras, views, tri)

    def _process(self, d: _Data, frame: Frame) -> TrackResult:
        dt = frame.dt
        if self.X is not None and dt is not None and dt > self.p.max_dt:
            regained = self._regain(d, f"gap of {dt:.2f} s")
            if regained is not None:
                return regained
        if self.X is None or dt is None or dt > self.p.max_dt:
            return self._acquire(d, (frame.reset_event or "first frame") if self.X is None else f"gap of {dt:.2f} s")
        r = self._track(d, dt)
        self.since_check += 1
        event = ""
        jumped = False  # the model switched to another: its change is no motion to carry on
        if self.p.check_every > 0 and self.since_check >= self.p.check_every:
            self.since_check = 0
            alt = self._alternatives(r, d)
            if alt is not None:
                r, event = alt
                jumped = True
        head_score = crust_score_at(d.grid, r.X[J["head"]], self.head_params)
        scored = r
        bad = (r.explained < self.p.min_explained or r.outside > self.p.max_outside
               or head_score < self.p.min_head_score)
        self.bad = self.bad + 1 if bad else 0
        if self.bad >= self.p.loss_frames:
            self.counters["losses"] += 1
            why = (f"model explains {r.explained:.0%} of the voxels, {1000 * r.outside:.0f} mm outside the hull, "
                   f"head score {head_score:.2f}")
            return self._acquire(d, f"lost: {why}", keep=r)
        self.since_acquire += 1
        poorly_covered = d.cameras is not None and r.coverage < self.p.min_coverage
        if self._fresh_job is None and (
                (self.p.reacquire_every > 0 and self.since_acquire >= self.p.reacquire_every) or poorly_covered):
            # a whole-body fit from scratch, preferred to a drifting model when it explains more
            self.since_acquire = 0
            self._fresh_job = _FreshJob(self._candidates(d, True))
        fresh = self._fresh(d, r)  # fitted on this frame: its cost compares with the tracked model's
        if fresh is not None and fresh.cost < r.cost * (1 - self.p.switch_margin):
            self.counters["reacquisitions"] += 1
            r, event = fresh, "re-acquired: a fresh whole-body fit explains the data better"
            jumped = True
        # the velocity of the next prediction: none across a switch or a re-acquisition
        self.X_prev, self.X, self.H, self.girth = (r.X if jumped else self.X), r.X, r.height, r.girth
        return self._result(TRACKING, d, r, event, head_score if r is scored else None)

    def _track(self, d: _Data, dt: float) -> FitResult:
        """The fit from the prediction: the body moves on with its mid-hip's velocity (the paper's
        eq. 5 on the torso), the limbs' own motion about it damped; the joints held near the
        prediction with sigmas that grow with the time step."""
        assert self.X is not None
        scale = float(np.clip(dt * 15.0, 0.5, 3.0))
        vel = (self.X - self.X_prev) if self.X_prev is not None else np.zeros_like(self.X)
        body_vel = vel[[J["hip_left"], J["hip_right"]]].mean(axis=0)
        pred = self.X + (body_vel + self.p.velocity_damping * (vel - body_vel)) * min(scale, 2.0)
        if d.cameras is not None and d.cameras.keypoints and self.p.keypoint_mirror_margin > 0:
            models, kps, margin = d.cameras.models, d.cameras.keypoints, self.p.keypoint_mirror_margin
            flip = mirrored_cameras(models, kps, pred, margin)
            if most_mirrored(flip, kps):
                # most cameras see the other side: the model took the back for the front (exchanging
                # those cameras' keypoints instead would hold it there for good)
                pred, self.X = pred[MIRROR], self.X[MIRROR]
                self.X_prev = self.X_prev[MIRROR] if self.X_prev is not None else None
                self.counters["model_mirrored"] += 1
                flip = mirrored_cameras(models, kps, pred, margin)
            # a camera whose person model took the back for the front: its left and right exchanged
            exchange_sides(kps, flip)
            self.counters["keypoints_mirrored"] += len(flip)
        sig = np.full(len(JOINT_NAMES), self.p.sigma_motion * scale)
        for n in STEADY:
            sig[J[n]] = self.p.sigma_motion_torso * scale
        return self.fitter.fit(pred, self.H, d.pts, d.field, d.vs, d.cameras, pred=pred, sigma_pred=sig,
                               iterations=self.p.track_iterations, height_sigma=self.p.height_sigma_track,
                               girth0=self.girth, girth_sigma=self.p.girth_sigma_track)

    # ------------------------------------------------------------------------------------
    def _alternatives(self, r: FitResult, d: _Data) -> tuple[FitResult, str] | None:
        """The mirrored model (front and back exchanged) and the models with the arms or the legs
        swapped, each fitted briefly; the best is taken when clearly better."""
        best, name = r, ""
        for label, X in (("mirrored", r.X[MIRROR]), ("legs swapped", self._swap(r.X, LEGS)),
                         ("arms swapped", self._swap(r.X, ARMS))):
            alt = self.fitter.fit(X, r.height, d.pts, d.field, d.vs, self._sided(d.cameras, X), iterations=3,
                                  height_sigma=self.p.height_sigma_track, girth0=r.girth,
                                  girth_sigma=self.p.girth_sigma_track)
            if alt.cost < best.cost * (1 - self.p.switch_margin):
                best, name = alt, label
        if name:
            self.counters["switches"] += 1
            return best, f"switched to the {name} model"
        return None

    def _sided(self, cameras: Cameras | None, X: np.ndarray) -> Cameras | None:
        """The cameras with each one's keypoints given the sides of the skeleton X (left and right
        exchanged where X explains them better so) when at most half of them need it: a person
        model without a face to go by (a back, a render) takes the side facing it for the front, so
        that X and its mirror image cost the same on split keypoints and the hull and the
        silhouettes decide; keypoints that mostly agree against X keep their sides and count."""
        if cameras is None or not cameras.keypoints or self.p.keypoint_mirror_margin <= 0:
            return cameras
        flip = mirrored_cameras(cameras.models, cameras.keypoints, X, self.p.keypoint_mirror_margin)
        if most_mirrored(flip, cameras.keypoints):
            return cameras
        sided = dataclasses.replace(cameras, keypoints=list(cameras.keypoints))
        exchange_sides(sided.keypoints, flip)
        return sided

    @staticmethod
    def _swap(X: np.ndarray, idx: list[int]) -> np.ndarray:
        Y = X.copy()
        for i in idx:
            Y[i] = X[MIRROR[i]]
        return Y

    def _hypotheses(self, d: _Data, keep: FitResult | None = None) -> FitResult:
        """Several standing hypotheses (fit.hypotheses) each fitted to the hull, the best few again
        with the silhouettes; the one that explains the data best, refined. `keep`: the tracked
        model, which competes with its mirror image."""
        cands = self._candidates(d, keep is not None)
        if keep is not None:
            cands += [keep.X, keep.X[MIRROR]]
        return self._finish(d, self._hull_fits(d, cands, keep is not None), keep is not None)

    def _candidates(self, d: _Data, tracking: bool) -> list[np.ndarray]:
        """The skeletons to fit afresh: the one the keypoints triangulate and its mirror image (a
        person model may take a back for a front), at acquisition with the standing hypotheses as
        well (the hull and the silhouettes tell front from back where the keypoints cannot); the
        standing hypotheses alone without keypoints."""
        H0 = self._fresh_height(d, tracking)
        from_keypoints = self._keypoint_hypothesis(d, H0)
        if from_keypoints is not None and tracking:
            return [from_keypoints, from_keypoints[MIRROR]]
        standing = standing_hypotheses(d.pts, find_head(d.grid, self.head_params), H0, self.p.headings)
        return standing if from_keypoints is None else [from_keypoints, from_keypoints[MIRROR], *standing]

    def _fresh_height(self, d: _Data, tracking: bool) -> float:
        top = d.pts[:, 2].max() + 0.5 * d.vs
        floor = d.pts[:, 2].min() - 0.5 * d.vs
        return float(np.clip(self.H if tracking else (top - floor), 1.45, 2.05))

    def _fresh_priors(self, tracking: bool) -> dict:
        """The height and girth priors of a fresh fit: loose at acquisition, the tracked ones after."""
        if tracking:
            return {"height_sigma": self.p.height_sigma_track, "girth0": self.girth,
                    "girth_sigma": self.p.girth_sigma_track}
        return {"height_sigma": self.p.height_sigma_acquire, "girth0": (1.0, 1.0), "girth_sigma": None}

    def _hull_fits(self, d: _Data, cands: list[np.ndarray], tracking: bool) -> list[FitResult]:
        """Each candidate fitted to this frame's hull (briefly where the silhouettes fit the best again)."""
        H0, pr = self._fresh_height(d, tracking), self._fresh_priors(tracking)
        its = self.p.hull_iterations if d.cameras is not None else self.p.acquire_iterations
        return [self.fitter.fit(X, H0, d.pts, d.field, d.vs, None, iterations=its, **pr) for X in cands]

    def _finish(self, d: _Data, results: list[FitResult], tracking: bool, stale: bool = False) -> FitResult:
        """Of hull fits, the best few again with the silhouettes (on this frame); the best, refined.
        `stale`: some of the hull fits are of earlier frames, their costs of other hulls; they only
        rank, and the result is always one fitted on this frame (without cameras: the refined fit)."""
        pr = self._fresh_priors(tracking)
        if d.cameras is not None:  # the silhouettes (slower) decide among the hull's best few
            results = sorted(results, key=lambda r: r.cost)[:max(1, self.p.camera_hypotheses)]
            results = [self.fitter.fit(r.X, r.height, d.pts, d.field, d.vs, self._sided(d.cameras, r.X),
                                       iterations=self.p.acquire_iterations, **pr) for r in results]
            stale = False  # every one refitted on this frame
        best = min(results, key=lambda r: r.cost)
        pr["girth0"] = best.girth
        refined = self.fitter.fit(best.X.copy(), best.height, d.pts, d.field, d.vs, self._sided(d.cameras, best.X),
                                  iterations=self.p.refine_iterations, **pr)
        return refined if stale or refined.cost < best.cost else best

    def _fresh(self, d: _Data, r: FitResult) -> FitResult | None:
        """A fresh whole-body fit spread over frames (`fresh_fits_per_frame` candidates fitted to the
        hull of each frame): None while it runs; its result on this frame when the last candidate
        is in (the tracked model and its mirror image compete on this frame)."""
        job = self._fresh_job
        if job is None:
            return None
        per = self.p.fresh_fits_per_frame if self.p.fresh_fits_per_frame > 0 else len(job.cands)
        take, job.cands = job.cands[:per], job.cands[per:]
        job.results += self._hull_fits(d, take, True)
        job.frames += 1
        if job.cands:
            return None
        self._fresh_job = None
        return self._finish(d, job.results + self._hull_fits(d, [r.X, r.X[MIRROR]], True), True,
                            stale=job.frames > 1)

    def _keypoint_hypothesis(self, d: _Data, H: float) -> np.ndarray | None:
        """The skeleton triangulated from the views' keypoints, or None (no keypoints, too few
        joints agreed on)."""
        return keypoint_hypothesis(d.triangulated, H, self.p.keypoint_joints) if d.triangulated else None

    def _regain(self, d: _Data, event: str) -> TrackResult | None:
        """After a gap longer than max_dt (frame sets dropped by a slow graph, a short occlusion): the
        last model and its mirror image, and the keypoints' skeleton and its mirror, fitted afresh
        with the tracked height and girth; None when the best does not explain the frame as a tracked
        model must (then a whole acquisition)."""
        assert self.X is not None
        last = self.X.copy()  # moved with the hull's centre across the floor
        last[:, :2] += d.all_pts[:, :2].mean(axis=0) - self.centre_xy
        cands = [last, last[MIRROR]]
        from_keypoints = self._keypoint_hypothesis(d, self.H)
        if from_keypoints is not None:
            cands += [from_keypoints, from_keypoints[MIRROR]]
        best = self._finish(d, self._hull_fits(d, cands, True), True)
        if best.explained < self.p.min_explained or best.outside > self.p.max_outside:
            return None
        self.counters["regained"] += 1
        return self._adopt(d, best, f"{event}; model regained from the last one")

    def _acquire(self, d: _Data, event: str, keep: FitResult | None = None) -> TrackResult:
        self.counters["acquisitions"] += 1
        best = self._hypotheses(d, keep)
        if best.explained < self.p.min_explained_acquire:
            # no whole-body model explains this frame: skipped, never a confident wrong pose
            self.counters["acquisition_failures"] += 1
            self.X = None
            return TrackResult(LOST, event=f"{event}; no model explains the voxels (the best explains "
                                           f"{best.explained:.0%})")
        return self._adopt(d, best, f"{event}; model acquired")

    def _adopt(self, d: _Data, best: FitResult, event: str) -> TrackResult:
        """A model fitted afresh becomes the tracked one: no velocity, checks and fresh fits from now."""
        self.X, self.X_prev, self.H, self.girth = best.X, best.X, best.height, best.girth
        self.bad = 0
        self.since_check = self.since_acquire = 0
        self._fresh_job = None
        res = self._result(INITIALIZING, d, best, event)
        res.reacquired = True
        return res

    def _result(self, state: int, d: _Data, r: FitResult, event: str, head_score: float | None = None) -> TrackResult:
        self.centre_xy = d.all_pts[:, :2].mean(axis=0)
        cfg, cen = configuration_from_joints(r.X, r.height)
        joints = {n: r.X[i].copy() for i, n in enumerate(JOINT_NAMES)}
        labels = capsule_labels(r.X, r.height, r.girth, d.all_pts, d.vs)
        res = TrackResult(state, config=cfg, centroids=cen, joints=joints, labels=labels, event=event)
        counts = np.bincount(labels[labels != UNLABELLED], minlength=len(PARTS))
        res.measured = {i: int(counts[i]) for i in range(len(PARTS)) if counts[i] >= 3}
        res.unexplained_fraction = float(1.0 - r.explained)
        res.head_score = crust_score_at(d.grid, joints["head"], self.head_params) if head_score is None else head_score
        return res
