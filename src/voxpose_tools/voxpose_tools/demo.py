"""`voxpose demo`: the main job on the bundled default recording, with a summary and a report."""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from voxpose_common.image_conversions import image_to_array
from voxpose_tools.process import ProcessError, run_process


def repo_root() -> Path:
    import os

    if os.environ.get("VOXPOSE_ROOT"):
        return Path(os.environ["VOXPOSE_ROOT"])
    return Path.cwd()


def silhouette_figure(pred_bag: Path, truth_bag: Path, path: Path) -> None:
    """Camera image, ground-truth and computed silhouette of every camera at the middle person frame."""
    import cv2

    from voxpose_sim.evaluate import read_topics

    truth = read_topics(truth_bag, lambda t: t.endswith("/image_raw") or t.endswith("/silhouette_truth"))
    pred = read_topics(pred_bag, lambda t: t.endswith("/silhouette"))
    cams = sorted({t.strip("/").split("/")[0] for t in truth if t.endswith("/image_raw")})
    common = sorted(set.intersection(*[set(pred.get(f"/{c}/silhouette", {})) for c in cams])) if pred else []
    cols = []
    for c in cams:
        imgs = truth[f"/{c}/image_raw"]
        t = common[len(common) // 2] if common else sorted(imgs)[-1]
        img = image_to_array(imgs[t])
        gt = image_to_array(truth[f"/{c}/silhouette_truth"][t], ("mono8",))
        sil = image_to_array(pred[f"/{c}/silhouette"][t], ("mono8",)) if common else np.zeros_like(gt)
        # computed silhouette in white, truth-only pixels in red, extra pixels in blue
        over = np.zeros(img.shape, np.uint8)
        over[(sil > 0) & (gt > 0)] = 255
        over[(sil == 0) & (gt > 0)] = (255, 0, 0)
        over[(sil > 0) & (gt == 0)] = (0, 120, 255)
        cols.append(np.vstack([img, over]))
    cv2.imwrite(str(path), np.hstack(cols)[:, :, ::-1])


def voxel_figure(pred_bag: Path, path: Path) -> None:
    """The carved voxels (the 3D silhouette) of three frames, coloured by label when labelled."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from voxpose_common.voxel_conversions import msg_to_grid
    from voxpose_sim.evaluate import read_topics

    grids = read_topics(pred_bag, lambda t: t == "/voxpose/voxels").get("/voxpose/voxels", {})
    stamps = [t for t, m in sorted(grids.items()) if m.occupied_count > 0]
    fig = plt.figure(figsize=(12, 4.5))
    for i, t in enumerate([stamps[0], stamps[len(stamps) // 2], stamps[-1]] if stamps else []):
        g = msg_to_grid(grids[t])
        c = g.centres()
        ax = fig.add_subplot(1, 3, i + 1, projection="3d")
        colour = g.labels if g.labels is not None else c[:, 2]
        ax.scatter(c[:, 0], c[:, 1], c[:, 2], c=colour, cmap="tab10" if g.labels is not None else "viridis",
                   s=6, marker="s", depthshade=True)
        ax.set_title(f"t = {(t - stamps[0]) / 1e9:.2f} s, {len(c)} voxels")
        ax.set_xlabel("x (m)")
        ax.set_ylabel("y (m)")
        ax.set_zlabel("z (m)")
        lo, hi = c.min(axis=0), c.max(axis=0)
        mid, r = (lo + hi) / 2, max(hi - lo) / 2 + 0.05
        ax.set_xlim(mid[0] - r, mid[0] + r)
        ax.set_ylim(mid[1] - r, mid[1] + r)
        ax.set_zlim(max(0, mid[2] - r), mid[2] + r)
    fig.suptitle("Voxel reconstruction (3D silhouette)")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def main_demo(args) -> int:
    from voxpose_sim.evaluate import evaluate, format_table, plot_errors
    from voxpose_sim.recordings import DEFAULT

    root = repo_root()
    bag = Path(args.bag) if args.bag else root / "bags" / DEFAULT
    report = Path(args.out) if args.out else root / "out" / time.strftime("demo-%Y%m%d-%H%M%S")
    rig = bag / "rig.yaml"
    print(f"voxpose demo: {bag.name} -> {report}")
    t0 = time.monotonic()
    try:
        counts = run_process(bag, rig, report / "outputs", rate=args.rate, log_dir=report / "logs")
    except ProcessError as exc:
        print(f"voxpose demo: error: {exc}", file=sys.stderr)
        return 2
    wall = time.monotonic() - t0
    result = evaluate(report / "outputs", bag)
    (report / "eval.json").write_text(json.dumps(result, indent=1, default=float))
    plot_errors(result, report / "error_over_time.png")
    silhouette_figure(report / "outputs", bag, report / "silhouettes.png")
    voxel_figure(report / "outputs", report / "voxels.png")
    print("\nrecorded topics:")
    for topic, n in sorted(counts.items()):
        print(f"  {topic:32s} {n:5d}")
    print(f"\nresults ({wall:.1f} s through the DDS graph):")
    print(format_table(result))
    print(f"  pose states                 {result['states']}  (0 no person, 1 initializing, 2 tracking, 3 lost)")
    print(f"\nreport: {report} (eval.json, error_over_time.png, silhouettes.png, voxels.png, logs/)")
    return 0
