"""The whole-body fit tracker (issue 14; `tracker.method: fit`): acquisition by several skeleton
hypotheses, each fitted to the hull and scored by how well the whole articulated model explains it,
then tracking by fitting from the prediction, with checks of the mirrored and limb-swapped
alternatives and re-acquisition when the model stops explaining the data; no ROS.

Results are `TrackResult`s as the paper's tracker gives them (states, joints, the 10 parts as a
`Configuration`, voxel labels), so the node and the benchmarks take either tracker.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from voxpose_common.body import FULL_MODEL_PARTS, JOINT_ID, JOINT_NAMES, mirror_name
from voxpose_common.rotations import matrix_to_quaternion
from voxpose_common.voxel_conversions import Grid
from voxpose_tracker.acquisition import AcquisitionParams, _frame, acquire, crust_score_at
from voxpose_tracker.body_model import N_PARTS, Configuration
from voxpose_tracker.labelling import UNLABELLED
from voxpose_tracker.skeleton_fit import (
    FOREARM,
    HIP_HW,
    HIP_Z,
    LIMBS,
    NECK_Z,
    SHANK,
    SHOULDER_HW,
    SHOULDER_Z,
    THIGH,
    UPPER_ARM,
    Cameras,
    FitParams,
    FitResult,
    HullField,
    SkeletonFitter,
    body_forward,
    capsule_coefficients,
    nearest_capsule,
    search_limb,
)
from voxpose_tracker.tracker import INITIALIZING, LOST, NO_PERSON, TRACKING, TrackResult, jumped_back

J = JOINT_ID
MIRROR = np.array([J[mirror_name(n)] for n in JOINT_NAMES])
ARMS = [J[f"{p}_{s}"] for p in ("elbow", "wrist") for s in ("left", "right")]
LEGS = [J[f"{p}_{s}"] for p in ("knee", "ankle") for s in ("left", "right")]
# capsule -> part id of the 10-part model (for the voxel labels)
CAPSULE_PART = {"head": 1, "neck": 0, "torso_left": 0, "torso_right": 0, "pelvis": 0,
                "upper_arm_left": 2, "upper_arm_right": 3, "forearm_left": 4, "forearm_right": 5,
                "hand_left": 4, "hand_right": 5, "thigh_left": 6, "thigh_right": 7, "calf_left": 8, "calf_right": 9,
                "foot_left": 8, "foot_right": 9}


@dataclass
class FitTrackerParams:
    min_voxels: int = 20  # fewer: no person in view
    headings: int = 8  # acquisition: body headings tried
    acquire_iterations: int = 8  # per hypothesis
    refine_iterations: int = 8  # the best hypothesis, further
    track_iterations: int = 4  # per tracking frame
    velocity_damping: float = 0.5  # prediction: this share of the last frame's motion
    sigma_motion: float = 0.12  # m per 1/15 s, limbs' joints about their prediction
    sigma_motion_torso: float = 0.06  # m per 1/15 s, head, neck, shoulders, hips
    min_explained: float = 0.55  # loss: fewer occupied voxels near the model than this ...
    max_outside: float = 0.02  # ... or the model's axis this far outside the hull on average (m)
    loss_frames: int = 2  # ... for this many frames in a row: re-acquire
    min_explained_acquire: float = 0.35  # an acquisition explaining fewer voxels: the frame is skipped (LOST)
    check_every: int = 10  # frames between checks of the mirrored / limb-swapped alternatives (0: never)
    switch_margin: float = 0.2  # an alternative is taken when its cost is this much lower (fraction)
    max_dt: float = 0.5  # s; a longer gap re-acquires
    clock_jump: float = 1.0  # s; a stamp this far before the previous frame's resets the tracker (less: stale)
    limb_search: bool = False  # search each limb's configuration as well (acquisition, tracking); with the
    #                            girth fixed it gave the same median at 3x the time and a worse worst case
    max_fit_voxels: int = 400  # the fit uses an even subsample of at most this many occupied voxels
    min_head_score: float = 0.05  # loss also when the crust score at the model's head falls below this
    reacquire_every: int = 30  # frames between fresh whole-body fits compared with the tracked one (0: never)
    height_sigma_acquire: float = 0.12  # m, body height prior at acquisition (from the hull)
    height_sigma_track: float = 0.002  # m, afterwards (about the running value: nearly fixed)
    girth_sigma_track: float = 0.002  # girth factors while tracking (likewise)
    min_coverage: float = 0.95  # with silhouettes: a fresh whole-body fit at once when fewer of the sampled
    #                            silhouette pixels than this are near the tracked model (0: only every reacquire_every)
    camera_hypotheses: int = 4  # with silhouettes: the hypotheses are fitted to the hull, and this many
    #                             of the best are fitted again with the silhouettes to choose among them


def template(neck: np.ndarray, up: np.ndarray, fwd: np.ndarray, H: float, arm_abd: float = 0.15,
             arm_flex: float = 0.0, elbow: float = 0.1, leg_abd: float = 0.05) -> np.ndarray:
    """A standing skeleton (14, 3) hanging from the neck along `up`, facing `fwd`."""
    up = up / np.linalg.norm(up)
    f = fwd - (fwd @ up) * up
    f /= np.linalg.norm(f) + 1e-9
    left = np.cross(up, f)
    X = np.zeros((len(JOINT_NAMES), 3))
    X[J["neck"]] = neck
    X[J["head"]] = neck + up * 0.065 * H
    mid_hip = neck - up * (NECK_Z - HIP_Z) * H
    mid_sh = neck - up * (NECK_Z - SHOULDER_Z) * H
    for s, sg in (("left", 1.0), ("right", -1.0)):
        sh = mid_sh + sg * left * SHOULDER_HW * H
        d_ua = -up * np.cos(arm_abd) + sg * left * np.sin(arm_abd)
        d_ua = d_ua * np.cos(arm_flex) + f * np.sin(arm_flex)
        el = sh + d_ua / np.linalg.norm(d_ua) * UPPER_ARM * H
        d_fa = d_ua / np.linalg.norm(d_ua) * np.cos(elbow) + f * np.sin(elbow)
        wr = el + d_fa / np.linalg.norm(d_fa) * FOREARM * H
        hip = mid_hip + sg * left * HIP_HW * H
        d_l = -up * np.cos(leg_abd) + sg * left * np.sin(leg_abd)
        kn = hip + d_l * THIGH * H
        an = kn + d_l * SHANK * H
        for n, p in (("shoulder", sh), ("elbow", el), ("wrist", wr), ("hip", hip), ("knee", kn), ("ankle", an)):
            X[J[f"{n}_{s}"]] = p
    return X


PART_JOINTS = {  # part: (distal end, proximal end) of its z axis; torso from mid-hip to neck
    "head": ("neck", "head"), "upper_arm_left": ("elbow_left", "shoulder_left"),
    "upper_arm_right": ("elbow_right", "shoulder_right"), "lower_arm_left": ("wrist_left", "elbow_left"),
    "lower_arm_right": ("wrist_right", "elbow_right"), "thigh_left": ("knee_left", "hip_left"),
    "thigh_right": ("knee_right", "hip_right"), "calf_left": ("ankle_left", "knee_left"),
    "calf_right": ("ankle_right", "knee_right"),
}
PART_RADIUS = {"upper_arm": 0.026, "lower_arm": 0.021, "thigh": 0.043, "calf": 0.031}


def configuration_from_joints(X: np.ndarray, H: float) -> tuple[Configuration, np.ndarray]:
    """The 10 parts (Figure 5 frames: z along the part, x forward) from the joints, and their
    centroids, so that the BodyPose parts follow the fitted skeleton."""
    fwd = body_forward(X)
    q = np.zeros((N_PARTS, 4))
    half = np.zeros((N_PARTS, 3))
    cen = np.zeros((N_PARTS, 3))
    mid_hip = 0.5 * (X[J["hip_left"]] + X[J["hip_right"]])
    z = X[J["neck"]] - mid_hip
    cen[0], q[0] = 0.5 * (X[J["neck"]] + mid_hip), matrix_to_quaternion(_frame(z, fwd))
    half[0] = (0.057 * H, 0.1 * H, 0.5 * np.linalg.norm(z))
    for i, name in enumerate(FULL_MODEL_PARTS[1:], start=1):
        a, b = PART_JOINTS[name]
        d = X[J[b]] - X[J[a]]
        if name == "head":
            cen[i] = X[J["head"]]
            half[i] = (0.049 * H, 0.049 * H, 0.065 * H)
        else:
            cen[i] = 0.5 * (X[J[a]] + X[J[b]])
            r = PART_RADIUS[name.rsplit("_", 1)[0]] * H
            half[i] = (r, r, 0.5 * np.linalg.norm(d))
        q[i] = matrix_to_quaternion(_frame(d, fwd))
    return Configuration(cen[0].copy(), q, half), cen


class FitTracker:
    """One person, one voxel grid (and optionally the silhouettes) per call."""

    def __init__(self, params: FitTrackerParams | None = None, fit: FitParams | None = None,
                 acq: AcquisitionParams | None = None) -> None:
        self.p = params or FitTrackerParams()
        self.fitter = SkeletonFitter(fit)
        self.acq_params = acq or AcquisitionParams()
        self.X: np.ndarray | None = None
        self.X_prev: np.ndarray | None = None
        self.H = 1.75
        self.girth = (1.0, 1.0)
        self.last_stamp: float | None = None
        self.bad = 0
        self.since_check = 0
        self.since_acquire = 0
        self.counters = {"frames": 0, "clock_jumps": 0, "acquisitions": 0, "acquisition_failures": 0, "losses": 0, "switches": 0,
                         "reacquisitions": 0}

    def reset(self) -> None:
        self.X = self.X_prev = None
        self.last_stamp = None
        self.bad = 0

    # ------------------------------------------------------------------------------------
    def process(self, grid: Grid, stamp: float, cameras: Cameras | None = None) -> TrackResult:
        self.counters["frames"] += 1
        # origin and size on a micrometre lattice: a VoxelGrid message carries them in float32, and the
        # fit's choices (the highest voxel, near-equal hypotheses) must not hang on its last bits
        grid = dataclasses.replace(grid, origin=np.round(np.asarray(grid.origin, float), 6),
                                   voxel_size=round(float(grid.voxel_size), 6))
        idx = grid.occupied_indices()
        if len(idx) < self.p.min_voxels:
            self.reset()
            return TrackResult(NO_PERSON, event="no person in view")
        dt = None if self.last_stamp is None else stamp - self.last_stamp
        jump = jumped_back(dt, self.p.clock_jump)
        if jump:  # a clock corrected, a recording restarted: start again
            self.counters["clock_jumps"] += 1
            self.reset()
            dt = None
        if dt is not None and dt <= 0:
            return TrackResult(LOST, stale=True, event=f"stamp not after the previous one (dt {dt:.3f} s): frame skipped")
        self.last_stamp = stamp
        all_pts = grid.centres(idx)
        # the fit's voxel term weighs as a fixed number of voxels: an even subsample is enough
        pts = all_pts[::max(1, int(np.ceil(len(all_pts) / self.p.max_fit_voxels)))]
        field = HullField(grid.occupancy, grid.origin, grid.voxel_size)
        if cameras is not None:
            cameras.prepare(self.fitter.p.pixel_stride)
        vs = grid.voxel_size
        if self.X is None or dt is None or dt > self.p.max_dt:
            return self._acquire(grid, pts, field, vs, cameras, (jump or "first frame") if self.X is None else f"gap of {dt:.2f} s",
                                 all_pts=all_pts)
        # -- tracking: fit from the prediction ------------------------------------------------
        scale = float(np.clip(dt * 15.0, 0.5, 3.0))
        # prediction: the body moves on with its mid-hip's velocity (the paper's eq. 5 on the
        # torso), the limbs' own motion about it is damped
        vel = (self.X - self.X_prev) if self.X_prev is not None else np.zeros_like(self.X)
        hips = [J["hip_left"], J["hip_right"]]
        body_vel = vel[hips].mean(axis=0)
        pred = self.X + (body_vel + self.p.velocity_damping * (vel - body_vel)) * min(scale, 2.0)
        sig = np.full(len(JOINT_NAMES), self.p.sigma_motion * scale)
        for n in ("head", "neck", "shoulder_left", "shoulder_right", "hip_left", "hip_right"):
            sig[J[n]] = self.p.sigma_motion_torso * scale
        r = self.fitter.fit(pred, self.H, pts, field, vs, cameras, pred=pred, sigma_pred=sig,
                            iterations=self.p.track_iterations, height_sigma=self.p.height_sigma_track,
                            girth0=self.girth, girth_sigma=self.p.girth_sigma_track)
        if self.p.limb_search:
            X = r.X.copy()
            for limb, (_, m, e) in LIMBS.items():
                X[[J[m], J[e]]] = search_limb(limb, X, r.height, r.girth, pts, field, vs)
            if not np.allclose(X, r.X):
                sig2 = sig.copy()
                for _, m, e in LIMBS.values():
                    sig2[[J[m], J[e]]] = 1.0  # the searched limbs: no motion prior
                r2 = self.fitter.fit(X, r.height, pts, field, vs, cameras, pred=pred, sigma_pred=sig2,
                                     iterations=self.p.track_iterations, height_sigma=self.p.height_sigma_track,
                                     girth0=r.girth, girth_sigma=self.p.girth_sigma_track)
                if r2.cost < r.cost:  # (data and body priors; the motion term left out)
                    r = r2
        self.since_check += 1
        event = ""
        if self.p.check_every > 0 and self.since_check >= self.p.check_every:
            self.since_check = 0
            alt = self._alternatives(r, pts, field, vs, cameras)
            if alt is not None:
                r, event = alt
        head_score = crust_score_at(grid, r.X[J["head"]], self.acq_params)
        scored = r
        bad = (r.explained < self.p.min_explained or r.outside > self.p.max_outside
               or head_score < self.p.min_head_score)
        self.bad = self.bad + 1 if bad else 0
        if self.bad >= self.p.loss_frames:
            self.counters["losses"] += 1
            why = (f"model explains {r.explained:.0%} of the voxels, {1000 * r.outside:.0f} mm outside the hull, "
                   f"head score {head_score:.2f}")
            return self._acquire(grid, pts, field, vs, cameras, f"lost: {why}", keep=r, all_pts=all_pts)
        self.since_acquire += 1
        poorly_covered = cameras is not None and r.coverage < self.p.min_coverage
        if (self.p.reacquire_every > 0 and self.since_acquire >= self.p.reacquire_every) or poorly_covered:
            # a whole-body fit from scratch, preferred to a drifting model when it explains more
            self.since_acquire = 0
            fresh = self._hypotheses(grid, pts, field, vs, cameras, keep=r)
            if fresh.cost < r.cost * (1 - self.p.switch_margin):
                self.counters["reacquisitions"] += 1
                r, event = fresh, "re-acquired: a fresh whole-body fit explains the data better"
                self.X_prev = r.X
        self.X_prev, self.X, self.H, self.girth = self.X, r.X, r.height, r.girth
        return self._result(TRACKING, grid, all_pts, r, event, head_score if r is scored else None)

    # ------------------------------------------------------------------------------------
    def _alternatives(self, r: FitResult, pts, field, vs, cameras):
        """The mirrored model (front and back exchanged) and the models with the arms or the legs
        swapped, each fitted briefly; the best is taken when clearly better."""
        best, name = r, ""
        for label, X in (("mirrored", r.X[MIRROR]), ("legs swapped", self._swap(r.X, LEGS)),
                         ("arms swapped", self._swap(r.X, ARMS))):
            alt = self.fitter.fit(X, r.height, pts, field, vs, cameras, iterations=3,
                                  height_sigma=self.p.height_sigma_track, girth0=r.girth,
                                  girth_sigma=self.p.girth_sigma_track)
            if alt.cost < best.cost * (1 - self.p.switch_margin):
                best, name = alt, label
        if name:
            self.counters["switches"] += 1
            self.X_prev = best.X  # no velocity across a switch
            return best, f"switched to the {name} model"
        return None

    @staticmethod
    def _swap(X: np.ndarray, idx: list[int]) -> np.ndarray:
        Y = X.copy()
        for i in idx:
            Y[i] = X[MIRROR[i]]
        return Y

    def _hypotheses(self, grid: Grid, pts, field, vs, cameras, keep: FitResult | None = None) -> FitResult:
        """Several standing hypotheses (headings, arm poses) hung from the neck that acquisition's
        crust template finds (and from the hull's top), each fitted; the one that explains the
        data best, its limbs searched and refined."""
        a = acquire(grid, self.acq_params)
        top = pts[:, 2].max() + 0.5 * vs
        floor = pts[:, 2].min() - 0.5 * vs
        highest = pts[np.argmax(pts[:, 2])]
        anchors = [(highest, highest - np.array([0.0, 0.0, 0.12]))]
        if a.accepted and "head" in a.parts:
            head = a.parts["head"].centroid
            anchors.insert(0, (head, a.joints.get("neck", head - [0, 0, 0.1])))
        H0 = float(np.clip((top - floor) if keep is None else self.H, 1.45, 2.05))
        cands: list[np.ndarray] = []
        for head, neck in anchors:
            body = pts[pts[:, 2] < neck[2] - 0.1]
            up = neck - (body.mean(axis=0) if len(body) > 10 else neck - [0, 0, 1])
            up = up / (np.linalg.norm(up) + 1e-9)
            if up[2] < 0.3:
                up = (head - neck) / (np.linalg.norm(head - neck) + 1e-9)
            for k in range(self.p.headings):
                ang = 2 * np.pi * k / self.p.headings
                fwd = np.array([np.cos(ang), np.sin(ang), 0.0])
                for arm in ((0.15, 0.0, 0.1), (0.7, 0.0, 0.4), (0.2, 0.6, 1.4)):
                    cands.append(template(neck, up, fwd, H0, *arm))
        if keep is not None:
            cands += [keep.X, keep.X[MIRROR]]
        g0 = (1.0, 1.0) if keep is None else self.girth
        hs = self.p.height_sigma_acquire if keep is None else self.p.height_sigma_track
        gs = None if keep is None else self.p.girth_sigma_track
        results = [self.fitter.fit(X, H0, pts, field, vs, None, iterations=self.p.acquire_iterations,
                                   height_sigma=hs, girth0=g0, girth_sigma=gs) for X in cands]
        if cameras is not None:  # the silhouettes (slower) decide among the hull's best few
            results = sorted(results, key=lambda r: r.cost)[:max(1, self.p.camera_hypotheses)]
            results = [self.fitter.fit(r.X, r.height, pts, field, vs, cameras, iterations=self.p.acquire_iterations,
                                       height_sigma=hs, girth0=g0, girth_sigma=gs) for r in results]
        best = min(results, key=lambda r: r.cost)
        X = best.X.copy()
        if self.p.limb_search:
            for limb, (_, m, e) in LIMBS.items():
                X[[J[m], J[e]]] = search_limb(limb, X, best.height, best.girth, pts, field, vs)
        refined = self.fitter.fit(X, best.height, pts, field, vs, cameras, iterations=self.p.refine_iterations,
                                  height_sigma=hs, girth0=best.girth, girth_sigma=gs)
        return refined if refined.cost < best.cost else best

    def _acquire(self, grid: Grid, pts, field, vs, cameras, event: str, keep: FitResult | None = None,
                 all_pts: np.ndarray | None = None) -> TrackResult:
        self.counters["acquisitions"] += 1
        best = self._hypotheses(grid, pts, field, vs, cameras, keep)
        if best.explained < self.p.min_explained_acquire:
            # no whole-body model explains this frame: skipped, never a confident wrong pose
            self.counters["acquisition_failures"] += 1
            self.X = None
            return TrackResult(LOST, event=f"{event}; no model explains the voxels (the best explains "
                                           f"{best.explained:.0%})")
        self.X, self.X_prev, self.H, self.girth = best.X, best.X, best.height, best.girth
        self.bad = 0
        self.since_check = self.since_acquire = 0
        res = self._result(INITIALIZING, grid, pts if all_pts is None else all_pts, best, f"{event}; model acquired")
        res.reacquired = True
        return res

    def _result(self, state: int, grid: Grid, pts: np.ndarray, r: FitResult, event: str,
                head_score: float | None = None) -> TrackResult:
        cfg, cen = configuration_from_joints(r.X, r.height)
        joints = {n: r.X[i].copy() for i, n in enumerate(JOINT_NAMES)}
        caps = capsule_coefficients(body_forward(r.X), r.height, r.girth)
        a, b = caps.ends(r.X)
        rad, names = caps.radius, caps.names
        s, _, _, surf = nearest_capsule(pts, a, b, rad)
        part = np.array([CAPSULE_PART[n] for n in names], np.uint8)
        labels = np.where(surf <= 1.5 * grid.voxel_size, part[s], UNLABELLED).astype(np.uint8)
        res = TrackResult(state, config=cfg, centroids=cen, joints=joints, labels=labels, event=event)
        counts = np.bincount(labels[labels != UNLABELLED], minlength=N_PARTS)
        res.measured = {i: int(counts[i]) for i in range(N_PARTS) if counts[i] >= 3}
        res.unexplained_fraction = float(1.0 - r.explained)
        res.head_score = crust_score_at(grid, joints["head"], self.acq_params) if head_score is None else head_score
        return res
