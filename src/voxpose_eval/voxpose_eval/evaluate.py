"""`voxpose eval --pred OUT_BAG --truth IN_BAG`: contract section 5 metrics, a table, JSON and a PNG
(`--reference FILE.trc` instead: a real recording's limb joints, voxpose_eval.reference).

Frames are matched by header stamp. A truth frame with a person and no predicted pose, or a
predicted pose in STATE_LOST or without joints, counts as lost (a miss for PCP and head located,
left out of MPJPE). Silhouette F1 is computed where the prediction bag holds /<cam>/silhouette,
voxel IoU where it holds /voxpose/voxels and the truth bag's rig.yaml describes a studio recording.
A truth bag without ground truth (a real recording) is refused (NoTruth): there is nothing to score.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from voxpose_common.bag_io import read_topics
from voxpose_common.image_conversions import image_to_array
from voxpose_common.rig import load_rig
from voxpose_common.voxel_conversions import msg_to_grid
from voxpose_eval.metrics import evaluate_poses, f1_score, joint_array, silhouette_f1, voxel_iou
from voxpose_eval.targets import judge, lost_percent, overall, state_lines
from voxpose_sim.record import spec_from_rig, truth_occupancy

STATE_NO_PERSON, STATE_LOST = 0, 3
# BodyPose.STATE_* by name, as the states are counted and printed
STATE_LABELS = {0: "no person", 1: "initializing", 2: "tracking", 3: "lost"}


class NoTruth(ValueError):
    """Nothing to score against, in one line."""


def pose_joints(pose) -> dict[str, np.ndarray]:
    """A BodyPose's joints by name (only those it estimates)."""
    return {n: np.array([p.x, p.y, p.z]) for n, p in zip(pose.joint_names, pose.joint_positions, strict=True)}


def _head(pose) -> np.ndarray | None:
    for part in pose.parts:
        if part.name == "head":
            return np.array([part.pose.position.x, part.pose.position.y, part.pose.position.z])
    return None


def evaluate(pred_bag: Path, truth_bag: Path) -> dict:
    truth = read_topics(truth_bag, lambda t: t == "/ground_truth/body_pose" or t.endswith("_truth"))
    pred = read_topics(pred_bag, lambda t: t in ("/voxpose/body_pose", "/voxpose/voxels") or t.endswith("/silhouette"))
    gt = truth.get("/ground_truth/body_pose", {})
    if not gt:
        raise NoTruth(f"{truth_bag} holds no ground truth (/ground_truth/body_pose): nothing to score the poses "
                      f"against (a real recording: give --reference FILE.trc, the joints of a reference)")
    poses = pred.get("/voxpose/body_pose", {})
    stamps = sorted(t for t, m in gt.items() if m.tracking_state != STATE_NO_PERSON)
    preds, truths, hp, ht = [], [], [], []
    states: dict[str | int, int] = defaultdict(int)
    for t in stamps:
        p = poses.get(t)
        states["missing" if p is None else int(p.tracking_state)] += 1
        ok = p is not None and p.tracking_state != STATE_LOST and len(p.joint_names) > 0
        preds.append(joint_array(p) if ok else None)
        hp.append(_head(p) if ok else None)
        truths.append(joint_array(gt[t]))
        ht.append(_head(gt[t]))
    result = evaluate_poses(preds, truths, hp, ht)
    result["stamps_s"] = [(t - stamps[0]) / 1e9 for t, p in zip(stamps, preds, strict=True) if p is not None] if stamps else []
    result["pose_messages"] = len(poses)
    result["states"] = {str(k): v for k, v in states.items()}
    # silhouettes
    sil = {}
    for topic, msgs in pred.items():
        if not topic.endswith("/silhouette"):
            continue
        cam = topic.strip("/").split("/")[0]
        tr = truth.get(f"/{cam}/silhouette_truth", {})
        if not tr:
            continue  # no true silhouettes of this camera: no F1 (not a perfect one)
        sh = truth.get(f"/{cam}/shadow_truth", {})
        tp = fp = fn = 0
        shadow_fg = shadow_px = 0
        for t, m in msgs.items():
            if t not in tr:
                continue
            a = image_to_array(m, ("mono8",))
            b = image_to_array(tr[t], ("mono8",))
            d = silhouette_f1(a, b)
            tp, fp, fn = tp + d[0], fp + d[1], fn + d[2]
            if t in sh:
                s = image_to_array(sh[t], ("mono8",)) > 0
                shadow_px += int(s.sum())
                shadow_fg += int((s & (a > 0)).sum())
        sil[cam] = {"f1": f1_score(tp, fp, fn), "frames": len(msgs),
                    "shadow_as_foreground_percent": 100.0 * shadow_fg / shadow_px if shadow_px else float("nan")}
    if sil:
        result["silhouettes"] = sil
    # voxels
    grids = pred.get("/voxpose/voxels", {})
    if grids:
        try:
            spec = spec_from_rig(load_rig(truth_bag / "rig.yaml"))
            ious = []
            for t, m in sorted(grids.items()):
                if t not in gt or gt[t].tracking_state == STATE_NO_PERSON:
                    continue
                g = msg_to_grid(m)
                ious.append(voxel_iou(g.occupancy, truth_occupancy(spec, t, g.origin, g.shape, g.voxel_size)))
            result["voxel_iou_mean"] = float(np.mean(ious)) if ious else float("nan")
        except (OSError, ValueError) as exc:
            result["voxel_iou_error"] = str(exc)
    return result


def format_table(r: dict) -> str:
    """The metrics as `voxpose eval` and `demo` print them, each targeted one with its verdict
    (voxpose_eval.targets), and the overall verdict last."""
    lost = f"{r['lost_frames']} ({lost_percent(r):.1f} %)" if r["frames"] else f"{r['lost_frames']}"
    rows = [("frames with a person", f"{r['frames']}"), ("pose messages", f"{r['pose_messages']}"),
            ("lost / missing frames", lost + judge(r, "lost_percent")),
            ("MPJPE strict (mm)", f"{r['mpjpe_mm']:.1f}" + judge(r, "mpjpe_mm")),
            ("MPJPE swap-tolerant (mm)", f"{r['mpjpe_swap_tolerant_mm']:.1f}" + judge(r, "mpjpe_swap_tolerant_mm")),
            ("PCP mean (%)", f"{r['pcp_mean_percent']:.1f}" + judge(r, "pcp_mean_percent")),
            ("head located (%)", f"{r['head_located_percent']:.1f}" + judge(r, "head_located_percent"))]
    if "voxel_iou_mean" in r:
        rows.append(("voxel IoU", f"{r['voxel_iou_mean']:.3f}"))
    for cam, s in sorted(r.get("silhouettes", {}).items()):
        rows.append((f"silhouette F1 {cam}", f"{s['f1']:.3f} (shadow as fg {s['shadow_as_foreground_percent']:.1f} %)"))
    rows += state_lines(r, STATE_LABELS)
    rows.append(("verdict", overall(r)))
    w = max(len(a) for a, _ in rows)
    return "\n".join(f"  {a:<{w}}  {b}" for a, b in rows)


def plot_errors(r: dict, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from voxpose_eval.targets import TARGETS

    fig, ax = plt.subplots(figsize=(8.5, 3.4))
    if r["mpjpe_per_frame_mm"]:
        t = r["stamps_s"]
        # the swap-tolerant line wide underneath, the strict one dashed on top: both show where they coincide
        ax.plot(t, r["mpjpe_swap_tolerant_per_frame_mm"], label="MPJPE swap-tolerant", lw=3.0, alpha=0.5)
        ax.plot(t, r["mpjpe_per_frame_mm"], "--", label="MPJPE strict", lw=1.2)
        target = TARGETS["mpjpe_swap_tolerant_mm"]
        ax.axhline(target.goal, color="#12802e", lw=1.0, ls=":", label=f"target ({target.bound()}, mean)")
        ax.set_ylim(bottom=0)
        ax.legend(loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, frameon=False)
    else:
        ax.text(0.5, 0.5, "no frame with an estimated pose", ha="center", va="center", transform=ax.transAxes)
    ax.set_xlabel("time since the person appeared (s)")
    ax.set_ylabel("error (mm)")
    ax.set_title("Joint error over time")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)


def main_eval(args) -> int:
    import sys

    from voxpose_eval.reference import evaluate_reference, format_reference, plot_reference

    reference = getattr(args, "reference", None)
    try:
        if not args.truth and not reference:
            raise NoTruth("nothing to score against: give --truth (a studio recording with ground truth) or "
                          "--reference FILE.trc (a real recording's reference joints)")
        if args.truth and reference:
            raise NoTruth("give --truth or --reference, not both")
        if reference:
            r = evaluate_reference(Path(args.pred), Path(reference), args.reference_axes,
                                   Path(args.bag) if getattr(args, "bag", None) else None, args.reference_offset)
        else:
            r = evaluate(Path(args.pred), Path(args.truth))
    except Exception as exc:  # noqa: BLE001 - one line for the user
        print(f"voxpose eval: error: {exc}", file=sys.stderr)
        return 2
    print(format_reference(r) if reference else format_table(r))
    out = Path(args.json) if args.json else Path(args.pred).with_name(Path(args.pred).name + "_eval.json")
    out.write_text(json.dumps(r, indent=1, default=float))
    (plot_reference if reference else plot_errors)(r, out.with_suffix(".png"))
    print(f"wrote {out} and {out.with_suffix('.png')}")
    return 0
