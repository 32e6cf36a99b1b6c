"""The paper's tracker: acquisition in the first frame (section 3), EKF adjustment to a valid model
and tracking with Mahalanobis labelling (section 4), the multilevel model (section 6), loss
detection and re-acquisition; no ROS. States and results: voxpose_tracker.contract."""

from __future__ import annotations

import numpy as np

from voxpose_common.body import PART_ID, parts_of_kind
from voxpose_common.voxel_conversions import Grid
from voxpose_tracker.contract import (
    INITIALIZING,
    LEVEL_COARSE,
    LOST,
    TRACKING,
    Configuration,
    Frame,
    FrameStart,
    TrackResult,
    Views,
)
from voxpose_tracker.ekf.acquisition import Acquisition, AcquisitionParams, acquire
from voxpose_tracker.ekf.body_model import N_PARTS, TORSO, BodyModel, ModelParams, skew
from voxpose_tracker.ekf.filter import BodyEKF, NoiseParams, PartObservation, l_slice, q_slice
from voxpose_tracker.ekf.initialization import body_height, initial_covariance, initial_state, mirrored, size_priors
from voxpose_tracker.ekf.labelling import (
    UNLABELLED,
    contested_pairs,
    label_voxels,
    labels_from_distances,
    mahalanobis_distances,
    measure_parts,
    set_aside_contested,
)
from voxpose_tracker.ekf.multilevel import DISTAL_JOINTS, RegionLevels
from voxpose_tracker.ekf.params import EkfParams
from voxpose_tracker.head import crust_score_at
from voxpose_tracker.plausibility import PlausibilityParams

LEG_PAIRS = contested_pairs(tuple(PART_ID[p.name] for p in parts_of_kind("thigh", "calf")))  # a left leg part against a right one


class EkfTracker:
    """The paper's tracker: one person, one voxel grid per call (views are not used)."""

    def __init__(self, params: EkfParams | None = None, acq: AcquisitionParams | None = None,
                 model: ModelParams | None = None, noise: NoiseParams | None = None,
                 person: PlausibilityParams | None = None) -> None:
        self.p = params or EkfParams()
        self.acq_params = acq or AcquisitionParams()
        self.model = BodyModel(model)
        self.ekf = BodyEKF(self.model, noise)
        self.tracking = False
        self.bad_frames = 0
        self.regions = RegionLevels()  # the multilevel model (section 6)
        self.height: float | None = None  # body height from the first acquisition, m
        self._since_verify = 10**6
        self.counters = {"frames": 0, "clock_jumps": 0, "acquisitions": 0, "acquisition_failures": 0, "losses": 0,
                         "rejected_updates": 0, "mirrored_reacquisitions": 0,
                         "verifications": 0, "corrections": 0}
        self.start = FrameStart(self.counters, person)

    def reset(self) -> None:
        """Nobody in view: the next person is acquired from scratch."""
        self.height = None
        self.tracking = False
        self.bad_frames = 0
        self.start.last_stamp = None

    # ------------------------------------------------------------------------------------
    def process(self, grid: Grid, stamp: float, views: Views | None = None) -> TrackResult:
        """The frame's result (`views` are not used: the paper's tracker fits the voxels alone)."""
        frame = self.start.begin(grid, stamp, self.p.min_voxels, self.p.clock_jump, self.reset)
        if isinstance(frame, TrackResult):
            return frame
        return self.start.finish(self._process(grid, frame), self.reset)

    def _process(self, grid: Grid, frame: Frame) -> TrackResult:
        points, dt, jump = frame.points, frame.dt, frame.reset_event
        previous = None
        if self.tracking and dt is not None and dt <= self.p.max_dt:
            res = self._track(grid, points, dt)
            if res.state == TRACKING:
                a = self._needs_correction(grid, res)
                return self._corrected(grid, points, res, a) if a is not None else res
            if res.state == LOST:
                self.counters["losses"] += 1
            event = res.event
            previous = res.config
        else:
            event = (jump or "first frame") if not self.tracking else f"gap of {dt:.2f} s"
        res = self._initialize(grid, points, previous)
        res.event = f"{event}; {res.event}" if event else res.event
        return res

    # ------------------------------------------------------------------------------------
    def _initialize(self, grid: Grid, points: np.ndarray, previous: Configuration | None = None,
                    a: Acquisition | None = None) -> TrackResult:
        """Acquisition (section 3) and the first-frame adjustment. After a loss, `previous` (the
        model as predicted for this frame) fills in what acquisition does not find and keeps left
        and right where they were (paper section 5: combine the prediction with the procedure)."""
        self.counters["acquisitions"] += 1
        if a is None:
            a = acquire(grid, self.acq_params)
        if not a.accepted or "head" not in a.parts:
            self.counters["acquisition_failures"] += 1
            self.tracking = False
            return TrackResult(LOST, head_score=a.head_score, event=f"head not accepted (score {a.head_score:.2f})")
        if previous is not None and "torso" in a.parts:
            x_prev = self.model.rotations(previous)[TORSO][:, 0]
            if a.parts["torso"].R[:, 0] @ x_prev < 0:  # continuity: keep the side the model had
                a = mirrored(a)
                self.counters["mirrored_reacquisitions"] += 1
        cfg, P0, obs = self._initial_state(a, points, grid.voxel_size, previous)
        self.ekf.reset(cfg, P0)
        self.regions.set_found(obs)  # the levels acquisition found
        _, _, ties = self._by_level(points, np.full(len(points), UNLABELLED, np.uint8), {})
        self.ekf.update(obs, iterations=20, ties=ties)  # first frame: F = I, iterate until stable
        for _ in range(self.p.adjust_iterations):
            _, meas = self._label(points)
            obs, limbs, ties = self._by_level(points, meas, self._observe(points, meas))
            self.ekf.P += self.ekf.process_noise(0.05)
            self.ekf.update(obs, iterations=5, limbs=limbs, ties=ties)
        self.tracking = True
        self.bad_frames = 0
        res = self._result(INITIALIZING, points)
        res.head_score = a.head_score
        res.reacquired = True
        res.event = f"model acquired ({len(a.parts)} parts measured)"
        return res

    def _initial_state(self, a: Acquisition, points: np.ndarray, voxel_size: float,
                       previous: Configuration | None = None):
        """State, covariance and observations from the acquisition (voxpose_tracker.initialization);
        the body height is measured at the first acquisition and kept."""
        if previous is None or self.height is None:
            self.height = body_height(points, voxel_size)
        cfg, obs, measured = initial_state(a, self.height, previous)
        self.ekf.size_priors = size_priors(self.height, self.p)
        return cfg, initial_covariance(self.ekf.x.size, measured), obs

    def _label(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mahalanobis labels of the voxels to the current model, and the labels to measure from
        (contested voxels between the legs set aside)."""
        d = mahalanobis_distances(points, self.model, self.ekf.config, self.p.min_sigma)
        labels, _ = labels_from_distances(d, self.p.label_gate)
        return labels, set_aside_contested(labels, d, LEG_PAIRS, self.p.contested_ratio, self.p.contested_share)

    def _observe(self, points: np.ndarray, labels: np.ndarray) -> dict[int, PartObservation]:
        return measure_parts(points, labels, self.model, self.ekf.config, self.p.min_part_voxels,
                             torso_roll=self.p.torso_roll, torso_round_ratio=self.p.torso_round_ratio)

    def _needs_correction(self, grid: Grid, res: TrackResult) -> Acquisition | None:
        """A large (not rejected) innovation: run acquisition and compare its torso's lateral axis
        with the model's. A fast turn that Mahalanobis labelling cannot follow shows here; the
        frame is then re-initialised from acquisition and the prediction together. Returns that
        acquisition when the model has turned away from it, else None."""
        self._since_verify += 1
        if self.p.verify_nis <= 0 or self.ekf.last_nis / max(self.ekf.last_dof, 1) <= self.p.verify_nis:
            return None
        if self._since_verify < self.p.verify_cooldown:
            return None
        self._since_verify = 0
        self.counters["verifications"] += 1
        a = acquire(grid, self.acq_params)
        if not a.accepted or "torso" not in a.parts or res.config is None:
            return None
        y_acq = a.parts["torso"].R[:, 1]
        y_model = self.model.rotations(res.config)[TORSO][:, 1]
        angle = np.degrees(np.arccos(np.clip(abs(y_acq @ y_model), 0.0, 1.0)))
        if angle <= self.p.verify_angle_deg:
            return None
        res.event = f"model turned {angle:.0f} degrees away from the voxels"
        return a

    def _fit(self, points: np.ndarray, cfg: Configuration) -> float:
        """How well a configuration explains the voxels: mean Mahalanobis distance to the nearest
        part, capped at the gate (lower is better)."""
        _, d = label_voxels(points, self.model, cfg, 1e9, self.p.min_sigma)
        return float(np.mean(np.minimum(d, self.p.label_gate)))

    def _corrected(self, grid: Grid, points: np.ndarray, tracked: TrackResult, a: Acquisition) -> TrackResult:
        """Re-initialise from acquisition and the prediction; keep it only if it explains the
        voxels better than the tracked model (acquisition's lateral axis can be wrong too, e.g.
        in a stride, where the body is widest front to back)."""
        assert tracked.config is not None  # a TRACKING result has its configuration
        saved = (self.ekf.x.copy(), self.ekf.P.copy(), list(self.ekf.size_priors), self.regions.snapshot())
        before = self._fit(points, tracked.config)
        event = tracked.event
        new = self._initialize(grid, points, tracked.config, a)
        if new.state == INITIALIZING and new.config is not None and self._fit(points, new.config) < before:
            self.counters["corrections"] += 1
            new.event = f"{event}; re-initialised"
            return new
        self.ekf.x, self.ekf.P, self.ekf.size_priors, levels = saved
        self.regions.restore(levels)
        self.tracking = True
        tracked.event = f"{event}; kept (re-initialisation fitted worse)"
        return tracked

    # ------------------------------------------------------------------------------------
    def _track(self, grid: Grid, points: np.ndarray, dt: float) -> TrackResult:
        self.ekf.predict(dt, tracking=True)
        labels, meas = self._label(points)
        obs = self._observe(points, meas)
        if self.p.multilevel:
            self.regions.update(points, labels, self.model.joints(self.ekf.config), self.p)
        obs, limbs, ties = self._by_level(points, meas, obs)
        ok = self.ekf.update(obs, iterations=1, gate=self.p.innovation_gate, limbs=limbs, ties=ties)
        if not ok:
            self.counters["rejected_updates"] += 1
        res = self._result(TRACKING, points, labels)  # the voxels as labelled by the prediction
        res.head_score = crust_score_at(grid, res.joints["head"], self.acq_params)
        bad = []
        if res.unexplained_fraction > self.p.max_unexplained:
            bad.append(f"unexplained voxels {res.unexplained_fraction:.0%}")
        if res.head_score < self.p.min_head_score:
            bad.append(f"head score {res.head_score:.2f}")
        if not ok:
            bad.append(f"innovation {self.ekf.last_nis / max(self.ekf.last_dof, 1):.1f} per dof")
        self.bad_frames = self.bad_frames + 1 if bad else 0
        if self.bad_frames >= self.p.loss_frames:
            self.tracking = False
            res.state = LOST
            res.event = "lost: " + ", ".join(bad)
        return res

    def _by_level(self, points: np.ndarray, labels: np.ndarray, obs: dict[int, PartObservation]):
        return self.regions.measurement(points, labels, obs, self.model, self.ekf.config, self.p)

    def _result(self, state: int, points: np.ndarray, labels: np.ndarray | None = None) -> TrackResult:
        cfg = self.ekf.config
        if labels is None:
            labels, _ = label_voxels(points, self.model, cfg, self.p.label_gate, self.p.min_sigma)
        counts = np.bincount(labels[labels != UNLABELLED], minlength=N_PARTS)
        res = TrackResult(state, config=cfg, centroids=self.model.centroids(cfg), joints=self.model.joints(cfg),
                          labels=labels)
        res.measured = {i: int(counts[i]) for i in range(N_PARTS) if counts[i] >= self.p.min_part_voxels}
        res.unexplained_fraction = float(np.mean(labels == UNLABELLED))
        res.covariance = self._part_covariances(cfg)
        res.levels = self.regions.reported(self.p)
        if self.p.multilevel:
            for region, lev in self.regions.levels.items():
                if lev == LEVEL_COARSE:  # merged into the torso: its distal joints are not estimated
                    for name in DISTAL_JOINTS[region]:
                        res.joints.pop(name, None)
        return res

    def _part_covariances(self, cfg: Configuration) -> dict[int, np.ndarray]:
        """Per part: centroid (world), small rotations about the local axes, half-lengths (the
        diagonals of J P J^T, from one product for all centroids)."""
        P = self.ekf.P
        J = self.model.centroid_jacobian(cfg).reshape(3 * N_PARTS, -1)
        pc = np.einsum("ij,ij->i", J @ P[:73, :73], J).reshape(N_PARTS, 3)
        out = {}
        for i in range(N_PARTS):
            w, u = cfg.q[i][0], cfg.q[i][1:]
            G = 2.0 * np.hstack([-u[:, None], w * np.eye(3) - skew(u)])
            pq = np.einsum("ij,jk,ik->i", G, P[q_slice(i), q_slice(i)], G)
            out[i] = np.concatenate([pc[i], pq, np.diag(P[l_slice(i), l_slice(i)])])
        return out

