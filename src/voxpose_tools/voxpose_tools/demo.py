"""`voxpose demo`: the main job on the bundled default recording, with a summary and a report."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from voxpose_common.bag_io import read_topics
from voxpose_common.body import FULL_MODEL_PARTS, UNLABELLED
from voxpose_common.camera_models import make_camera
from voxpose_common.dds import claim_domain
from voxpose_common.image_conversions import image_to_array
from voxpose_common.rig import load_rig
from voxpose_common.rotations import quaternion_from_msg, quaternion_to_matrix
from voxpose_common.text import counted
from voxpose_eval.evaluate import evaluate, format_table, plot_errors, pose_joints
from voxpose_eval.figures import PART_COLOURS, SKELETON, labelled_voxels_figure
from voxpose_sim.recordings import DEFAULT
from voxpose_tools.process import ProcessError, run_process
from voxpose_tools.supervisor import Stop, raise_on_signals


def repo_root() -> Path:
    import os

    if os.environ.get("VOXPOSE_ROOT"):
        return Path(os.environ["VOXPOSE_ROOT"])
    return Path.cwd()


def silhouette_figure(pred_bag: Path, truth_bag: Path, path: Path) -> None:
    """Camera image and computed silhouette against the truth, every camera, at the middle person
    frame: white = both, red = missed (truth only), blue = extra (computed only)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    truth = read_topics(truth_bag, lambda t: t.endswith("/image_raw") or t.endswith("/silhouette_truth"))
    pred = read_topics(pred_bag, lambda t: t.endswith("/silhouette"))
    cams = sorted({t.strip("/").split("/")[0] for t in truth if t.endswith("/image_raw")})
    common = sorted(set.intersection(*[set(pred.get(f"/{c}/silhouette", {})) for c in cams])) if pred else []
    if not cams:
        return
    first = min(min(truth[f"/{c}/image_raw"]) for c in cams)
    fig, axes = plt.subplots(2, len(cams), figsize=(3.0 * len(cams), 7.4), squeeze=False)
    t = None
    for k, c in enumerate(cams):
        imgs = truth[f"/{c}/image_raw"]
        t = common[len(common) // 2] if common else sorted(imgs)[-1]
        img = image_to_array(imgs[t])
        gt = image_to_array(truth[f"/{c}/silhouette_truth"][t], ("mono8",))
        sil = image_to_array(pred[f"/{c}/silhouette"][t], ("mono8",)) if common else np.zeros_like(gt)
        over = np.zeros(img.shape, np.uint8)
        over[(sil > 0) & (gt > 0)] = 255
        over[(sil == 0) & (gt > 0)] = (255, 0, 0)
        over[(sil > 0) & (gt == 0)] = (0, 120, 255)
        rows, cols = person_box((sil > 0) | (gt > 0))
        axes[0, k].imshow(img[rows, cols])
        axes[0, k].set_title(c, fontsize=10)
        axes[1, k].imshow(over[rows, cols])
        for ax in axes[:, k]:
            ax.set_xticks([])
            ax.set_yticks([])
    axes[0, 0].set_ylabel("camera image")
    axes[1, 0].set_ylabel("silhouette vs truth")
    handles = [Patch(facecolor="white", edgecolor="k", label="computed and true"),
               Patch(color=(1, 0, 0), label="missed (true only)"), Patch(color=(0, 0.47, 1), label="extra (computed only)")]
    fig.legend(handles=handles, loc="lower center", ncol=3, fontsize=9)
    fig.suptitle(f"Silhouettes at t = {(t - first) / 1e9:.2f} s of the recording (around the person)"
                 if t is not None else "Silhouettes")
    fig.tight_layout(rect=(0, 0.06, 1, 0.95))
    fig.savefig(path, dpi=80)
    plt.close(fig)


def person_box(mask: np.ndarray, margin: float = 0.25, aspect: float = 1.6) -> tuple[slice, slice]:
    """Rows and columns of the image around the person (`mask`), `margin` of its height added and
    widened to height/width `aspect`; the whole image when the mask is empty."""
    ys, xs = np.nonzero(mask)
    if not len(ys):
        return slice(None), slice(None)
    h = (ys.max() - ys.min() + 1) * (1 + 2 * margin)
    w = max(xs.max() - xs.min() + 1 + 2 * margin * h, h / aspect)
    cy, cx = 0.5 * (ys.min() + ys.max()), 0.5 * (xs.min() + xs.max())
    top, left = max(0, int(cy - h / 2)), max(0, int(cx - w / 2))
    return slice(top, min(mask.shape[0], int(cy + h / 2) + 1)), slice(left, min(mask.shape[1], int(cx + w / 2) + 1))


def _pick_frames(stamps: list[int], n: int = 4) -> list[int]:
    return [stamps[int(round(i))] for i in np.linspace(0, len(stamps) - 1, min(n, len(stamps)))] if stamps else []


def voxel_figure(pred_bag: Path, truth_bag: Path, path: Path) -> None:
    """The voxels coloured by the part they were labelled to (Mahalanobis labelling), with the
    fitted model's skeleton (solid) and the ground truth (dotted), front and side views."""
    topics = read_topics(pred_bag, lambda t: t in ("/voxpose/labelled_voxels", "/voxpose/body_pose"))
    clouds, poses = topics.get("/voxpose/labelled_voxels", {}), topics.get("/voxpose/body_pose", {})
    truth = read_topics(truth_bag, lambda t: t == "/ground_truth/body_pose").get("/ground_truth/body_pose", {})
    stamps = [t for t in sorted(clouds) if clouds[t].width > 0 and t in poses]
    frames = []
    for t in _pick_frames(stamps):
        c = clouds[t]
        buf = np.frombuffer(bytes(c.data), np.uint8).reshape(-1, c.point_step)
        xyz = buf[:, :12].copy().view("<f4").reshape(-1, 3).astype(float)
        labels = buf[:, 12] if c.point_step > 12 else np.full(len(xyz), UNLABELLED, np.uint8)
        state = {0: "no person", 1: "initializing", 2: "tracking", 3: "lost"}.get(poses[t].tracking_state, "?")
        frames.append({"points": xyz, "labels": labels, "joints": pose_joints(poses[t]),
                       "truth": pose_joints(truth[t]) if t in truth else None,
                       "caption": f"t = {(t - stamps[0]) / 1e9:.2f} s, {state}"})
    if frames:
        labelled_voxels_figure(frames, path, "Voxels labelled by part, the fitted model and the ground truth")


def part_surface(part, n: int = 24) -> np.ndarray:
    """Points on the surface of a BodyPart (ellipsoid or cylinder of half-lengths l), world frame."""
    o = part.pose.orientation
    R = quaternion_to_matrix(quaternion_from_msg(o))
    l = np.array([part.half_lengths.x, part.half_lengths.y, part.half_lengths.z])  # noqa: E741
    a, b = np.meshgrid(np.linspace(0, 2 * np.pi, n), np.linspace(-1, 1, n // 2))
    if part.shape == 0:  # ellipsoid
        r = np.sqrt(1 - b**2)
        local = np.stack([r * np.cos(a), r * np.sin(a), b], -1).reshape(-1, 3) * l
    else:
        local = np.stack([np.cos(a), np.sin(a), b], -1).reshape(-1, 3) * l
    c = part.pose.position
    return local @ R.T + np.array([c.x, c.y, c.z])


def reprojection_figure(pred_bag: Path, input_bag: Path, rig_path: Path, path: Path, frames: int = 3) -> None:
    """The fitted model projected into every camera image (like the paper's Figure 7)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rig = load_rig(rig_path)
    poses = read_topics(pred_bag, lambda t: t == "/voxpose/body_pose").get("/voxpose/body_pose", {})
    images = read_topics(input_bag, lambda t: t in {c.image_topic for c in rig.cameras})
    stamps = [t for t in sorted(poses) if poses[t].parts]
    picked = _pick_frames(stamps, frames)
    if not picked:
        return
    fig, axes = plt.subplots(len(picked), len(rig.cameras), figsize=(3.2 * len(rig.cameras), 2.6 * len(picked) + 0.6),
                             squeeze=False)
    shown: dict[int, str] = {}
    for r, t in enumerate(picked):
        pose = poses[t]
        joints = pose_joints(pose)
        for k, spec in enumerate(rig.cameras):
            ax = axes[r, k]
            cam = make_camera(spec)
            msg = images.get(spec.image_topic, {}).get(t)
            if msg is not None:
                img = image_to_array(msg, ("rgb8", "bgr8", "mono8"))
                ax.imshow(img if img.ndim == 3 else img, cmap=None if img.ndim == 3 else "gray")
            for part in pose.parts:
                uv, z = cam.project(part_surface(part))
                uv = uv[z > 0]
                ax.plot(uv[:, 0], uv[:, 1], ".", ms=1.0, color=PART_COLOURS[part.id], alpha=0.5)
                shown[part.id] = part.name
            for a, b in SKELETON:
                if a in joints and b in joints:
                    uv, _ = cam.project(np.stack([joints[a], joints[b]]))
                    ax.plot(uv[:, 0], uv[:, 1], "w-", lw=1.0)
            ax.set_xlim(0, spec.width)
            ax.set_ylim(spec.height, 0)
            ax.set_xticks([])
            ax.set_yticks([])
            if r == 0:
                ax.set_title(spec.name, fontsize=9)
        axes[r, 0].set_ylabel(f"t = {(t - stamps[0]) / 1e9:.2f} s", fontsize=9)
    from matplotlib.patches import Patch

    listed = dict(enumerate(FULL_MODEL_PARTS)) | shown
    fig.legend(handles=[Patch(color=PART_COLOURS[i], label=n) for i, n in sorted(listed.items())] +
               [Patch(facecolor="white", edgecolor="k", label="skeleton")], loc="lower center", ncol=7, fontsize=8)
    coarse = sorted(n for i, n in shown.items() if i >= len(FULL_MODEL_PARTS))
    fig.suptitle("Fitted body model projected into the camera images" + (
        f"\n{', '.join(coarse)}: a whole limb, where the tracker fell back to the multilevel model's coarser "
        "level (paper section 6: its halves could not be told apart)" if coarse else ""), fontsize=10)
    fig.tight_layout(rect=(0, 0.08, 1, 0.95 if coarse else 0.97))
    fig.savefig(path, dpi=80)
    plt.close(fig)


def main_demo(args) -> int:
    root = repo_root()
    bag = Path(args.bag) if args.bag else root / "bags" / DEFAULT
    report = Path(args.out) if args.out else root / "out" / time.strftime("demo-%Y%m%d-%H%M%S")
    rig = bag / "rig.yaml"
    print(f"voxpose demo: {bag.name} -> {report}")
    t0 = time.monotonic()
    from voxpose_tools.process import check_recording, requested_domain

    raise_on_signals()
    try:
        with claim_domain(requested_domain(args)) as lease:
            print(f"voxpose demo: graph on ROS domain {lease.domain_id}")
            counts = run_process(bag, rig, report / "outputs", rate=args.rate, log_dir=report / "logs",
                                 domain_id=lease.domain_id)
            check_recording(bag, report / "outputs")
    except (ProcessError, RuntimeError) as exc:
        print(f"voxpose demo: error: {exc}", file=sys.stderr)
        return 2
    except (Stop, KeyboardInterrupt) as exc:
        print(f"voxpose demo: stopped by {exc or 'SIGINT'}; the graph is down", file=sys.stderr)
        return 130
    wall = time.monotonic() - t0
    result = evaluate(report / "outputs", bag)
    if not result["frames"] or not np.isfinite(result["mpjpe_swap_tolerant_mm"]):
        print(f"voxpose demo: error: no metrics: {counted(result['frames'], 'frame')} with a person, "
              f"{counted(result['pose_messages'], 'pose')} recorded (logs: {report / 'logs'})", file=sys.stderr)
        return 2
    (report / "eval.json").write_text(json.dumps(result, indent=1, default=float))
    plot_errors(result, report / "error_over_time.png")
    silhouette_figure(report / "outputs", bag, report / "silhouettes.png")
    voxel_figure(report / "outputs", bag, report / "voxels.png")
    reprojection_figure(report / "outputs", bag, rig, report / "reprojection.png")
    from voxpose_eval.report_page import sources_of, write_report

    write_report(report / "report.html", sources_of(report / "outputs", bag, rig), f"voxpose demo: {bag.name}")
    print("\nrecorded topics:")
    for topic, n in sorted(counts.items()):
        print(f"  {topic:32s} {n:5d}")
    print(f"\nresults ({wall:.1f} s through the DDS graph):")
    print(format_table(result))
    print(f"\nreport: {report / 'report.html'} (open it in a browser; beside it eval.json, error_over_time.png, "
          "silhouettes.png, voxels.png, reprojection.png, logs/)")
    return 0
