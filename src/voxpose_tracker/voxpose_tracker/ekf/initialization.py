"""The tracker's initial state from an acquisition (paper section 3 -> section 4): part poses
and sizes, anthropometric priors for what acquisition did not find, the left/right mirror of an
acquisition, and the initial covariance; no ROS.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from voxpose_common.body import FULL_MODEL_PARTS, PARTS, mirror_name
from voxpose_common.rotations import matrix_to_quaternion
from voxpose_tracker.contract import Configuration
from voxpose_tracker.ekf.acquisition import Acquisition
from voxpose_tracker.ekf.body_model import N_PARTS, TORSO
from voxpose_tracker.ekf.filter import PartObservation, l_slice, q_slice
from voxpose_tracker.ekf.params import EkfParams


def mirrored(a: Acquisition) -> Acquisition:
    """The same acquisition with left and right exchanged and every part frame turned by 180
    degrees about its z axis (the front/back flip voxels alone cannot rule out)."""
    flip = np.diag([-1.0, -1.0, 1.0])
    out = Acquisition(a.head_score, accepted=a.accepted, labels=None)
    for name, m in a.parts.items():
        new = mirror_name(name)
        out.parts[new] = dataclasses.replace(m, name=new, R=m.R @ flip)
    out.joints = {mirror_name(n): v for n, v in a.joints.items()}
    if a.labels is not None:
        swap = np.arange(256, dtype=np.uint8)
        for i, name in enumerate(FULL_MODEL_PARTS):
            swap[i] = FULL_MODEL_PARTS.index(mirror_name(name))
        out.labels = swap[a.labels]
    return out


def body_height(points: np.ndarray, voxel_size: float) -> float:
    """Body height from the voxels of the first acquisition, m (a person squatting later is not
    shorter: the tracker keeps it)."""
    return max(float(points[:, 2].max()) + 0.25 * voxel_size, 1.0)


def initial_state(a: Acquisition, height: float, previous: Configuration | None = None
                  ) -> tuple[Configuration, dict[int, PartObservation], np.ndarray]:
    """(configuration, observations of the parts acquisition measured, which parts it measured).
    Parts it did not find start from the previous model's orientation when there is one, else
    from a standing prior (limbs along the torso axis); sizes anthropometric from `height`."""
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
        if m is not None:
            q[i], half[i] = matrix_to_quaternion(m.R), m.half_lengths
            obs[i] = PartObservation(m.centroid, q[i].copy(), m.half_lengths.copy())
            measured[i] = True
        elif previous is not None:
            q[i], half[i] = previous.q[i] / np.linalg.norm(previous.q[i]), previous.l[i]
        else:
            q[i], half[i] = matrix_to_quaternion(R0), np.array(PARTS[i].prior_half) * height
    neck = a.joints.get("neck", head.centroid - R0[:, 2] * 0.1)
    mu0 = torso.centroid if torso is not None else neck - R0[:, 2] * half[TORSO, 2]
    return Configuration(mu0, q, half), obs, measured


def size_priors(height: float, p: EkfParams) -> list[tuple[int, int, float, float]]:
    """(part, axis, half-length, sigma) priors: the long axis of every part and the torso's width,
    from body height. A 50 mm hull measures lengths poorly (sqrt(3) sigma of a few voxels), and
    sizes left to the voxels drift in tracking as neighbouring parts trade voxels."""
    out = []
    if p.size_prior_sigma > 0:
        for i, spec in enumerate(PARTS):
            for k in p.size_prior_axes.get(spec.kind, (2,)):
                out.append((i, k, spec.prior_half[k] * height, p.size_prior_sigma))
    return out


def initial_covariance(n_state: int, measured: np.ndarray) -> np.ndarray:
    """Diagonal initial covariance: tighter for the parts acquisition measured."""
    P0 = np.zeros(n_state)
    P0[0:3] = 0.05**2
    for i in range(N_PARTS):
        P0[q_slice(i)] = 0.2**2 if measured[i] else 0.6**2
        P0[l_slice(i)] = 0.03**2 if measured[i] else 0.05**2
    P0[73:76] = 0.2**2
    return np.diag(P0)
