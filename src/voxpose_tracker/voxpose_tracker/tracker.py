"""The tracker: acquisition in the first frame (section 3), EKF adjustment to a valid model and
tracking with Mahalanobis labelling (section 4), loss detection and re-acquisition; no ROS.

States follow voxpose_msgs/BodyPose: NO_PERSON (too few voxels), INITIALIZING (this frame's
model came from acquisition + first-frame adjustment), TRACKING, LOST (frame skipped: the head
was not accepted, or the model stopped explaining the voxels and re-acquisition failed).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from voxpose_common.body import FULL_MODEL_PARTS
from voxpose_common.voxel_conversions import Grid
from voxpose_tracker.acquisition import Acquisition, AcquisitionParams, acquire, crust_score_at
from voxpose_tracker.body_model import N_PARTS, TORSO, BodyModel, Configuration, ModelParams, R_to_quat
from voxpose_tracker.ekf import BodyEKF, NoiseParams, PartObservation, l_slice, q_slice
from voxpose_tracker.labelling import UNLABELLED, label_voxels, measure_parts

NO_PERSON, INITIALIZING, TRACKING, LOST = 0, 1, 2, 3
STATE_NAMES = {NO_PERSON: "no person", INITIALIZING: "initializing", TRACKING: "tracking", LOST: "lost"}

# Prior half-lengths (x, y, z) as fractions of body height, for parts acquisition did not find
# (anthropometry notes; lower arm includes the hand, calf the foot).
PRIOR_HALF = {
    "torso": (0.06, 0.10, 0.17), "head": (0.05, 0.05, 0.065),
    "upper_arm": (0.035, 0.035, 0.093), "lower_arm": (0.03, 0.03, 0.113),
    "thigh": (0.045, 0.045, 0.1225), "calf": (0.035, 0.035, 0.142),
}


@dataclass
class TrackerParams:
    min_voxels: int = 20  # fewer: no person in view
    label_gate: float = 3.5  # Mahalanobis distance beyond which a voxel is unexplained
    min_sigma: float = 0.04  # m, floor on part sigmas in the labelling (0.8 of a 50 mm voxel)
    min_part_voxels: int = 3  # fewer labelled voxels: the part is not measured this frame
    adjust_iterations: int = 8  # first frame: relabel-and-update rounds after the acquisition update
    label_iterations: int = 1  # tracking: > 1 relabels with the updated model and updates again
    max_unexplained: float = 0.25  # loss: more unexplained voxels than this ...
    min_head_score: float = 0.05  # ... or the crust score at the tracked head below this ...
    loss_frames: int = 2  # ... for this many frames in a row
    innovation_gate: float = 25.0  # NIS per degree of freedom above which an update is rejected
    max_dt: float = 0.5  # s; a longer gap re-acquires
    log_det: bool = False  # labelling: plain Mahalanobis distance (paper) or + log det (likelihood)
    size_prior_sigma: float = 0.01  # m; > 0: part lengths and torso width held near anthropometry
    size_prior_axes: dict = field(default_factory=lambda: {"torso": (1, 2)})  # default: (2,) = the length


@dataclass
class TrackResult:
    state: int
    config: Configuration | None = None
    centroids: np.ndarray | None = None  # (10, 3) part centroids of the model (eq. 3)
    joints: dict[str, np.ndarray] = field(default_factory=dict)
    measured: dict[int, int] = field(default_factory=dict)  # part id -> voxels labelled
    labels: np.ndarray | None = None  # per occupied voxel (flat order): part id or UNLABELLED
    head_score: float = 0.0
    unexplained_fraction: float = 0.0
    covariance: dict[int, np.ndarray] = field(default_factory=dict)  # part id -> 9 diagonal terms
    reacquired: bool = False
    event: str = ""


class Tracker:
    """One person, one voxel grid per call."""

    def __init__(self, params: TrackerParams | None = None, acq: AcquisitionParams | None = None,
                 model: ModelParams | None = None, noise: NoiseParams | None = None) -> None:
        self.p = params or TrackerParams()
        self.acq_params = acq or AcquisitionParams()
        self.model = BodyModel(model)
        self.ekf = BodyEKF(self.model, noise)
        self.tracking = False
        self.last_stamp: float | None = None
        self.bad_frames = 0
        self.counters = {"frames": 0, "acquisitions": 0, "acquisition_failures": 0, "losses": 0,
                         "rejected_updates": 0}

    def reset(self) -> None:
        self.tracking = False
        self.bad_frames = 0
        self.last_stamp = None

    # ------------------------------------------------------------------------------------
    def process(self, grid: Grid, stamp: float) -> TrackResult:
        self.counters["frames"] += 1
        idx = grid.occupied_indices()
        if len(idx) < self.p.min_voxels:
            self.reset()
            return TrackResult(NO_PERSON, event="no person in view")
        points = grid.centres(idx)
        dt = None if self.last_stamp is None else stamp - self.last_stamp
        if dt is not None and dt <= 0:
            return TrackResult(LOST, event=f"stamp not after the previous one (dt {dt:.3f} s): frame skipped")
        self.last_stamp = stamp
        if self.tracking and dt is not None and dt <= self.p.max_dt:
            res = self._track(grid, points, dt)
            if res.state == TRACKING:
                return res
            self.counters["losses"] += 1
            event = res.event
        else:
            event = "first frame" if not self.tracking else f"gap of {dt:.2f} s"
        res = self._initialize(grid, points)
        res.event = f"{event}; {res.event}" if event else res.event
        return res

    # ------------------------------------------------------------------------------------
    def _initialize(self, grid: Grid, points: np.ndarray) -> TrackResult:
        self.counters["acquisitions"] += 1
        a = acquire(grid, self.acq_params)
        if not a.accepted or "head" not in a.parts:
            self.counters["acquisition_failures"] += 1
            self.tracking = False
            return TrackResult(LOST, head_score=a.head_score, event=f"head not accepted (score {a.head_score:.2f})")
        cfg, P0, obs = self._initial_state(a, points, grid.voxel_size)
        self.ekf.reset(cfg, P0)
        self.ekf.update(obs, iterations=20)  # first frame: F = I, iterate until stable
        for _ in range(self.p.adjust_iterations):
            labels, _ = label_voxels(points, self.model, self.ekf.config, self.p.label_gate, self.p.min_sigma,
                                     self.p.log_det)
            obs = self._observe(points, labels)
            self.ekf.P += self.ekf.process_noise(0.05)
            self.ekf.update(obs, iterations=5)
        self.tracking = True
        self.bad_frames = 0
        res = self._result(INITIALIZING, points)
        res.head_score = a.head_score
        res.reacquired = True
        res.event = f"model acquired ({len(a.parts)} parts measured)"
        return res

    def _initial_state(self, a: Acquisition, points: np.ndarray, voxel_size: float):
        """State and covariance from the acquisition; parts it did not find start from a standing
        prior (limbs along the torso axis, anthropometric sizes) with a wide covariance."""
        height = max(float(points[:, 2].max()) + 0.25 * voxel_size, 1.0)
        head = a.parts["head"]
        torso = a.parts.get("torso")
        if torso is not None:
            R0 = torso.R
        else:
            z = head.centroid - a.joints.get("neck", head.centroid - [0, 0, 0.1])
            z = z / (np.linalg.norm(z) + 1e-9)
            x = np.cross([0.0, 1.0, 0.0], z)
            x /= np.linalg.norm(x)
            R0 = np.stack([x, np.cross(z, x), z], axis=1)
        q = np.zeros((N_PARTS, 4))
        half = np.zeros((N_PARTS, 3))
        obs: dict[int, PartObservation] = {}
        measured = np.zeros(N_PARTS, bool)
        for i, name in enumerate(FULL_MODEL_PARTS):
            m = a.parts.get(name)
            kind = name.rsplit("_", 1)[0] if name not in ("torso", "head") else name
            if m is not None:
                q[i], half[i] = R_to_quat(m.R), m.half_lengths
                obs[i] = PartObservation(m.centroid, q[i].copy(), m.half_lengths.copy())
                measured[i] = True
            else:
                q[i], half[i] = R_to_quat(R0), np.array(PRIOR_HALF[kind]) * height
        neck = a.joints.get("neck", head.centroid - R0[:, 2] * 0.1)
        mu0 = torso.centroid if torso is not None else neck - R0[:, 2] * half[TORSO, 2]
        cfg = Configuration(mu0, q, half)
        # size priors: the long axis of every part and the torso's width, from body height. A
        # 50 mm hull measures lengths poorly (sqrt(3) sigma of a few voxels), and sizes left to the
        # voxels drift in tracking as neighbouring parts trade voxels
        self.ekf.size_priors = []
        if self.p.size_prior_sigma > 0:
            for i, name in enumerate(FULL_MODEL_PARTS):
                kind = name if name in ("torso", "head") else name.rsplit("_", 1)[0]
                axes = self.p.size_prior_axes.get(kind, (2,))
                for k in axes:
                    self.ekf.size_priors.append((i, k, PRIOR_HALF[kind][k] * height, self.p.size_prior_sigma))
        P0 = np.zeros(self.ekf.x.size)
        P0[0:3] = 0.05**2
        for i in range(N_PARTS):
            P0[q_slice(i)] = 0.2**2 if measured[i] else 0.6**2
            P0[l_slice(i)] = 0.03**2 if measured[i] else 0.05**2
        P0[73:76] = 0.2**2
        return cfg, np.diag(P0), obs

    def _observe(self, points: np.ndarray, labels: np.ndarray) -> dict[int, PartObservation]:
        return measure_parts(points, labels, self.model, self.ekf.config, self.p.min_part_voxels)

    # ------------------------------------------------------------------------------------
    def _track(self, grid: Grid, points: np.ndarray, dt: float) -> TrackResult:
        self.ekf.predict(dt, tracking=True)
        x_prior, P_prior = self.ekf.x.copy(), self.ekf.P.copy()
        ok = True
        for _ in range(max(1, self.p.label_iterations)):
            labels, _ = label_voxels(points, self.model, self.ekf.config, self.p.label_gate, self.p.min_sigma,
                                     self.p.log_det)
            obs = self._observe(points, labels)
            self.ekf.x, self.ekf.P = x_prior.copy(), P_prior.copy()
            ok = self.ekf.update(obs, iterations=2, gate=self.p.innovation_gate)
            if not ok:
                self.counters["rejected_updates"] += 1
                break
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

    def _result(self, state: int, points: np.ndarray, labels: np.ndarray | None = None) -> TrackResult:
        cfg = self.ekf.config
        if labels is None:
            labels, _ = label_voxels(points, self.model, cfg, self.p.label_gate, self.p.min_sigma, self.p.log_det)
        counts = np.bincount(labels[labels != UNLABELLED], minlength=N_PARTS)
        res = TrackResult(state, config=cfg, centroids=self.model.centroids(cfg), joints=self.model.joints(cfg),
                          labels=labels)
        res.measured = {i: int(counts[i]) for i in range(N_PARTS) if counts[i] >= self.p.min_part_voxels}
        res.unexplained_fraction = float(np.mean(labels == UNLABELLED))
        res.covariance = self._part_covariances(cfg)
        return res

    def _part_covariances(self, cfg: Configuration) -> dict[int, np.ndarray]:
        """Per part: centroid (world), small rotations about the local axes, half-lengths."""
        P = self.ekf.P
        Jc = self.model.centroid_jacobian(cfg)
        out = {}
        for i in range(N_PARTS):
            Pc = Jc[i] @ P[:73, :73] @ Jc[i].T
            w, u = cfg.q[i][0], cfg.q[i][1:]
            G = 2.0 * np.hstack([-u[:, None], w * np.eye(3) - np.array([[0, -u[2], u[1]], [u[2], 0, -u[0]],
                                                                           [-u[1], u[0], 0]])])
            Pq = G @ P[q_slice(i), q_slice(i)] @ G.T
            out[i] = np.concatenate([np.diag(Pc), np.diag(Pq), np.diag(P[l_slice(i), l_slice(i)])])
        return out

