"""BlazePose's decoding without the models: SSD anchors, box and keypoint decoding, weighted
non-max suppression, the rotated crop and its inverse, the mask back in the image, the heatmap
refinement (against a plain loop) and the One Euro filter (against its formulas)."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from voxpose_segmentation.pose_detection import NUM_BOXES, decode, ssd_anchors, weighted_nms
from voxpose_segmentation.pose_landmarks import (
    HEATMAP_KERNEL,
    HEATMAP_SIZE,
    INPUT_SIZE,
    mask_to_silhouette,
    refine_from_heatmaps,
)
from voxpose_segmentation.pose_roi import (
    ROI_SCALE,
    Roi,
    crop_to_image_points,
    image_to_crop,
    roi_from_alignment,
)
from voxpose_segmentation.roi_filter import OneEuroFilter, smoothing_factor


def test_anchors_are_the_cell_centres_of_the_three_strides() -> None:
    a = ssd_anchors()
    assert a.shape == (NUM_BOXES, 2)
    # stride 8: 28x28 cells, 2 anchors each; stride 16: 14x14 x 2; stride 32 (3 layers): 7x7 x 6
    assert np.allclose(a[0], [0.5 / 28, 0.5 / 28]) and np.allclose(a[1], a[0]) and np.allclose(a[2], [1.5 / 28, 0.5 / 28])
    assert np.allclose(a[2 * 28], [0.5 / 28, 1.5 / 28])  # the next row
    assert np.allclose(a[1568], [0.5 / 14, 0.5 / 14]) and np.allclose(a[1568 + 392], [0.5 / 7, 0.5 / 7])
    assert np.allclose(a[1568 + 392:1568 + 392 + 6], [0.5 / 7, 0.5 / 7])
    assert np.allclose(a[-1], [6.5 / 7, 6.5 / 7])


def test_decoding_offsets_boxes_and_keypoints_from_their_anchor() -> None:
    anchors = ssd_anchors()
    raw = np.zeros((NUM_BOXES, 12))
    scores = np.full(NUM_BOXES, -10.0)
    i = 1568 + 2 * (14 * 3 + 5)  # stride 16, row 3, column 5
    raw[i, :4] = [11.2, -22.4, 44.8, 89.6]  # x, y offsets and w, h, in pixels of the 224 input
    raw[i, 4:] = [2.24, 4.48, -2.24, 0, 0, 0, 0, 0]
    scores[i] = 2.0
    s, boxes, kps = decode(raw, scores, anchors, 0.5)
    assert s.shape == (1,) and s[0] == pytest.approx(1 / (1 + math.exp(-2.0)))
    cx, cy = anchors[i] + [0.05, -0.1]
    assert np.allclose(boxes[0], [cx - 0.1, cy - 0.2, cx + 0.1, cy + 0.2])
    assert np.allclose(kps[0, 0], anchors[i] + [0.01, 0.02]) and np.allclose(kps[0, 1], anchors[i] + [-0.01, 0])
    assert decode(raw, scores, anchors, 0.9)[0].size == 0  # below the score threshold


def test_weighted_nms_averages_overlapping_boxes_by_score() -> None:
    scores = np.array([0.6, 0.9, 0.8])
    boxes = np.array([[0.10, 0.10, 0.30, 0.30], [0.12, 0.10, 0.32, 0.30], [0.60, 0.60, 0.80, 0.80]])
    kps = np.array([np.full((4, 2), 0.2), np.full((4, 2), 0.4), np.full((4, 2), 0.7)])
    out = weighted_nms(scores, boxes, kps, 0.3)
    assert [round(o[0], 3) for o in out] == [0.9, 0.8]  # best first, the best one's score
    w = np.array([0.9, 0.6])
    assert np.allclose(out[0][1], (w[:, None] * boxes[[1, 0]]).sum(0) / w.sum())
    assert np.allclose(out[0][2], (0.9 * 0.4 + 0.6 * 0.2) / 1.5)
    assert np.allclose(out[1][1], boxes[2]) and np.allclose(out[1][2], 0.7)


@pytest.mark.parametrize("angle_deg", [0.0, 90.0, -35.0, 160.0])
def test_the_crop_turns_the_body_upright(angle_deg: float) -> None:
    """The scale point lands straight above the centre in the crop, whatever the body's direction."""
    centre = np.array([400.0, 900.0])
    up = np.array([math.sin(math.radians(angle_deg)), -math.cos(math.radians(angle_deg))])  # image y is down
    roi = roi_from_alignment(centre, centre + 300 * up)
    assert roi.width == roi.height == pytest.approx(2 * 300 * ROI_SCALE)
    M = image_to_crop(roi, INPUT_SIZE)
    crop_pts = np.c_[np.array([centre, centre + 300 * up]), np.ones(2)] @ M.T
    s = INPUT_SIZE
    assert np.allclose(crop_pts[0], [s / 2, s / 2])
    assert np.allclose(crop_pts[1], [s / 2, s / 2 - s * 300 / roi.width])
    pts = np.array([[10.0, 20.0], [200.0, 31.0], [128.0, 128.0]])
    back = crop_to_image_points(pts, roi, s)
    assert np.allclose(np.c_[back, np.ones(3)] @ M.T, pts)


def test_the_crop_samples_the_image_where_the_roi_is() -> None:
    """A marker drawn at an image point appears in the warped crop where image_to_crop sends it."""
    img = np.zeros((1920, 1080, 3), np.uint8)
    roi = Roi(500.0, 1000.0, 900.0, 900.0, math.radians(25))
    marker = np.array([650.0, 800.0])
    cv2.circle(img, (int(marker[0]), int(marker[1])), 12, (255, 255, 255), -1)
    crop = cv2.warpAffine(img, image_to_crop(roi, INPUT_SIZE), (INPUT_SIZE, INPUT_SIZE))
    ys, xs = np.nonzero(crop[:, :, 0] > 128)
    expect = image_to_crop(roi, INPUT_SIZE) @ [*marker, 1.0]
    assert np.hypot(xs.mean() - expect[0], ys.mean() - expect[1]) < 1.0


def test_the_mask_goes_back_to_the_rotated_square() -> None:
    roi = Roi(540.0, 900.0, 600.0, 600.0, math.radians(30))
    mask = np.zeros((INPUT_SIZE, INPUT_SIZE), np.float32)
    mask[64:192, 64:192] = 0.9  # the crop's central half
    sil = mask_to_silhouette(mask, roi, 1080, 1920, 0.5)
    assert sil.dtype == np.uint8 and set(np.unique(sil)) == {0, 255}
    corners = crop_to_image_points(np.array([[64.0, 64], [192, 64], [192, 192], [64, 192]]), roi, INPUT_SIZE)
    truth = np.zeros_like(sil)
    cv2.fillPoly(truth, [np.round(corners).astype(np.int32)], 255)
    a, b = sil > 0, truth > 0
    assert (a & b).sum() / (a | b).sum() > 0.98
    assert not mask_to_silhouette(mask, roi, 1080, 1920, 0.95).any()  # all below the threshold
    assert not mask_to_silhouette(mask, Roi(-5000.0, -5000.0, 100.0, 100.0, 0.0), 1080, 1920, 0.5).any()


def _refine_loop(xy: np.ndarray, hm: np.ndarray) -> np.ndarray:
    """RefineLandmarksFromHeatmapCalculator written as its C++ loop."""
    out = xy.copy()
    half = (HEATMAP_KERNEL - 1) // 2
    for k in range(xy.shape[0]):
        col, row = int(xy[k, 0] * HEATMAP_SIZE), int(xy[k, 1] * HEATMAP_SIZE)
        if not (0 <= col < HEATMAP_SIZE and 0 <= row < HEATMAP_SIZE):
            continue
        total = wc = wr = best = 0.0
        for r in range(max(0, row - half), min(HEATMAP_SIZE, row + half + 1)):
            for c in range(max(0, col - half), min(HEATMAP_SIZE, col + half + 1)):
                conf = 1 / (1 + math.exp(-hm[r, c, k]))
                total, wc, wr, best = total + conf, wc + c * conf, wr + r * conf, max(best, conf)
        if best >= 0.5 and total > 0:
            out[k] = [wc / HEATMAP_SIZE / total, wr / HEATMAP_SIZE / total]
    return out


def test_heatmap_refinement_matches_the_calculators_loop() -> None:
    rng = np.random.default_rng(3)
    n = 8
    hm = rng.normal(-6, 1, (HEATMAP_SIZE, HEATMAP_SIZE, n)).astype(np.float32)
    peaks = [(10, 12), (40, 50), (0, 1), (63, 63), (30, 30), (5, 60), (33, 2), (20, 20)]
    yy, xx = np.mgrid[:HEATMAP_SIZE, :HEATMAP_SIZE]
    for k, (r, c) in enumerate(peaks[:6]):  # the last two stay below 0.5: not refined
        hm[:, :, k] += 9 * np.exp(-((yy - r) ** 2 + (xx - c) ** 2) / 4.0)
    xy = np.array([[(c + 1.7) / HEATMAP_SIZE, (r - 1.2) / HEATMAP_SIZE] for r, c in peaks])
    xy[5] = [1.2, 0.5]  # off the heatmap: kept
    got = refine_from_heatmaps(xy, hm)
    assert np.allclose(got, _refine_loop(xy, hm), atol=1e-9)
    assert np.abs(got[1] * HEATMAP_SIZE - [50, 40]).max() < 0.3  # pulled onto the peak
    assert np.array_equal(got[6:], xy[6:]) and np.array_equal(got[5], xy[5])


def test_one_euro_filter_follows_its_formulas() -> None:
    f = OneEuroFilter(min_cutoff=0.5, beta=2.0, derivate_cutoff=1.0)
    assert np.allclose(f.apply(0.0, np.array([1.0, 5.0])), [1.0, 5.0])  # the first value passes
    out = f.apply(0.1, np.array([2.0, 5.0]), value_scale=0.5)
    freq = 10.0
    # the speed's low pass started at 0 (no speed on the first value), then sees (2 - 1) * 0.5 * freq
    dx = smoothing_factor(1.0, freq) * (2.0 - 1.0) * 0.5 * freq
    a = smoothing_factor(0.5 + 2.0 * dx, freq)
    assert out[0] == pytest.approx(a * 2.0 + (1 - a) * 1.0) and out[1] == pytest.approx(5.0)
    assert np.allclose(f.apply(0.1, np.array([7.0, 7.0])), [7.0, 7.0])  # a repeated time: as it is
    f.reset()
    assert np.allclose(f.apply(0.2, np.array([3.0, 4.0])), [3.0, 4.0])
