"""Acquisition and tracking on the studio recordings, against ground truth (`voxpose bench tracker`).

The tracker is fed the voxels carved from the recordings' ground-truth silhouettes (50 mm, the
four cameras), so that these figures are the tracker's own; the whole graph, segmentation
included, is measured by `voxpose demo` / `voxpose eval` and the end-to-end tests.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from voxpose_bench.segmentation import COMPRESSED_PARAMS, codec_round_trip, learned_backgrounds
from voxpose_carving.carve import VoxelCarver
from voxpose_common.bag_io import read_topics
from voxpose_common.body import FULL_MODEL_PARTS, JOINT_NAMES, UNLABELLED, mirror_name
from voxpose_common.camera_models import make_camera
from voxpose_common.image_conversions import image_to_array
from voxpose_common.rig import STUDIO_VOLUME, load_rig
from voxpose_common.voxel_conversions import Grid
from voxpose_eval.evaluate import pose_joints
from voxpose_eval.figures import labelled_voxels_figure
from voxpose_eval.metrics import evaluate_poses
from voxpose_segmentation import CleanupParams, PersonModel, clean_silhouette, keypoints_of
from voxpose_tracker import (
    INITIALIZING,
    LOST,
    STATE_NAMES,
    TRACKING,
    Keypoints,
    Tracker,
    Views,
    acquire,
    keypoints_from_msg,
    make_tracker,
)

# a limb "reveals" its two parts (paper section 5: "at least a slight angle in the knees and
# elbows or legs apart"): bent by at least this much, and away from the body by at least this much
MIN_BEND_DEG = {"arm": 15.0, "leg": 8.0}
MIN_AWAY_M = {"arm": 0.25, "leg": 0.25}  # elbow from the torso axis; ankles apart


def carved_frames(bag: Path, voxel_size: float = 0.05, silhouettes: str = "truth",
                  training_frames: int = 20, keypoints: bool = False) -> list[dict]:
    """Every frame of a studio recording: stamp, the carved grid, and the ground-truth joints and
    part centroids (empty dicts while nobody is in view).

    silhouettes "truth": carved from the recording's true silhouettes. "computed": what the graph
    computes, offline: each camera's Horprasert model learned from the first `training_frames`
    images and the default clean-up (those frames then give no grid, as in the graph). "jpeg": the
    same from every image through JPEG q90 (as `voxpose bag compress` makes it), with the
    parameters for compressed input (what the segmentation node takes for JPEG frames). keypoints:
    each camera's person-model keypoints of its images too (one model per camera, every image in
    order, as the graph's segmentation `method: auto` runs it)."""
    rig = load_rig(bag / "rig.yaml")
    cameras = [make_camera(c) for c in rig.cameras]
    carver = VoxelCarver(cameras, *STUDIO_VOLUME, voxel_size=voxel_size)
    sil_topics = {c.name: f"/{c.name}/silhouette_truth" if silhouettes == "truth" else c.image_topic for c in rig.cameras}
    image_topics = {c.image_topic for c in rig.cameras} if keypoints else set()
    topics = read_topics(bag, lambda t: t in sil_topics.values() or t in image_topics or t == "/ground_truth/body_pose")
    truth = topics["/ground_truth/body_pose"]
    kps = person_keypoints({c.name: topics[c.image_topic] for c in rig.cameras}) if keypoints else None
    if silhouettes == "truth":
        sils = {cam: {t: image_to_array(m, ("mono8",)) for t, m in topics[topic].items()}
                for cam, topic in sil_topics.items()}
    else:
        jpeg = codec_round_trip("jpeg", 90) if silhouettes == "jpeg" else None
        learned = learned_backgrounds({cam: topics[topic] for cam, topic in sil_topics.items()}, training_frames,
                                      COMPRESSED_PARAMS if jpeg else None,
                                      (lambda m: jpeg(image_to_array(m))) if jpeg else None)
        sils = {cam: {t: clean_silhouette(model.foreground(img), CleanupParams()) for t, img in later.items()}
                for cam, (model, later) in learned.items()}
    frames = []
    for t in sorted(truth):
        if not all(t in sils[c.name] for c in rig.cameras):
            continue
        m = truth[t]
        frame_sils = {c.name: sils[c.name][t] for c in rig.cameras}
        frames.append({
            "stamp": t, "grid": carver.carve(frame_sils, coarse_to_fine=True),
            "silhouettes": frame_sils, "cameras": cameras,
            "keypoints": [kps[c.name][t] for c in rig.cameras] if kps is not None else None,
            "person": m.tracking_state != 0,
            "joints": pose_joints(m),
            "parts": {p.name: np.array([p.pose.position.x, p.pose.position.y, p.pose.position.z]) for p in m.parts},
        })
    return frames


def default_pipeline_stats(bag: Path) -> dict:
    """The default pipeline offline, as the graph runs it without a parameters file: computed
    silhouettes (segmentation method auto after the empty frames: the background model's), each
    camera's person-model keypoints, the fit (tracking_stats' figures)."""
    return tracking_stats(carved_frames(bag, silhouettes="computed", keypoints=True), make_tracker("fit"),
                          keypoints=True)


def person_keypoints(images: dict[str, dict[int, object]]) -> dict[str, dict[int, Keypoints]]:
    """Per camera, stamp -> the person model's keypoints of its Image messages, each camera's
    images in stamp order through a model of its own."""
    out: dict[str, dict[int, Keypoints]] = {}
    for cam, msgs in images.items():
        model = PersonModel()
        out[cam] = {t: keypoints_from_msg(keypoints_of(model.process(image_to_array(msgs[t]), t * 1e-9)))
                    for t in sorted(msgs)}
    return out


def frame_views(frame: dict, keypoints: bool = False) -> Views:
    """The whole-body fit's image terms for one frame: its cameras, their silhouettes and, with
    `keypoints` where the frame has them, their keypoints."""
    return Views(frame["cameras"], [frame["silhouettes"][c.spec.name] for c in frame["cameras"]],
                 frame.get("keypoints") if keypoints else None)


def _angle(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)), -1, 1))))


def revealed(j: dict[str, np.ndarray]) -> dict[str, bool]:
    """Which limbs the pose reveals, from the true joints: arm_left, arm_right, legs (both)."""
    mid_hip = 0.5 * (j["hip_left"] + j["hip_right"])
    axis = (j["neck"] - mid_hip) / np.linalg.norm(j["neck"] - mid_hip)
    out = {}
    for s in ("left", "right"):
        bend = _angle(j[f"elbow_{s}"] - j[f"shoulder_{s}"], j[f"wrist_{s}"] - j[f"elbow_{s}"])
        d = j[f"elbow_{s}"] - mid_hip
        away = np.linalg.norm(d - (d @ axis) * axis)
        out[f"arm_{s}"] = bool(bend >= MIN_BEND_DEG["arm"] and away >= MIN_AWAY_M["arm"])
    bends = [_angle(j[f"knee_{s}"] - j[f"hip_{s}"], j[f"ankle_{s}"] - j[f"knee_{s}"]) for s in ("left", "right")]
    apart = np.linalg.norm(j["ankle_left"] - j["ankle_right"])
    out["legs"] = bool(min(bends) >= MIN_BEND_DEG["leg"] and apart >= MIN_AWAY_M["leg"])
    return out


def _limb_of(part: str) -> str | None:
    if part.startswith(("upper_arm", "lower_arm")):
        return "arm_" + part.rsplit("_", 1)[1]
    if part.startswith(("thigh", "calf")):
        return "legs"
    return None


def acquisition_stats(frames: list[dict], params=None) -> dict:
    """Head located (contract section 5), parts found where the pose reveals them, median centroid
    error per part (left/right-tolerant: voxels alone cannot tell them apart), ms per frame."""
    head_ok: list[bool] = []
    all_found: list[bool] = []
    part_found: dict[str, list[bool]] = {}
    errors: dict[str, list[float]] = {n: [] for n in FULL_MODEL_PARTS}
    times: list[float] = []
    examples: list = []
    for f in frames:
        if not f["person"]:
            continue
        t0 = time.perf_counter()
        a = acquire(f["grid"], params)
        times.append(time.perf_counter() - t0)
        head_ok.append(bool("head" in a.parts and np.linalg.norm(a.parts["head"].centroid - f["joints"]["head"]) <= 0.1))
        rev = revealed(f["joints"])
        if all(rev.values()):
            all_found.append(all(n in a.parts for n in FULL_MODEL_PARTS))
        for n in FULL_MODEL_PARTS:
            limb = _limb_of(n)
            if limb is None or rev[limb]:
                part_found.setdefault(n, []).append(n in a.parts)
            if n in a.parts:
                e = min(float(np.linalg.norm(a.parts[n].centroid - f["parts"][k])) for k in (n, mirror_name(n)))
                errors[n].append(e)
        examples.append((f, a))
    pick = [examples[int(i)] for i in np.linspace(0, len(examples) - 1, min(4, len(examples)))] if examples else []
    return {
        "frames": len(head_ok),
        "head_located_percent": 100.0 * float(np.mean(head_ok)) if head_ok else float("nan"),
        "revealing_frames": len(all_found),
        "all_parts_found_percent": 100.0 * float(np.mean(all_found)) if all_found else float("nan"),
        "found_percent": {n: 100.0 * float(np.mean(v)) for n, v in part_found.items()},
        "median_error_mm": {n: float(np.median(v) * 1000) if v else float("nan") for n, v in errors.items()},
        "ms_per_frame": float(np.median(times) * 1000) if times else float("nan"),
        "examples": pick,
    }


def tracking_stats(frames: list[dict], tracker: Tracker | None = None, silhouettes: bool = True,
                   keypoints: bool = False) -> dict:
    """The tracker over a whole recording: contract section 5 metrics, states, ms per frame. The
    tracker is given the frames' views (their silhouettes, and with `keypoints` their keypoints) as
    well, as the node gives them with its default `silhouettes` (methods that do not use them
    ignore them)."""
    tracker = tracker or make_tracker("ekf")
    preds: list = []
    truths: list = []
    hp: list = []
    ht: list = []
    track_ms: list[float] = []
    init_ms: list[float] = []
    all_ms: list[float] = []  # every frame with the person in view
    states: list = []
    results: list = []
    for f in frames:
        t0 = time.perf_counter()
        r = tracker.process(f["grid"], f["stamp"] * 1e-9, frame_views(f, keypoints) if silhouettes else None)
        dt = time.perf_counter() - t0
        (track_ms if r.state == TRACKING else init_ms if r.state == INITIALIZING else []).append(dt * 1000)
        if f["person"]:
            all_ms.append(dt * 1000)
        if not f["person"]:
            continue
        states.append(r.state)
        results.append((f, r))
        truths.append(np.array([f["joints"][n] for n in JOINT_NAMES]))
        ht.append(f["joints"]["head"])
        ok = r.state != LOST and bool(r.joints)
        preds.append(np.array([r.joints.get(n, np.full(3, np.nan)) for n in JOINT_NAMES]) if ok else None)
        hp.append(r.joints["head"] if ok else None)
    m = evaluate_poses(preds, truths, hp, ht)
    m["states"] = {str(k): int(v) for k, v in zip(*np.unique(states, return_counts=True), strict=True)}
    m["tracking_ms_median"] = float(np.median(track_ms)) if track_ms else float("nan")
    m["tracking_ms_p95"] = float(np.percentile(track_ms, 95)) if track_ms else float("nan")
    m["initializing_ms_median"] = float(np.median(init_ms)) if init_ms else float("nan")
    m["ms_median"] = float(np.median(all_ms)) if all_ms else float("nan")
    m["ms_p99"] = float(np.percentile(all_ms, 99)) if all_ms else float("nan")
    m["results"] = results
    return m


def acquisition_figure(name: str, stats: dict, path: Path) -> None:
    """Voxels coloured by the part acquisition gave them (the paper's Figure 4, last panel)."""
    frames = []
    for f, a in stats["examples"]:
        g: Grid = f["grid"]
        frames.append({"points": g.centres(), "labels": a.labels if a.labels is not None else
                       np.full(int(g.occupancy.sum()), UNLABELLED, np.uint8), "joints": a.joints, "truth": f["joints"],
                       "caption": f"{len(a.parts)} parts, head score {a.head_score:.2f}"})
    labelled_voxels_figure(frames, path, f"Model acquisition on '{name}' (joints found: black; truth: orange, dashed)")


def tracking_figure(name: str, stats: dict, path: Path) -> None:
    """Voxels labelled by Mahalanobis distance, the tracked model and the truth, over the recording."""
    res = stats["results"]
    frames = []
    for i in np.linspace(0, len(res) - 1, min(5, len(res))).astype(int):
        f, r = res[i]
        err = np.mean([np.linalg.norm(r.joints[n] - f["joints"][n]) for n in JOINT_NAMES if n in r.joints]) * 1000 \
            if r.joints else 0
        frames.append({"points": f["grid"].centres(), "labels": r.labels, "joints": r.joints, "truth": f["joints"],
                       "caption": f"frame {i}: {STATE_NAMES[r.state]}, {err:.0f} mm"})
    labelled_voxels_figure(frames, path, f"Tracking '{name}': model (black), truth (orange, dashed)")


def run(bags_dir: str = "bags", out_dir: str | None = None, progress: bool = True) -> list[dict]:
    rows = []
    bags = sorted(p for p in Path(bags_dir).iterdir() if (p / "rig.yaml").exists())
    for k, bag in enumerate(bags):
        if progress:
            print(f"[{k + 1}/{len(bags)}] {bag.name}: carving, acquisition, tracking (true and computed silhouettes)",
                  flush=True)
        frames = carved_frames(bag)
        acq = acquisition_stats(frames)
        trk = tracking_stats(frames)
        # the paper's tracker alone: the 10-part model everywhere, no innovation check, no
        # straight-limb priors
        base = tracking_stats(frames, make_tracker("paper"))
        if out_dir:
            Path(out_dir).mkdir(parents=True, exist_ok=True)
            acquisition_figure(bag.name, acq, Path(out_dir) / f"acquisition_{bag.name}.png")
            tracking_figure(bag.name, trk, Path(out_dir) / f"tracking_{bag.name}.png")
        computed = tracking_stats(carved_frames(bag, silhouettes="computed"))  # the graph, offline
        # the default pipeline, offline: computed silhouettes, the person model's keypoints, the fit
        default = default_pipeline_stats(bag)
        rows.append({"recording": bag.name, "acquisition": acq, "tracking": trk, "paper": base, "computed": computed,
                     "default": default})
    return rows


def format_rows(rows: list[dict]) -> str:
    short = {"upper_arm": "ua", "lower_arm": "la", "thigh": "th", "calf": "ca"}

    def abbrev(n: str) -> str:
        for k, v in short.items():
            if n.startswith(k):
                return v + n[-4:].replace("left", "L").replace("ight", "R")
        return n

    out = ["Acquisition (first-frame procedure on every frame with a person):", "",
           "| recording | head located | all 10 parts found (revealing frames) | ms / frame | median centroid error, mm |",
           "|---|---|---|---|---|"]
    for r in rows:
        a = r["acquisition"]
        errs = ", ".join(f"{abbrev(n)} {v:.0f}" for n, v in a["median_error_mm"].items() if np.isfinite(v))
        out.append(f"| {r['recording']} | {a['head_located_percent']:.0f} % of {a['frames']} | "
                   f"{a['all_parts_found_percent']:.0f} % of {a['revealing_frames']} | {a['ms_per_frame']:.0f} | {errs} |")
    out += ["", "Tracking (acquisition, EKF adjustment, Mahalanobis labelling, EKF tracking; multilevel model and "
            "innovation check on; 'paper' = 10-part model only, no check, no straight-limb priors):", "",
            "| recording | MPJPE strict, mm | swap-tolerant, mm | PCP % (swap-tol.) | head located | lost | "
            "ms / frame tracking (p95) | ms acquisition + adjustment | paper: strict / swap-tol. MPJPE, PCP % | "
            "computed silhouettes (the graph, offline): swap-tol. MPJPE, PCP %, head located |",
            "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        t, b, c = r["tracking"], r["paper"], r["computed"]
        out.append(f"| {r['recording']} | {t['mpjpe_mm']:.0f} | {t['mpjpe_swap_tolerant_mm']:.0f} | "
                   f"{t['pcp_mean_percent']:.0f} ({t['pcp_swap_tolerant_mean_percent']:.0f}) | "
                   f"{t['head_located_percent']:.0f} % | {t['lost_frames']} | {t['tracking_ms_median']:.1f} "
                   f"({t['tracking_ms_p95']:.1f}) | {t['initializing_ms_median']:.0f} | "
                   f"{b['mpjpe_mm']:.0f} / {b['mpjpe_swap_tolerant_mm']:.0f}, {b['pcp_mean_percent']:.0f} | "
                   f"{c['mpjpe_swap_tolerant_mm']:.0f}, {c['pcp_swap_tolerant_mean_percent']:.0f}, "
                   f"{c['head_located_percent']:.0f} % |")
    out += ["", "The default pipeline offline (computed silhouettes, each camera's person-model keypoints, the "
            "whole-body fit):", "",
            "| recording | swap-tolerant / strict MPJPE, mm | PCP % (swap-tol.) | head located | lost | "
            "ms / frame with the person in view: median (p99) |", "|---|---|---|---|---|---|"]
    for r in rows:
        d = r["default"]
        out.append(f"| {r['recording']} | {d['mpjpe_swap_tolerant_mm']:.0f} / {d['mpjpe_mm']:.0f} | "
                   f"{d['pcp_swap_tolerant_mean_percent']:.0f} | {d['head_located_percent']:.0f} % | "
                   f"{d['lost_frames']} | {d['ms_median']:.1f} ({d['ms_p99']:.0f}) |")
    return "\n".join(out)
