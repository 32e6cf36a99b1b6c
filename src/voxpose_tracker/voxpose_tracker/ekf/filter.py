"""Extended Kalman filter for model adjustment and tracking (paper section 4, eqs. 3-5); no ROS.

State x = [mu_0 (3), q_0..q_9 (40), l_0..l_9 (30), mu_0 velocity (3)] = 76: the non-redundant
model parameters plus the torso velocity used in tracking. Measurement z = centroid, quaternion and
half-lengths of each part found in the frame; a part not found contributes no rows. The centroid
rows are the kinematic chains (eq. 3), linearised about the current estimate with analytic
Jacobians (``BodyModel.centroid_jacobian``); quaternion and size rows are linear.

The update is iterated (Gauss-Newton, "iterated EKF") from the same prior, so that the first-frame
adjustment with F = I converges to a valid model. Quaternions are re-normalised after each update
and a measured quaternion is given the sign nearer the estimate (q and -q are the same rotation).
The covariance is kept symmetric and positive definite; a non-finite result is rejected.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import cho_factor, cho_solve, solve_triangular

from voxpose_common.params import live_param
from voxpose_tracker.contract import Configuration
from voxpose_tracker.ekf.body_model import N_PARTS, BodyModel

N_STATE = 3 + 4 * N_PARTS + 3 * N_PARTS + 3
MU0 = slice(0, 3)
VEL = slice(73, 76)


def q_slice(i: int) -> slice:
    return slice(3 + 4 * i, 7 + 4 * i)


def l_slice(i: int) -> slice:
    return slice(43 + 3 * i, 46 + 3 * i)


@dataclass
class NoiseParams:
    """Standard deviations of the process noise (per square root of a second) and of the
    measurement noise. A part's centroid from its labelled voxels errs by several cm in a 50 mm
    hull (it fills between the legs and between arms and body); its orientation is the better
    measurement."""

    q_position: float = live_param(0.02, "torso centroid's random walk beyond constant velocity, m / sqrt(s)")
    q_velocity: float = live_param(0.5, "torso centroid's acceleration, m / s / sqrt(s)")
    q_orientation: float = live_param(0.8, "random walk of every quaternion component, 1 / sqrt(s)")
    q_size: float = live_param(0.003, "random walk of the half-lengths, m / sqrt(s) (the body keeps its size)")
    r_centroid: float = live_param(0.045, "a part centroid measured from its voxels, m")
    r_quaternion: float = live_param(0.4, "a part orientation (quaternion component) measured from its voxels")
    r_size: float = live_param(0.1, "a part half-length measured from its voxels, m (weak: see the size priors)")
    torso_centroid_weight: float = live_param(1.0, "r_centroid multiplier for the torso's centroid")


def to_state(cfg: Configuration, velocity: np.ndarray | None = None) -> np.ndarray:
    x = np.zeros(N_STATE)
    x[MU0] = cfg.mu0
    x[3:43] = cfg.q.reshape(-1)
    x[43:73] = cfg.l.reshape(-1)
    if velocity is not None:
        x[VEL] = velocity
    return x


def to_config(x: np.ndarray) -> Configuration:
    return Configuration(x[MU0].copy(), x[3:43].reshape(N_PARTS, 4).copy(), x[43:73].reshape(N_PARTS, 3).copy())


@dataclass
class PartObservation:
    centroid: np.ndarray
    q: np.ndarray
    half_lengths: np.ndarray


class BodyEKF:
    """The filter: x, P and the predict / update steps of eq. 4."""

    def __init__(self, model: BodyModel, noise: NoiseParams | None = None) -> None:
        self.model = model
        self.noise = noise or NoiseParams()
        self.x: np.ndarray = np.zeros(N_STATE)
        self.P: np.ndarray = np.eye(N_STATE)
        self.last_nis = 0.0
        self.last_dof = 0
        # optional pseudo-measurements of part half-lengths: part -> (axis, mean, sigma)
        self.size_priors: list[tuple[int, int, float, float]] = []

    def reset(self, cfg: Configuration, P0: np.ndarray) -> None:
        self.x = to_state(cfg)
        self.P = P0.copy()

    @property
    def config(self) -> Configuration:
        return to_config(self.x)

    def process_noise(self, dt: float) -> np.ndarray:
        n = self.noise
        d = np.zeros(N_STATE)
        d[MU0] = n.q_position**2 * dt
        d[3:43] = n.q_orientation**2 * dt
        d[43:73] = n.q_size**2 * dt
        d[VEL] = n.q_velocity**2 * dt
        return np.diag(d)

    def predict(self, dt: float, tracking: bool = True) -> None:
        """x <- F x (eq. 5: mu_0 += velocity dt when tracking; F = I for the first-frame adjustment)."""
        dt = float(max(dt, 0.0))
        F = np.eye(N_STATE)
        if tracking:
            F[MU0, VEL] = dt * np.eye(3)
        self.x = F @ self.x
        self.P = F @ self.P @ F.T + self.process_noise(max(dt, 1e-3))
        self._condition()

    def measurement(self, x: np.ndarray, obs: dict[int, PartObservation],
                    limbs: dict[tuple[int, int], PartObservation] | None = None,
                    ties: list[tuple[int, int, float]] | None = None) -> tuple[np.ndarray, ...]:
        """(z, h(x), H, R diagonal): rows for the parts observed, for whole limbs observed as one
        part (multilevel model, paper section 6: the centroid of the limb is the length-weighted
        mean of its two parts' centroids, its orientation that of both), for orientation ties
        (q_a = q_b: a straight limb, or a limb merged into the torso), and for the size priors.
        Quaternion signs are aligned with x."""
        cfg = to_config(x)
        mu = self.model.centroids(cfg)
        Jc = self.model.centroid_jacobian(cfg)
        n = self.noise
        z: list[np.ndarray] = []
        h: list[np.ndarray] = []
        rows: list[np.ndarray] = []
        r: list[np.ndarray] = []
        for i in sorted(obs):
            o = obs[i]
            qx = x[q_slice(i)]
            qm = o.q if o.q @ qx >= 0 else -o.q
            z += [o.centroid, qm, o.half_lengths]
            h += [mu[i], qx, x[l_slice(i)]]
            Hc = np.zeros((3, N_STATE))
            Hc[:, :73] = Jc[i]
            Hq = np.zeros((4, N_STATE))
            Hq[:, q_slice(i)] = np.eye(4)
            Hl = np.zeros((3, N_STATE))
            Hl[:, l_slice(i)] = np.eye(3)
            rows += [Hc, Hq, Hl]
            rc = n.r_centroid * (n.torso_centroid_weight if i == 0 else 1.0)
            r += [np.full(3, rc**2), np.full(4, n.r_quaternion**2), np.full(3, n.r_size**2)]
        for (u, lo), o in (limbs or {}).items():
            wu, wl = x[l_slice(u).start + 2], x[l_slice(lo).start + 2]
            wu, wl = wu / (wu + wl), wl / (wu + wl)
            Hc = np.zeros((3, N_STATE))
            Hc[:, :73] = wu * Jc[u] + wl * Jc[lo]
            z.append(o.centroid)
            h.append(wu * mu[u] + wl * mu[lo])
            rows.append(Hc)
            r.append(np.full(3, n.r_centroid**2))
            for i in (u, lo):
                qx = x[q_slice(i)]
                z.append(o.q if o.q @ qx >= 0 else -o.q)
                h.append(qx)
                Hq = np.zeros((4, N_STATE))
                Hq[:, q_slice(i)] = np.eye(4)
                rows.append(Hq)
                r.append(np.full(4, n.r_quaternion**2))
        for a, b, sigma in ties or []:
            qa, qb = x[q_slice(a)], x[q_slice(b)]
            sgn = 1.0 if qa @ qb >= 0 else -1.0
            Ht = np.zeros((4, N_STATE))
            Ht[:, q_slice(a)] = np.eye(4)
            Ht[:, q_slice(b)] = -sgn * np.eye(4)
            z.append(np.zeros(4))
            h.append(qa - sgn * qb)
            rows.append(Ht)
            r.append(np.full(4, sigma**2))
        for i, k, mean, sigma in self.size_priors:
            row = np.zeros((1, N_STATE))
            row[0, l_slice(i).start + k] = 1.0
            z.append(np.array([mean]))
            h.append(np.array([x[l_slice(i).start + k]]))
            rows.append(row)
            r.append(np.array([sigma**2]))
        return np.concatenate(z), np.concatenate(h), np.vstack(rows), np.concatenate(r)

    def update(self, obs: dict[int, PartObservation], iterations: int = 1, tol: float = 1e-5,
               gate: float | None = None, limbs: dict[tuple[int, int], PartObservation] | None = None,
               ties: list[tuple[int, int, float]] | None = None) -> bool:
        """Iterated EKF update from the current prior. False (state unchanged) when rejected by
        the innovation gate (normalised innovation squared per degree of freedom) or non-finite."""
        if not obs and not limbs and not ties:
            return True
        x_prior, P_prior = self.x.copy(), self.P.copy()
        xi = x_prior.copy()
        for it in range(max(1, iterations)):
            z, h, H, rdiag = self.measurement(xi, obs, limbs, ties)
            innov = z - h - H @ (x_prior - xi)
            PHt = P_prior @ H.T
            S = H @ PHt
            S[np.diag_indices_from(S)] += rdiag
            try:
                cho = cho_factor(S, lower=True, check_finite=False)
            except np.linalg.LinAlgError:
                return False
            K = cho_solve(cho, PHt.T, check_finite=False).T  # P H^T S^-1
            if it == 0:
                # the innovation of the voxel measurements alone (not of the ties and priors)
                # (the leading block of the Cholesky factor is the factor of the leading block)
                m = max(10 * len(obs) + 11 * len(limbs or {}), 1)  # rows from the voxels come first
                w = solve_triangular(cho[0][:m, :m], (z - h)[:m], lower=True, check_finite=False)
                self.last_nis, self.last_dof = float(w @ w), m
                if gate is not None and self.last_nis / m > gate:
                    return False
            x_new = x_prior + K @ innov
            x_new = self._normalise(x_new)
            step = np.max(np.abs(x_new - xi))
            xi = x_new
            if step < tol:
                break
        P_new = P_prior - K @ PHt.T  # (I - K H) P
        if not (np.all(np.isfinite(xi)) and np.all(np.isfinite(P_new))):
            return False
        self.x, self.P = xi, P_new
        self._condition()
        return True

    @staticmethod
    def _normalise(x: np.ndarray) -> np.ndarray:
        q = x[3:43].reshape(N_PARTS, 4)
        norms = np.linalg.norm(q, axis=1, keepdims=True)
        x = x.copy()
        x[3:43] = (q / np.maximum(norms, 1e-9)).reshape(-1)
        x[43:73] = np.maximum(x[43:73], 0.01)  # a part never shrinks to nothing
        return x

    def _condition(self) -> None:
        """Symmetric and positive definite; fall back to the diagonal if not."""
        P = 0.5 * (self.P + self.P.T)
        try:
            np.linalg.cholesky(P)
        except np.linalg.LinAlgError:
            P = np.diag(np.maximum(np.abs(np.diag(P)), 1e-8))
        self.P = P
