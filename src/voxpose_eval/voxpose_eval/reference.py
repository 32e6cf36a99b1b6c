"""`voxpose eval --pred OUT --reference FILE.trc`: the poses of a real recording against a
reference of its 12 limb joints (a TRC file: Pose2Sim, OpenSim), per joint, strict and
swap-tolerant (contract section 5), with a figure of each joint's error over time.

Frame i of the input is TRC data row i (+ `offset`): a pose's row is its stamp's time since the
input's first frame times the TRC's rate, rounded. The first frame's stamp is the input bag's
first image stamp (`bag`), else the earliest header stamp in the prediction bag; the rows scored
are those the input spans (the input bag's messages, else the prediction bag's stamps). A row with
no pose, or a pose that is LOST or has no joints, is a lost frame (left out of MPJPE, a miss for
PCP).
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from voxpose_common.bag_io import open_reader, read_topics
from voxpose_common.body import JOINT_ID, JOINT_NAMES
from voxpose_common.stamps import cdr_header_stamp_ns
from voxpose_eval.metrics import PCP_PARTS, best_swap, frame_errors, joint_array, pcp_frame
from voxpose_eval.targets import judge, overall
from voxpose_eval.trc import TRC_JOINTS, read_trc

STATE_LOST = 3
LIMB_PARTS = [p for p in PCP_PARTS if p not in ("torso", "head")]  # the parts between two limb joints
LIMB_JOINTS = list(TRC_JOINTS)


def input_span(bag: Path) -> tuple[int, int] | None:
    """(the first image's header stamp, the bag's length) of an input bag, ns (the length from its
    index: every message is not read)."""
    with open_reader(bag) as r:
        conns = [c for c in r.connections if c.topic.endswith(("/image_raw", "/compressed"))]
        for _, _, raw in r.messages(connections=conns):
            t = cdr_header_stamp_ns(raw)
            if t is not None:
                return t, int(r.end_time - r.start_time)
    return None


def stamp_span(bag: Path) -> tuple[int, int] | None:
    """(the earliest header stamp, the latest minus the earliest) of every message in a bag, ns."""
    stamps = [t for _, _, raw in _messages(bag) if (t := cdr_header_stamp_ns(raw)) is not None]
    return (min(stamps), max(stamps) - min(stamps)) if stamps else None


def _messages(bag: Path):
    with open_reader(bag) as r:
        yield from r.messages()


def reference_joints(trc, offset: int) -> np.ndarray:
    """(rows, 14, 3): the TRC's limb joints in the contract's order, NaN for head and neck."""
    out = np.full((len(trc.positions), len(JOINT_NAMES), 3), np.nan)
    for joint, marker in TRC_JOINTS.items():
        if marker in trc.markers:
            out[:, JOINT_ID[joint]] = trc.marker(marker)
    return out[offset:] if offset > 0 else out


def pose_rows(pred: Path, t0: int, rate: float) -> dict[int, np.ndarray]:
    """Row -> (14, 3) joints (NaN where not estimated) of every pose that is not lost."""
    poses = read_topics(pred, lambda t: t == "/voxpose/body_pose").get("/voxpose/body_pose", {})
    rows: dict[int, np.ndarray] = {}
    for stamp, p in poses.items():
        if p.tracking_state == STATE_LOST or not len(p.joint_names):
            continue
        rows[int(round((stamp - t0) * 1e-9 * rate))] = joint_array(p)
    return rows


def score(rows: dict[int, np.ndarray], truth: np.ndarray) -> dict:
    """Per-frame, per-joint errors (mm) over the 12 limb joints, strict and swap-tolerant, their
    means, and PCP of the 8 limb parts (%, strict and swap-tolerant)."""
    idx = [JOINT_ID[j] for j in LIMB_JOINTS]
    n = len(truth)
    strict = np.full((n, len(idx)), np.nan)
    tolerant = np.full((n, len(idx)), np.nan)
    pcp, pcp_tol = [], []
    for i in range(n):
        pred = rows.get(i)
        if pred is None:
            pcp.append([False] * len(LIMB_PARTS))
            pcp_tol.append([False] * len(LIMB_PARTS))
            continue
        sw = best_swap(pred, truth[i])
        strict[i] = frame_errors(pred, truth[i])[idx] * 1000.0
        tolerant[i] = frame_errors(sw, truth[i])[idx] * 1000.0
        pcp.append([pcp_frame(pred, truth[i])[p] for p in LIMB_PARTS])
        pcp_tol.append([pcp_frame(sw, truth[i])[p] for p in LIMB_PARTS])
    posed = np.array([i in rows for i in range(n)], bool)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a frame (or joint) without any estimate: NaN
        return _summary(strict, tolerant, posed, pcp, pcp_tol)


def _mean(a: np.ndarray) -> float:
    """The mean of the finite values (NaN when there are none)."""
    a = a[np.isfinite(a)]
    return float(a.mean()) if a.size else float("nan")


def _summary(strict: np.ndarray, tolerant: np.ndarray, posed: np.ndarray, pcp: list, pcp_tol: list) -> dict:
    n = len(strict)
    mean = _mean
    return {
        "frames": n, "posed_frames": int(posed.sum()), "lost_frames": int(n - posed.sum()),
        "joints": LIMB_JOINTS, "markers": [TRC_JOINTS[j] for j in LIMB_JOINTS],
        "mpjpe_mm": mean(np.nanmean(strict[posed], axis=1)) if posed.any() else float("nan"),
        "mpjpe_swap_tolerant_mm": mean(np.nanmean(tolerant[posed], axis=1)) if posed.any() else float("nan"),
        "median_swap_tolerant_mm": float(np.nanmedian(tolerant[posed])) if posed.any() else float("nan"),
        "per_joint_mm": {j: mean(strict[:, k]) for k, j in enumerate(LIMB_JOINTS)},
        "per_joint_swap_tolerant_mm": {j: mean(tolerant[:, k]) for k, j in enumerate(LIMB_JOINTS)},
        "pcp_limbs_percent": 100.0 * float(np.mean(pcp)) if n else float("nan"),
        "pcp_limbs_swap_tolerant_percent": 100.0 * float(np.mean(pcp_tol)) if n else float("nan"),
        "errors_mm": strict.tolist(), "errors_swap_tolerant_mm": tolerant.tolist(),
    }


def evaluate_reference(pred: Path, trc_path: Path, axes: str = "xyz", bag: Path | None = None,
                       offset: int = 0) -> dict:
    """The poses in `pred` against the TRC's limb joints (see the module for how frames match)."""
    trc = read_trc(trc_path, axes)
    span = input_span(bag) if bag is not None else stamp_span(pred)
    if span is None:
        raise ValueError(f"{bag or pred} holds no stamped message: no frame to match the reference's rows to")
    t0, length = span
    truth = reference_joints(trc, offset)[:int(round(length * 1e-9 * trc.rate)) + 1]
    rows = {i: j for i, j in pose_rows(pred, t0, trc.rate).items() if 0 <= i < len(truth)}
    result = score(rows, truth)
    poses = read_topics(pred, lambda t: t == "/voxpose/body_pose").get("/voxpose/body_pose", {})
    result.update({"reference": str(trc_path), "axes": axes, "rate_hz": trc.rate, "offset_rows": offset,
                   "pose_messages": len(poses)})
    return result


def format_reference(r: dict) -> str:
    """The scores as `voxpose eval` prints them."""
    rows = [("reference", f"{r['reference']} ({r['frames']} rows at {r['rate_hz']:g} Hz, axes {r['axes']})"),
            ("frames", f"{r['frames']}"), ("pose messages", f"{r['pose_messages']}"),
            ("lost / missing frames", f"{r['lost_frames']}" + judge(r, "lost_percent")),
            ("MPJPE strict, 12 limb joints (mm)", f"{r['mpjpe_mm']:.1f}" + judge(r, "mpjpe_mm")),
            ("MPJPE swap-tolerant (mm)", f"{r['mpjpe_swap_tolerant_mm']:.1f} (median "
                                         f"{r['median_swap_tolerant_mm']:.1f})" + judge(r, "mpjpe_swap_tolerant_mm")),
            ("PCP limbs (%), strict / swap-tolerant", f"{r['pcp_limbs_percent']:.1f} / "
                                                      f"{r['pcp_limbs_swap_tolerant_percent']:.1f}"
                                                      + judge(r, "pcp_limbs_swap_tolerant_percent"))]
    rows.append(("per joint (mm)", "strict / swap-tolerant"))
    for joint, marker in zip(r["joints"], r["markers"], strict=True):
        rows.append((f"  {joint} ({marker})", f"{r['per_joint_mm'][joint]:.1f} / "
                                              f"{r['per_joint_swap_tolerant_mm'][joint]:.1f}"))
    rows.append(("verdict", overall(r)))
    w = max(len(a) for a, _ in rows)
    return "\n".join(f"  {a:<{w}}  {b}" for a, b in rows)


def plot_reference(r: dict, path: Path) -> None:
    """The mean error over time (strict and swap-tolerant) above each joint's swap-tolerant error
    over time (one row a joint)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tol = np.array(r["errors_swap_tolerant_mm"], float).reshape(r["frames"], len(r["joints"]))
    strict = np.array(r["errors_mm"], float).reshape(tol.shape)
    frames = np.arange(r["frames"])
    fig, (top, grid) = plt.subplots(2, 1, figsize=(9, 6), sharex=True, height_ratios=[1, 2])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a frame without a pose: NaN, a gap in the line
        top.plot(frames, np.nanmean(tol, axis=1), lw=3.0, alpha=0.5, label="swap-tolerant")
        top.plot(frames, np.nanmean(strict, axis=1), "--", lw=1.2, label="strict")
    top.set_ylabel("mean error (mm)")
    top.legend()
    top.set_title("Error against the reference, 12 limb joints")
    vmax = float(np.nanpercentile(tol, 98)) if np.isfinite(tol).any() else 1.0
    im = grid.imshow(tol.T, aspect="auto", interpolation="nearest", cmap="viridis", vmin=0.0, vmax=max(vmax, 1.0),
                     extent=(-0.5, r["frames"] - 0.5, len(r["joints"]) - 0.5, -0.5))
    grid.set_yticks(range(len(r["joints"])), r["joints"])
    grid.set_xlabel("frame (TRC row; white: no pose)")
    fig.colorbar(im, ax=grid, label="swap-tolerant error (mm)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
