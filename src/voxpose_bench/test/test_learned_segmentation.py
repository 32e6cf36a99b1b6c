"""The learned segmentation (MediaPipe's selfie model through OpenCV DNN): it finds the studio's
person without any empty frame, against the recording's true silhouettes."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from voxpose_bench.segmentation import read_camera_streams
from voxpose_segmentation import LearnedSegmenter, default_model_path

BAG = Path(__file__).resolve().parents[3] / "bags" / "slow"


def test_the_model_is_installed_by_setup() -> None:
    assert default_model_path().is_file(), "voxpose setup fetches it (ros2_ws/tools/fetch_models.py)"


def test_learned_segmentation_finds_the_person_without_training() -> None:
    seg = LearnedSegmenter()
    tp = fp = fn = 0
    empty_fg = []
    for cam in read_camera_streams(BAG).values():
        empty_fg.append(seg.foreground(cam["image"][0]).mean())  # the empty room: almost nothing
        for img, truth in zip(cam["image"][20::8], cam["truth"][20::8], strict=True):
            m, t = seg.foreground(img), truth > 0
            tp += np.count_nonzero(m & t)
            fp += np.count_nonzero(m & ~t)
            fn += np.count_nonzero(~m & t)
    f1 = 2 * tp / (2 * tp + fp + fn)
    assert f1 > 0.75, f1  # measured 0.81 (recall 0.93, precision 0.72)
    assert max(empty_fg) < 0.01, empty_fg
