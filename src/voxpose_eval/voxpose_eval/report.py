"""What the report of a run shows (`voxpose report`, `demo`, `process --report`), as plain data:
the run's numbers with their targets, per frame the voxels (labelled by part) and the fitted
joints (and the ground truth or reference joints), a few frames of every camera's image with the
joints projected into it, and the error per joint over time. voxpose_eval.report_page makes the
HTML page of it; no ROS.

Sizes are bounded so that a recording's page stays a few MB: at most MAX_FRAMES frames (evenly
picked), MAX_VOXEL_VALUES voxel numbers in all (every k-th voxel beyond), IMAGE_FRAMES frames of
images, each image at most IMAGE_WIDTH pixels wide, JPEG.
"""

from __future__ import annotations

import base64
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from voxpose_common.bag_io import open_reader, read_topics
from voxpose_common.body import JOINT_ID, JOINT_NAMES, PART_COLOURS_RGB, PART_NAMES, SKELETON
from voxpose_common.camera_models import make_camera
from voxpose_common.image_conversions import frame_to_array
from voxpose_common.rig import Rig
from voxpose_common.stamps import cdr_header_stamp_ns
from voxpose_eval.evaluate import STATE_LABELS, evaluate
from voxpose_eval.metrics import best_swap, frame_errors, joint_array
from voxpose_eval.targets import TARGETS, lost_percent, overall, state_lines

MAX_FRAMES = 400
MAX_VOXEL_VALUES = 600_000  # 4 numbers a voxel (i, j, k, label)
IMAGE_FRAMES = 8
IMAGE_WIDTH = 320
JPEG_QUALITY = 70
FIT_COLOUR = "#00dc00"  # the fitted skeleton (figures and page alike)
TRUTH_COLOUR = "#ffffff"  # the truth or reference on the page's dark canvases


@dataclass
class Sources:
    """What a report is made of: the run's output bag, and (optional) its input bag (camera images,
    ground truth), rig and TRC reference (`voxpose eval --reference`)."""

    pred: Path
    bag: Path | None = None
    rig: Rig | None = None
    reference: Path | None = None
    reference_axes: str = "xyz"
    reference_offset: int = 0


def _listed(a: np.ndarray | None, digits: int = 4) -> list | None:
    """An array as nested lists with None for NaN (JSON), rounded."""
    if a is None:
        return None
    return [[None if not np.isfinite(v) else round(float(v), digits) for v in row] for row in np.atleast_2d(a)]


def truth_joints(s: Sources, stamps: list[int]) -> tuple[dict[int, np.ndarray], dict | None, str]:
    """Per pose stamp the true (studio ground truth) or reference (TRC) joints, the metrics
    (`voxpose eval`'s result) and what they are ("ground truth", "reference" or "")."""
    if s.bag is not None:
        gt = read_topics(s.bag, lambda t: t == "/ground_truth/body_pose").get("/ground_truth/body_pose", {})
        if gt:
            return {t: joint_array(m) for t, m in gt.items() if m.tracking_state != 0}, evaluate(s.pred, s.bag), \
                "ground truth"
    if s.reference is None:
        return {}, None, ""
    from voxpose_eval.reference import evaluate_reference, input_span, reference_joints, stamp_span
    from voxpose_eval.trc import read_trc

    result = evaluate_reference(s.pred, s.reference, s.reference_axes, s.bag, s.reference_offset)
    trc = read_trc(s.reference, s.reference_axes)
    span = input_span(s.bag) if s.bag is not None else stamp_span(s.pred)
    rows = reference_joints(trc, s.reference_offset)[:result["frames"]]
    t0 = span[0] if span else (stamps[0] if stamps else 0)
    out = {}
    for t in stamps:
        i = int(round((t - t0) * 1e-9 * trc.rate))
        if 0 <= i < len(rows):
            out[t] = rows[i]
    result["row_of_stamp"] = {str(t): int(round((t - t0) * 1e-9 * trc.rate)) for t in stamps}
    return out, result, "reference"


def voxel_frames(pred: Path, stamps: list[int]) -> tuple[dict[int, np.ndarray], np.ndarray, float]:
    """Per stamp the occupied voxels as (M, 4) integers (i, j, k, label) from a common origin, the
    origin and the voxel size (the labelled voxels, else the plain points, label 255)."""
    topics = read_topics(pred, lambda t: t in ("/voxpose/labelled_voxels", "/voxpose/voxels/points",
                                               "/voxpose/voxels"))
    clouds = topics.get("/voxpose/labelled_voxels") or topics.get("/voxpose/voxels/points") or {}
    grids = topics.get("/voxpose/voxels", {})
    size = float(next(iter(grids.values())).voxel_size) if grids else 0.05
    points: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    for t in stamps:
        c = clouds.get(t)
        if c is None or not c.width:
            continue
        buf = np.frombuffer(bytes(c.data), np.uint8).reshape(-1, c.point_step)
        xyz = buf[:, :12].copy().view("<f4").reshape(-1, 3).astype(float)
        labels = buf[:, 12].astype(int) if c.point_step > 12 else np.full(len(xyz), 255)
        points[t] = (xyz, labels)
    if not points:
        return {}, np.zeros(3), size
    origin = np.min([p.min(axis=0) for p, _ in points.values()], axis=0) - 0.5 * size
    total = sum(len(p) for p, _ in points.values()) * 4
    step = max(1, int(np.ceil(total / MAX_VOXEL_VALUES)))
    out = {}
    for t, (xyz, labels) in points.items():
        idx = np.floor((xyz - origin) / size).astype(int)
        out[t] = np.column_stack([idx, labels])[::step]
    return out, origin, size


def pick(stamps: list[int], n: int) -> list[int]:
    """n stamps evenly spread over the list (all when it is shorter)."""
    if len(stamps) <= n:
        return list(stamps)
    return [stamps[int(round(i))] for i in np.linspace(0, len(stamps) - 1, n)]


def camera_images(bag: Path, rig: Rig, stamps: list[int]) -> dict[int, dict[str, str]]:
    """Stamp -> camera -> a JPEG data URI of the camera's image at that stamp (raw or compressed
    topics; only the wanted messages are decoded)."""
    import cv2

    topics = {c.image_topic: c for c in rig.cameras} | {c.image_topic + "/compressed": c for c in rig.cameras}
    wanted = set(stamps)
    out: dict[int, dict[str, str]] = {}
    with open_reader(bag) as r:
        conns = [c for c in r.connections if c.topic in topics]
        for c, _, raw in r.messages(connections=conns):
            t = cdr_header_stamp_ns(raw)
            cam = topics[c.topic]
            if t not in wanted or cam.name in out.get(t, {}):
                continue
            img, _ = frame_to_array(r.deserialize(raw, c.msgtype), max_pixels=64_000_000)
            scale = min(1.0, IMAGE_WIDTH / img.shape[1])
            if scale < 1.0:
                img = cv2.resize(img, (int(round(img.shape[1] * scale)), int(round(img.shape[0] * scale))),
                                 interpolation=cv2.INTER_AREA)
            bgr = img[:, :, ::-1] if img.ndim == 3 else img
            ok, data = cv2.imencode(".jpg", np.ascontiguousarray(bgr), [cv2.IMWRITE_JPEG_QUALITY, JPEG_QUALITY])
            if ok:
                out.setdefault(t, {})[cam.name] = "data:image/jpeg;base64," + base64.b64encode(data.tobytes()).decode()
    return out


def projected(rig: Rig, joints: np.ndarray | None) -> dict[str, list | None]:
    """Camera -> the joints' pixel coordinates (None for a joint not estimated or behind the camera)."""
    out: dict[str, list | None] = {}
    for spec in rig.cameras:
        if joints is None:
            out[spec.name] = None
            continue
        uv, z = make_camera(spec).project(np.nan_to_num(joints))
        uv[~np.isfinite(joints).all(axis=1) | (z <= 0)] = np.nan
        out[spec.name] = _listed(uv, 1)
    return out


def joint_errors(fit: dict[int, np.ndarray], truth: dict[int, np.ndarray], stamps: list[int],
                 result: dict | None, kind: str) -> dict | None:
    """The error per joint over time (mm, swap-tolerant), per frame of `stamps`; None without a truth."""
    if not kind:
        return None
    if kind == "reference" and result is not None:
        names = list(result["joints"])
        table = np.array(result["errors_swap_tolerant_mm"], float).reshape(result["frames"], len(names))
        rows = [table[i] if 0 <= (i := result["row_of_stamp"][str(t)]) < len(table) else np.full(len(names), np.nan)
                for t in stamps]
    else:
        names = list(JOINT_NAMES)
        rows = []
        for t in stamps:
            if t in fit and t in truth:
                rows.append(frame_errors(best_swap(fit[t], truth[t]), truth[t]) * 1000.0)
            else:
                rows.append(np.full(len(names), np.nan))
    per_frame = np.array(rows, float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # a frame without any estimate: NaN
        mean = np.nanmean(per_frame, axis=1) if len(per_frame) else np.zeros(0)
    return {"joints": names, "per_frame": _listed(per_frame, 1), "mean": _listed(mean[:, None], 1),
            "what": f"swap-tolerant error against the {kind}, mm"}


def numbers(result: dict | None, poses: dict, kind: str) -> list[dict]:
    """The run's numbers: each targeted figure with its value, verdict and target, then the counts."""
    out = []
    if result is not None:
        values = {**result, "lost_percent": lost_percent(result)}
        for key, t in TARGETS.items():
            v = values.get(key)
            if isinstance(v, int | float) and np.isfinite(v):
                out.append({"label": t.label, "value": f"{v:.1f} {t.unit}", "verdict": t.verdict(float(v)),
                            "target": t.bound()})
        out += [{"label": label, "value": text, "verdict": "", "target": ""}
                for label, text in state_lines(result, STATE_LABELS)]
    else:
        counts: dict[str, int] = {}
        for p in poses.values():
            name = STATE_LABELS.get(int(p.tracking_state), str(p.tracking_state))
            counts[name] = counts.get(name, 0) + 1
        out += [{"label": f"poses {n}", "value": str(c), "verdict": "", "target": ""} for n, c in sorted(counts.items())]
    out.append({"label": "pose messages", "value": str(len(poses)), "verdict": "", "target": ""})
    if not kind:
        out.append({"label": "accuracy", "value": "unknown: no ground truth or reference joints", "verdict": "n/a",
                    "target": ""})
    return out


def report_data(s: Sources, title: str = "") -> dict:
    """Everything the page shows (JSON-ready); ValueError when the run has no pose."""
    poses = read_topics(s.pred, lambda t: t == "/voxpose/body_pose").get("/voxpose/body_pose", {})
    if not poses:
        raise ValueError(f"{s.pred} holds no /voxpose/body_pose: nothing to report")
    all_stamps = sorted(poses)
    stamps = pick(all_stamps, MAX_FRAMES)
    fit = {t: joint_array(poses[t]) for t in stamps if poses[t].joint_names and poses[t].tracking_state != 3}
    truth, result, kind = truth_joints(s, stamps)
    voxels, origin, size = voxel_frames(s.pred, stamps)
    t0 = stamps[0]
    frames = [{"t": round((t - t0) * 1e-9, 4), "state": STATE_LABELS.get(int(poses[t].tracking_state), "?"),
               "fit": _listed(fit.get(t)), "truth": _listed(truth.get(t)),
               "voxels": voxels[t].ravel().tolist() if t in voxels else []} for t in stamps]
    images = []
    if s.bag is not None and s.rig is not None:
        shown = pick([t for t in stamps if t in fit], IMAGE_FRAMES)
        for t, by_cam in sorted(camera_images(s.bag, s.rig, shown).items()):
            images.append({"frame": stamps.index(t), "src": by_cam, "fit": projected(s.rig, fit.get(t)),
                           "truth": projected(s.rig, truth.get(t))})
    return {
        "title": title or f"voxpose run: {s.pred.name}", "pred": str(s.pred), "input": str(s.bag or ""),
        "truth_kind": kind, "numbers": numbers(result, poses, kind),
        "overall": overall(result) if result is not None else "n/a: no ground truth or reference joints",
        "joints": list(JOINT_NAMES), "skeleton": [[JOINT_ID[a], JOINT_ID[b]] for a, b in SKELETON],
        "parts": list(PART_NAMES), "part_colours": [[int(round(255 * c)) for c in rgb] for rgb in PART_COLOURS_RGB],
        "fit_colour": FIT_COLOUR, "truth_colour": TRUTH_COLOUR,
        "origin": [round(float(v), 4) for v in origin], "voxel_size": size, "frames": frames,
        "cameras": [{"name": c.name, "width": c.width, "height": c.height} for c in (s.rig.cameras if s.rig else [])],
        "images": images, "errors": joint_errors(fit, truth, stamps, result, kind),
        "poses": len(all_stamps), "frames_shown": len(stamps),
    }
