"""Carving speed, side by side in one run: lookup-table carving (dense and coarse-to-fine) against
the brute-force reference, at 50 mm and 20 mm voxels, 4 cameras at 320x240, on one core."""

from __future__ import annotations

import time

import numpy as np

from voxpose_carving.carve import VoxelCarver, brute_force_carve
from voxpose_common.bag_io import read_topics
from voxpose_common.camera_models import make_camera
from voxpose_common.image_conversions import image_to_array
from voxpose_common.rig import STUDIO_VOLUME, load_rig
from voxpose_eval.metrics import voxel_iou
from voxpose_sim.body import Subject, capsules, skeleton
from voxpose_sim.motion import MOTIONS
from voxpose_sim.record import spec_from_rig, truth_occupancy
from voxpose_sim.studio import default_rig, make_view, render


def _median_rate(fn, min_time: float = 1.0, min_runs: int = 5) -> tuple[float, float]:
    """(median ms per call, calls per second from the median), repeating for at least min_time."""
    times: list[float] = []
    t_end = time.perf_counter() + min_time
    while len(times) < min_runs or time.perf_counter() < t_end:
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    med = float(np.median(times))
    return med * 1e3, 1.0 / med


def run(frames: int = 8) -> list[dict]:
    rig = default_rig()
    cams = [make_camera(c) for c in rig.cameras]
    views = [make_view(c) for c in rig.cameras]
    subject = Subject()
    sets = []
    for k in range(frames):
        caps = capsules(subject, skeleton(subject, MOTIONS["arms"](1.0 + 0.4 * k)))
        sets.append({c.name: render(v, caps)[1] for c, v in zip(rig.cameras, views, strict=True)})
    rows = []
    for vs in (0.05, 0.02):
        t0 = time.perf_counter()
        carver = VoxelCarver(cams, *STUDIO_VOLUME, voxel_size=vs)
        build_s = time.perf_counter() - t0
        it = iter(range(10**9))

        def dense(c=carver, it=it):
            return c.carve(sets[next(it) % frames])

        def c2f(c=carver, it=it):
            return c.carve(sets[next(it) % frames], coarse_to_fine=True)

        def brute(c=carver, it=it):
            return brute_force_carve(cams, sets[next(it) % frames], c.voxel_centres())

        for name, fn in (("lookup table", dense), ("lookup table, coarse-to-fine", c2f),
                         ("brute force (full model, room)", brute)):
            ms, rate = _median_rate(fn, min_time=1.0 if "brute" not in name else 0.5, min_runs=3)
            rows.append({"voxel_mm": int(round(vs * 1000)), "method": name, "ms_per_set": ms, "sets_per_s": rate,
                         "build_s": build_s, "grid": "x".join(map(str, carver.shape))})
    return rows


def format_rows(rows: list[dict]) -> str:
    out = ["| voxel | method | ms / frame set | frame sets / s |", "|---|---|---|---|"]
    for r in rows:
        out.append(f"| {r['voxel_mm']} mm | {r['method']} | {r['ms_per_set']:.3f} | {r['sets_per_s']:.0f} |")
    return "\n".join(out)


if __name__ == "__main__":
    print(format_rows(run()))


def accuracy(bags_dir: str = "bags", voxel_size: float = 0.05) -> list[dict]:
    """Voxel IoU of carving the ground-truth silhouettes against the studio's true occupancy."""
    from pathlib import Path

    rows = []
    for bag in sorted(p for p in Path(bags_dir).iterdir() if (p / "rig.yaml").exists()):
        rig = load_rig(bag / "rig.yaml")
        spec = spec_from_rig(rig)
        carver = VoxelCarver([make_camera(c) for c in rig.cameras], *STUDIO_VOLUME, voxel_size=voxel_size)
        truth = read_topics(bag, lambda t: t.endswith("/silhouette_truth"))
        stamps = sorted(set.intersection(*[set(v) for v in truth.values()]))
        ious = []
        for t in stamps:
            sils = {c.name: image_to_array(truth[f"/{c.name}/silhouette_truth"][t], ("mono8",)) for c in rig.cameras}
            if not all(s.any() for s in sils.values()):
                continue
            g = carver.carve(sils)
            ious.append(voxel_iou(g.occupancy, truth_occupancy(spec, t, g.origin, g.shape, g.voxel_size)))
        rows.append({"recording": bag.name, "frames": len(ious), "iou_mean": float(np.mean(ious)),
                     "iou_min": float(np.min(ious))})
    return rows


def format_accuracy(rows: list[dict]) -> str:
    out = ["| recording | frames | voxel IoU mean | min |", "|---|---|---|---|"]
    out += [f"| {r['recording']} | {r['frames']} | {r['iou_mean']:.3f} | {r['iou_min']:.3f} |" for r in rows]
    return "\n".join(out)
