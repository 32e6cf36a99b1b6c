"""`voxpose bench generalization`: trackers on a fixed, seeded suite of sequences that
differ in motion (real clips blended with procedural poses), subject and camera rig.

Each sequence is rendered in memory (voxpose_sim.variation), carved at 50 mm over the benchmarks'
volume and tracked. Silhouettes "truth": the exact ones (the tracker alone); "computed": the graph's
stages without DDS: each camera's Horprasert model learned from 20 empty frames with fresh sensor
noise, the default clean-up, then carving; "jpeg": the same from JPEG q90 frames (training frames
too), with the parameters for compressed input. Methods, side by side on the same grids:

- `fit`: the whole-body fit (the node's `method: fit`) on the hull and the silhouettes it was carved
  from (the node's default `silhouettes: true`);
- `fit_hull`: the same on the hull alone (`silhouettes: false`);
- `ekf`: the node's `method: ekf` (the default);
- `paper`: the node's `method: paper` (the paper's tracker alone);
- `default`: what the graph runs by default: the whole-body fit on the hull, the silhouettes and each
  camera's person-model keypoints (BlazePose on each rendered image, frame after frame);
- `standing`: no tracker at all, a yardstick: a standing skeleton of average proportions, arms
  hanging, dropped into each frame's hull (feet on its floor, head at its top, turned to its
  widest horizontal axis).

The "dev" half is for tuning; the "check" half (other seeds, other clips) is run only to check.
"""

from __future__ import annotations

import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from voxpose_bench.segmentation import COMPRESSED_PARAMS, codec_round_trip
from voxpose_bench.tracker import frame_views
from voxpose_carving.carve import VoxelCarver
from voxpose_common.body import JOINT_NAMES, UNLABELLED
from voxpose_common.camera_models import make_camera
from voxpose_common.rig import STUDIO_VOLUME
from voxpose_eval.figures import draw_labelled
from voxpose_eval.metrics import evaluate_poses
from voxpose_segmentation import CleanupParams, HorprasertModel, PersonModel, clean_silhouette, keypoints_of
from voxpose_sim.body import PoseParams, Subject, skeleton
from voxpose_sim.studio import make_view, person_silhouette, render
from voxpose_sim.variation import layout_rig, placed, suite
from voxpose_tracker import LOST, NO_PERSON, Tracker, default_params, keypoints_from_msg, make_tracker, with_overrides

METHODS = ("default", "fit", "fit_hull", "ekf", "paper", "standing")
EMPTY_FRAMES = 20
# bench -> tracker method
TRACKER_METHOD = {"default": "fit", "fit": "fit", "fit_hull": "fit", "ekf": "ekf", "paper": "paper"}


def uses_views(method: str) -> bool:
    """Whether a bench method's tracker is given the frames' silhouettes (`fit`, `default` and
    their ablations)."""
    return method.split("+")[0] in ("fit", "default")


def uses_keypoints(method: str) -> bool:
    """Whether a bench method's tracker is given each camera's keypoints (`default`, its ablations)."""
    return method.split("+")[0] == "default"


def make_bench_tracker(method: str) -> Tracker:
    """The tracker of a bench method; "base+key=value+key=value" applies parameter overrides (an
    ablation: "fit+check_every=0")."""
    base, _, spec = method.partition("+")
    if base not in TRACKER_METHOD:
        raise ValueError(f"unknown method {method!r} (one of {', '.join(METHODS)})")
    params = default_params(TRACKER_METHOD[base])
    return make_tracker(TRACKER_METHOD[base], with_overrides(params, parse_overrides(spec, params)))


def parse_overrides(spec: str, params: dict) -> dict:
    """'key=value+key=value' as typed values of the parameters of that name."""
    out: dict = {}
    for item in filter(None, spec.split("+")):
        key, _, value = item.partition("=")
        current = next((getattr(o, key) for o in params.values() if hasattr(o, key)), None)
        if current is None:
            raise ValueError(f"no parameter {key!r} in {', '.join(params)}")
        out[key] = value.lower() in ("1", "true", "yes") if isinstance(current, bool) else type(current)(value)
    return out


# Ablation of the whole-body fit: what each of its parts gives (`bench generalization --ablation`).
ABLATION = {
    "fit": "the whole-body fit at its defaults",
    "fit_hull": "the hull alone (no silhouettes)",
    "fit+reacquire_every=0": "no periodic fresh whole-body fit",
    "fit+check_every=0": "no mirrored / limb-swapped alternatives",
    "fit+sigma_girth=0.25": "girth estimated at acquisition (radii x 1 +- 0.25)",
    "fit+girth_sigma_track=1e-6": "girth fixed while tracking too",
    "fit+inside_tol=0.7": "a looser hull tolerance (0.7 voxels)",
}


JPEG_QUALITY = 90


def sequence_frames(spec, silhouettes: str = "truth", voxel_size: float = 0.05,
                    keypoints: bool = False) -> tuple[object, list[dict]]:
    """(the placed spec, frames): per frame the stamp, the carved grid, whether the person is wholly
    in view, the true joints, the silhouettes used and (keypoints) each camera's person-model
    keypoints of its rendered image."""
    rig = layout_rig(spec.layout)
    spec, frames = placed(spec, [make_camera(c) for c in rig.cameras])
    rig = layout_rig(spec.layout)
    cams = [make_camera(c) for c in rig.cameras]
    carver = VoxelCarver(cams, *STUDIO_VOLUME, voxel_size=voxel_size)
    room_half = max(2.6, spec.layout.distance + 0.6)
    views = [make_view(c, room_half) for c in rig.cameras]
    rng = np.random.default_rng(spec.seed + 17)
    models = None
    codec = codec_round_trip("jpeg", JPEG_QUALITY) if silhouettes == "jpeg" else (lambda img: img)
    params = COMPRESSED_PARAMS if silhouettes == "jpeg" else None  # the settings for compressed input
    if silhouettes in ("computed", "jpeg"):
        models = []
        for v in views:
            empty = [codec(render(v, [], gain=1.0 + 0.01 * rng.standard_normal(),
                                  noise=rng.normal(0, 2.0, v.background.shape).astype(np.float32))[0])
                     for _ in range(EMPTY_FRAMES)]
            m = HorprasertModel(params)
            m.train(np.stack(empty))
            models.append(m)
    people = [PersonModel() for _ in rig.cameras] if keypoints else None  # one per camera: it tracks its crop
    out = []
    for f in frames:
        images: list[np.ndarray] = []
        if models is not None or people is not None:  # (computed silhouettes or keypoints: the images)
            images = [codec(render(v, f.caps, gain=1.0 + 0.01 * rng.standard_normal(),
                                   noise=rng.normal(0, 2.0, v.background.shape).astype(np.float32))[0])
                      for v in views]
        if models is None:
            sils = {c.name: person_silhouette(v, f.caps) for c, v in zip(rig.cameras, views, strict=True)}
        else:
            sils = {c.name: clean_silhouette(m.foreground(img), CleanupParams())
                    for c, m, img in zip(rig.cameras, models, images, strict=True)}
        kps = None if people is None else [keypoints_from_msg(keypoints_of(p.process(img, f.stamp_ns * 1e-9)))
                                           for p, img in zip(people, images, strict=True)]
        out.append({"stamp": f.stamp_ns, "grid": carver.carve(sils, coarse_to_fine=True), "person": f.present,
                    "joints": f.joints, "silhouettes": sils, "cameras": cams, "keypoints": kps})
    return spec, out


def standing_skeleton(points: np.ndarray, voxel_size: float) -> dict[str, np.ndarray]:
    """The yardstick: an average standing skeleton in the hull (feet on its floor, head at its top,
    its shoulders along the widest horizontal axis; arms hanging)."""
    top, floor = points[:, 2].max() + 0.5 * voxel_size, points[:, 2].min() - 0.5 * voxel_size
    height = float(np.clip(top - floor, 1.0, 2.2))
    xy = points[:, :2]
    centre = xy.mean(axis=0)
    w, v = np.linalg.eigh(np.cov((xy - centre).T) + 1e-9 * np.eye(2))
    lateral = v[:, int(np.argmax(w))]
    heading = float(np.arctan2(lateral[1], lateral[0])) - np.pi / 2  # body y (left) along the lateral axis
    j = skeleton(Subject(height=height), PoseParams(position=centre, heading=heading, shoulder_abd=(0.12, 0.12),
                                                     elbow=(0.1, 0.1), hip_abd=(0.05, 0.05), knee=(0.03, 0.03)))
    return {n: j[n] + np.array([0.0, 0.0, floor]) for n in JOINT_NAMES}


def longest_run(flags: list[bool]) -> int:
    best = cur = 0
    for f in flags:
        cur = cur + 1 if f else 0
        best = max(best, cur)
    return best


def track_sequence(frames: list[dict], method: str) -> dict:
    """One method over one sequence's frames: contract metrics over the frames with the person in
    view, the longest run of lost frames, ms per frame, and per-frame results for the figures."""
    tracker = None if method == "standing" else make_bench_tracker(method)
    preds, truths, hp, ht, ms, lost_flags, per_frame = [], [], [], [], [], [], []
    for f in frames:
        t0 = time.perf_counter()
        if tracker is None:
            pts = f["grid"].centres()
            joints = standing_skeleton(pts, f["grid"].voxel_size) if len(pts) >= 20 else {}
            state = 2 if joints else NO_PERSON
        else:
            views = frame_views(f, uses_keypoints(method)) if uses_views(method) else None
            r = tracker.process(f["grid"], f["stamp"] * 1e-9, views)
            joints, state = (r.joints if r.state != LOST else {}), r.state
        ms.append((time.perf_counter() - t0) * 1000)
        if not f["person"]:
            continue
        lost = state in (LOST, NO_PERSON) or not joints
        lost_flags.append(lost)
        truths.append(np.array([f["joints"][n] for n in JOINT_NAMES]))
        ht.append(f["joints"]["head"])
        preds.append(None if lost else np.array([joints.get(n, np.full(3, np.nan)) for n in JOINT_NAMES]))
        hp.append(None if lost else joints.get("head"))
        per_frame.append(joints)
    m = evaluate_poses(preds, truths, hp, ht)
    m["longest_lost_run"] = longest_run(lost_flags)
    m["ms_median"] = float(np.median(ms)) if ms else float("nan")
    m["ms_p95"] = float(np.percentile(ms, 95)) if ms else float("nan")
    m["ms_p99"] = float(np.percentile(ms, 99)) if ms else float("nan")
    m["ms_all"] = [float(x) for x in ms]
    m["ms_mean"] = float(np.mean(ms)) if ms else float("nan")
    m["per_frame_joints"] = per_frame
    return m


def run_sequence(args: tuple) -> dict:
    """Render, carve and track one sequence with every method (a worker's job)."""
    spec, silhouettes, methods = args
    t0 = time.perf_counter()
    placed_spec, frames = sequence_frames(spec, silhouettes, keypoints=any(uses_keypoints(m) for m in methods))
    render_s = time.perf_counter() - t0
    row = {"spec": placed_spec, "frames": sum(f["person"] for f in frames), "render_s": render_s, "methods": {}}
    for method in methods:
        row["methods"][method] = track_sequence(frames, method)
    row["worst_frame"] = {}
    keep = [f for f in frames if f["person"]]
    for method, m in row["methods"].items():
        e = m["mpjpe_swap_tolerant_per_frame_mm"]
        row["worst_frame"][method] = None
        if e:
            valid = [i for i, j in enumerate(m["per_frame_joints"]) if j]
            k = valid[int(np.nanargmax(e))] if len(valid) == len(e) else None
            if k is not None:
                g = keep[k]["grid"]
                row["worst_frame"][method] = {"points": g.centres(), "joints": m["per_frame_joints"][k],
                                              "truth": keep[k]["joints"], "voxel_size": g.voxel_size, "index": k}
        m.pop("per_frame_joints")
    return row


def run(half: str = "dev", n: int = 30, silhouettes: str = "truth", methods=METHODS, workers: int = 2,
        progress: bool = True, only: list[str] | None = None) -> list[dict]:

    specs = [s for s in suite(half, n) if not only or s.name in only]
    jobs = [(s, silhouettes, tuple(methods)) for s in specs]
    rows = []
    t0 = time.monotonic()
    if workers > 1:
        import multiprocessing as mp

        with mp.get_context("fork").Pool(workers) as pool:
            for k, row in enumerate(pool.imap(run_sequence, jobs)):
                rows.append(row)
                _progress(progress, k, len(jobs), row, t0)
    else:
        for k, job in enumerate(jobs):
            rows.append(run_sequence(job))
            _progress(progress, k, len(jobs), rows[-1], t0)
    return rows


def _progress(on: bool, k: int, total: int, row: dict, t0: float) -> None:
    if not on:
        return
    m = row["methods"]
    first = next(iter(m))
    sys.stderr.write(f"[bench generalization] {k + 1}/{total} {row['spec'].name}: {first} "
                     f"{m[first]['mpjpe_swap_tolerant_mm']:.0f} mm ({time.monotonic() - t0:.0f} s)\n")
    sys.stderr.flush()


def distribution(values: list[float]) -> tuple[float, float, float]:
    v = np.array([x if np.isfinite(x) else np.inf for x in values], float)
    if not len(v):
        return (float("nan"),) * 3
    return float(np.median(v)), float(np.percentile(v, 90, method="higher")), float(np.max(v))


def summary(rows: list[dict], method: str) -> dict:
    ms = [r["methods"][method] for r in rows]
    return {
        "swap": distribution([m["mpjpe_swap_tolerant_mm"] for m in ms]),
        "strict": distribution([m["mpjpe_mm"] for m in ms]),
        "strict_minus_swap": distribution([m["mpjpe_mm"] - m["mpjpe_swap_tolerant_mm"] for m in ms]),
        "pcp": tuple(float(x) for x in np.percentile([m["pcp_swap_tolerant_mean_percent"] for m in ms], [50, 10, 0])),
        "head": tuple(float(x) for x in np.percentile([m["head_located_percent"] for m in ms], [50, 10, 0])),
        "head_pooled": float(np.sum([m["head_located_percent"] * m["frames"] for m in ms]) /
                             max(np.sum([m["frames"] for m in ms]), 1)),
        "longest_lost": int(max(m["longest_lost_run"] for m in ms)),
        "lost_frames": int(sum(m["lost_frames"] for m in ms)),
        "ms_median": float(np.median([m["ms_median"] for m in ms])),
        "ms_p95": float(np.max([m["ms_p95"] for m in ms])),
        "ms_p99_pooled": float(np.percentile(np.concatenate([m.get("ms_all", [np.nan]) for m in ms]), 99)),
    }


def format_rows(rows: list[dict], methods=METHODS, title: str = "") -> str:
    out = [title, ""] if title else []
    out += ["| sequence | clip | poses | subject | rig | Hz | frames | " +
            " | ".join(f"{m}: swap / strict mm, PCP, head, lost (run)" for m in methods) + " |",
            "|---" * (7 + len(methods)) + "|"]
    for r in rows:
        s = r["spec"]
        lay = s.layout
        clip = s.clip.replace("dataset-2_", "").replace("_001.bvh", "").replace(".bvh", "")
        cells = []
        for m in methods:
            x = r["methods"][m]
            cells.append(f"{x['mpjpe_swap_tolerant_mm']:.0f} / {x['mpjpe_mm']:.0f}, "
                         f"{x['pcp_swap_tolerant_mean_percent']:.0f} %, {x['head_located_percent']:.0f} %, "
                         f"{x['lost_frames']} ({x['longest_lost_run']})")
        out.append(f"| {s.name} | {clip} | {', '.join(s.tags) or '-'} | {s.subject.height:.2f} m | "
                   f"{lay.cameras} {lay.kind}, {lay.distance:.1f} m, h {lay.height:.1f}, k1 {lay.kappa1:.0f} | "
                   f"{s.rate_hz:.0f} | {r['frames']} | " + " | ".join(cells) + " |")
    out += ["", "| method | swap-tolerant MPJPE median / p90 / worst, mm | strict median / p90 / worst | "
            "strict - swap median / p90 / worst | PCP median / p10 / worst, % | head located median / p10 / "
            "worst (pooled), % | lost frames (longest run) | ms / frame median (worst p95) |",
            "|---|---|---|---|---|---|---|---|"]
    for m in methods:
        d = summary(rows, m)
        f3 = lambda t: " / ".join(f"{x:.0f}" for x in t)  # noqa: E731
        out.append(f"| {m} | {f3(d['swap'])} | {f3(d['strict'])} | {f3(d['strict_minus_swap'])} | {f3(d['pcp'])} | "
                   f"{f3(d['head'])} ({d['head_pooled']:.1f}) | {d['lost_frames']} ({d['longest_lost']}) | "
                   f"{d['ms_median']:.1f} ({d['ms_p95']:.0f}) |")
    return "\n".join(out)


def worst_figure(rows: list[dict], method: str, path: Path, k: int = 3) -> None:
    """The k worst sequences of a method: voxels with the fitted model and the truth at each one's
    worst frame (front and side), and the error over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    worst = sorted(rows, key=lambda r: -np.nan_to_num(r["methods"][method]["mpjpe_swap_tolerant_mm"], nan=1e9))[:k]
    fig, axes = plt.subplots(3, len(worst), figsize=(4.2 * len(worst), 11), squeeze=False)
    for c, r in enumerate(worst):
        m = r["methods"][method]
        wf = r["worst_frame"].get(method)
        if wf is not None:
            labels = np.full(len(wf["points"]), UNLABELLED, np.uint8)
            for row, view in enumerate(((0, 2), (1, 2))):
                draw_labelled(axes[row, c], wf["points"], labels, view, wf["joints"], wf["truth"], wf["voxel_size"])
            axes[0, c].set_title(f"{r['spec'].name} ({', '.join(r['spec'].tags) or r['spec'].clip[:24]})\n"
                                 f"worst frame {wf['index']}: model solid, truth dotted", fontsize=9)
        ax = axes[2, c]
        ax.plot(m["mpjpe_swap_tolerant_per_frame_mm"], label="swap-tolerant", lw=2.2, alpha=0.6)
        ax.plot(m["mpjpe_per_frame_mm"], "--", label="strict", lw=1.0)
        ax.set_xlabel("frame (person in view)")
        ax.set_ylabel("MPJPE (mm)")
        ax.set_title(f"{method}: {m['mpjpe_swap_tolerant_mm']:.0f} mm swap-tolerant, {m['mpjpe_mm']:.0f} strict",
                     fontsize=9)
        ax.legend(fontsize=8)
    fig.suptitle(f"bench generalization: the {len(worst)} worst sequences of '{method}'")
    fig.tight_layout()
    fig.savefig(path, dpi=80)
    plt.close(fig)


def strip_for_json(rows: list[dict], methods) -> list[dict]:
    out = []
    for r in rows:
        s = r["spec"]
        out.append({"sequence": s.name, "spec": dataclasses.asdict(s), "frames": r["frames"],
                    "methods": {m: {k: v for k, v in r["methods"][m].items() if not k.endswith("per_frame_mm")}
                                for m in methods}})
    return out
