"""Figures of labelled voxels and the fitted model (like the paper's Figures 4 and 6); no ROS."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from voxpose_common.body import FULL_MODEL_PARTS, PART_COLOURS_RGB, SKELETON

PART_COLOURS = np.array(PART_COLOURS_RGB)
FIT_STYLE: dict[str, Any] = {"color": "black", "linestyle": "-", "lw": 2.0}  # the fitted skeleton
TRUTH_STYLE: dict[str, Any] = {"color": "#ff7f0e", "linestyle": "--", "lw": 1.8}  # the truth: orange, no part's


def label_colours(labels: np.ndarray) -> np.ndarray:
    out = np.full((len(labels), 3), 0.88)
    ok = labels < 10  # voxels are labelled to the 10 parts
    out[ok] = PART_COLOURS[labels[ok]]
    return out


def draw_labelled(ax, points: np.ndarray, labels: np.ndarray, view: tuple[int, int],
                  joints: dict[str, np.ndarray] | None = None, truth: dict[str, np.ndarray] | None = None,
                  voxel_size: float = 0.05) -> None:
    """One orthographic view (axes view = (horizontal, vertical) world axes) of the voxels."""
    from matplotlib.ticker import MaxNLocator

    h, v = view
    order = np.argsort(points[:, 3 - h - v])  # far voxels first
    ax.scatter(points[order, h], points[order, v], c=label_colours(labels[order]), s=(voxel_size * 160) ** 2 / 4,
               marker="s", linewidths=0)
    for js, style in ((joints, FIT_STYLE), (truth, TRUTH_STYLE)):  # the truth dashed on top
        if not js:
            continue
        for a, b in SKELETON:
            if a in js and b in js:
                ax.plot([js[a][h], js[b][h]], [js[a][v], js[b][v]], **style)
        p = np.array(list(js.values()))
        ax.plot(p[:, h], p[:, v], "o", color=style["color"], ms=3)
    ax.set_aspect("equal")
    ax.xaxis.set_major_locator(MaxNLocator(3))
    ax.tick_params(labelsize=8)
    ax.set_xlabel("xyz"[h] + " (m)")
    ax.set_ylabel("xyz"[v] + " (m)")


def labelled_voxels_figure(frames: list[dict], path: Path, title: str) -> None:
    """frames: dicts with points, labels, optional joints / truth and a caption; front and side views."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig, axes = plt.subplots(2, len(frames), figsize=(3.2 * len(frames), 7.5), squeeze=False)
    for k, f in enumerate(frames):
        for row, view in enumerate(((0, 2), (1, 2))):
            draw_labelled(axes[row, k], f["points"], f["labels"], view, f.get("joints"), f.get("truth"))
        axes[0, k].set_title(f.get("caption", ""), fontsize=9)
    handles: list[Any] = [Patch(color=PART_COLOURS[i], label=n) for i, n in enumerate(FULL_MODEL_PARTS)]
    handles.append(Patch(color=(0.88, 0.88, 0.88), label="unlabelled"))
    handles += [Line2D([], [], label="fitted model", **FIT_STYLE), Line2D([], [], label="ground truth", **TRUTH_STYLE)]
    fig.legend(handles=handles, loc="lower center", ncol=7, fontsize=9)
    fig.suptitle(title)
    fig.tight_layout(rect=(0, 0.06, 1, 0.97))
    fig.savefig(path, dpi=80)
    plt.close(fig)
