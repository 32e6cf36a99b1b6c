"""Pixel classes on synthetic pixels with known brightness and chromaticity distortion, the
automatic thresholds, mono8, persistence, and F1 on a short studio recording."""

from __future__ import annotations

import numpy as np
import pytest

from voxpose_segmentation.cleanup import CleanupParams, clean_silhouette
from voxpose_segmentation.horprasert import (
    BACKGROUND,
    FOREGROUND,
    HIGHLIGHT,
    SHADOW,
    HorprasertModel,
    HorprasertParams,
)

MU = np.array([120.0, 100.0, 80.0])
SIGMA = 2.0


def _model(channels: int = 3, n: int = 60, seed: int = 0) -> HorprasertModel:
    rng = np.random.default_rng(seed)
    mu = MU if channels == 3 else MU[:1]
    frames = np.clip(np.round(mu + rng.normal(0, SIGMA, (n, 16, 16, channels))), 0, 255).astype(np.uint8)
    m = HorprasertModel(HorprasertParams(sigma_floor=0.5))
    m.train(frames if channels == 3 else frames[..., 0])
    return m


def _pixel(alpha: float, cd_dir: np.ndarray | None = None, cd_sigma: float = 0.0) -> np.ndarray:
    """A colour alpha * mu, moved by cd_sigma standard deviations orthogonally to mu."""
    c = alpha * MU
    if cd_dir is not None:
        d = cd_dir - (cd_dir @ MU) / (MU @ MU) * MU
        c = c + cd_sigma * SIGMA * d / np.linalg.norm(d)
    return np.clip(np.round(c), 0, 255)


@pytest.mark.parametrize(("alpha", "cd", "expected"), [
    (1.0, 0.0, BACKGROUND),
    (0.6, 0.0, SHADOW),  # darker, same chromaticity
    (1.25, 0.0, HIGHLIGHT),  # brighter, same chromaticity
    (1.0, 40.0, FOREGROUND),  # same brightness, other chromaticity
    (0.6, 40.0, FOREGROUND),
    (0.2, 0.0, FOREGROUND),  # far darker than any shadow: a dark object
])
def test_each_class_on_synthetic_pixels(alpha, cd, expected) -> None:
    m = _model()
    img = np.tile(_pixel(alpha, np.array([0.0, 1.0, 0.0]), cd), (16, 16, 1)).astype(np.uint8)
    classes = m.classify(img)
    assert np.mean(classes == expected) > 0.98
    assert np.array_equal(m.foreground(img), classes == FOREGROUND)


def test_shadow_cd_factor_loosens_the_chromaticity_test_for_darker_pixels_only() -> None:
    """A shadow whose chromaticity a codec moved by a little (1.5 x the threshold): foreground for
    Horprasert's test, shadow with shadow_cd_factor 2; the same move on a pixel brighter than the
    background, and a large one on a darker pixel, stay foreground."""
    m = _model()
    tau = m.tau_cd * float(np.median(m.b))  # the chromaticity threshold in sigmas
    loose = _model()
    loose.p = HorprasertParams(sigma_floor=0.5, shadow_cd_factor=2.0)
    loose._thresholds()

    def share_fg(model, alpha, cd):
        img = np.tile(_pixel(alpha, np.array([0.0, 1.0, 0.0]), cd), (16, 16, 1)).astype(np.uint8)
        assert np.array_equal(model.foreground(img), model.classify(img) == FOREGROUND)
        return float(np.mean(model.foreground(img)))

    assert share_fg(m, 0.6, 1.5 * tau) > 0.9
    assert share_fg(loose, 0.6, 1.5 * tau) < 0.1
    assert share_fg(loose, 1.15, 1.5 * tau) > 0.9
    assert share_fg(loose, 0.6, 3.0 * tau) > 0.9


def test_distortions_against_the_definitions() -> None:
    m = _model()
    img = np.random.default_rng(1).integers(0, 255, (16, 16, 3)).astype(np.float32)
    alpha, cd2 = m._frame_distortions(img.astype(np.uint8))
    obs, mu, s = img.astype(np.uint8).astype(float), m.mu, m.sigma
    ref_alpha = np.sum(obs * mu / s**2, -1) / np.sum((mu / s) ** 2, -1)
    ref_cd = np.sqrt(np.sum(((obs - ref_alpha[..., None] * mu) / s) ** 2, -1))
    np.testing.assert_allclose(alpha, ref_alpha, rtol=1e-4)
    np.testing.assert_allclose(np.sqrt(np.maximum(cd2, 0)), ref_cd, rtol=1e-3, atol=1e-2)


def test_thresholds_keep_the_detection_rate_on_fresh_background() -> None:
    m = _model(n=100)
    rng = np.random.default_rng(7)
    fresh = np.clip(np.round(MU + rng.normal(0, SIGMA, (50, 16, 16, 3))), 0, 255).astype(np.uint8)
    rate = np.mean([np.mean(m.classify(f) == BACKGROUND) for f in fresh])
    assert rate > 0.99


def test_mono8_fallback() -> None:
    m = _model(channels=1)
    assert m.classify(np.full((16, 16), 120, np.uint8)).mean() < 0.05  # background
    assert np.all(m.classify(np.full((16, 16), 72, np.uint8)) == SHADOW)
    assert np.all(m.classify(np.full((16, 16), 150, np.uint8)) == HIGHLIGHT)
    assert np.all(m.classify(np.full((16, 16), 30, np.uint8)) == FOREGROUND)
    assert np.all(m.classify(np.full((16, 16), 250, np.uint8)) == FOREGROUND)


def test_save_load_and_size_check(tmp_path) -> None:
    m = _model()
    img = np.tile(_pixel(0.6), (16, 16, 1)).astype(np.uint8)
    m.save(tmp_path / "bg.npz")
    m2 = HorprasertModel.load(tmp_path / "bg.npz")
    np.testing.assert_array_equal(m.classify(img), m2.classify(img))
    with pytest.raises(ValueError, match="does not match"):
        m2.classify(np.zeros((8, 8, 3), np.uint8))


def test_slow_update_follows_drift() -> None:
    m = _model()
    frozen = _model()
    m.p.update_rate = 0.2
    for k in range(1, 101):  # illumination rises by 10 % over 100 frames, 0.1 % a frame
        drifted = np.tile(np.round(MU * (1 + 0.001 * k)), (16, 16, 1)).astype(np.uint8)
        assert np.mean(m.classify(drifted) == BACKGROUND) > 0.95
    np.testing.assert_allclose(m.mu, np.broadcast_to(MU * 1.1, m.mu.shape), atol=1.5)
    assert np.mean(frozen.classify(drifted) == BACKGROUND) < 0.05  # without the update: highlight


def test_cleanup_removes_noise_and_small_blobs() -> None:
    fg = np.zeros((60, 60), bool)
    fg[10:40, 20:35] = True  # the person
    fg[50, 50] = fg[5, 5] = True  # noise
    fg[45:49, 2:6] = True  # a small blob (16 px)
    out = clean_silhouette(fg, CleanupParams(open_size=3, close_size=3, min_blob_area=30))
    assert out[25, 27] == 255 and out[50, 50] == 0 and out[5, 5] == 0 and out[46, 3] == 0
    assert abs(int((out > 0).sum()) - 30 * 15) < 40


def test_small_enclosed_holes_are_filled_and_nothing_else() -> None:
    """Against a brute-force reference: flood-fill the background from the border, then fill what
    it does not reach when that component is small."""
    from scipy import ndimage

    fg = np.zeros((60, 80), bool)
    fg[5:50, 10:40] = True  # the person
    fg[10, 15] = fg[20:23, 20:23] = False  # two small holes (1 and 9 px)
    fg[30:40, 15:30] = False  # a large enclosed gap (150 px), say an arm against the hip
    fg[45:50, 25:28] = False  # a notch open to the outside
    fg[55:58, 60:63] = True  # a separate blob with no hole
    out = clean_silhouette(fg, CleanupParams(close_size=0, min_blob_area=0, max_hole_area=20)) > 0
    holes, n = ndimage.label(~fg, structure=[[0, 1, 0], [1, 1, 1], [0, 1, 0]])
    expected = fg.copy()
    for k in range(1, n + 1):
        region = holes == k
        border = region[0].any() or region[-1].any() or region[:, 0].any() or region[:, -1].any()
        if not border and region.sum() <= 20:
            expected |= region
    np.testing.assert_array_equal(out, expected)
    assert out[10, 15] and out[21, 21] and not out[35, 20] and not out[47, 26]
    assert not (clean_silhouette(fg, CleanupParams(close_size=0, min_blob_area=0, max_hole_area=0)) > 0)[21, 21]


def test_cleanup_in_the_bounding_box_equals_the_whole_frame() -> None:
    from voxpose_segmentation.cleanup import clean_whole_frame

    rng = np.random.default_rng(5)
    params = [CleanupParams(), CleanupParams(open_size=3, close_size=5, min_blob_area=30, max_hole_area=80),
              CleanupParams(close_size=0, max_hole_area=0), CleanupParams(open_size=5, close_size=7)]
    for k in range(60):
        fg = np.zeros((90, 120), bool)
        y, x = rng.integers(-10, 80), rng.integers(-10, 110)  # the person, sometimes cut by the border
        fg[max(y, 0):y + rng.integers(10, 60), max(x, 0):x + rng.integers(5, 30)] = True
        fg &= rng.random(fg.shape) > 0.05  # speckled holes
        if k % 3 == 0:
            fg |= rng.random(fg.shape) > 0.998  # noise anywhere
        fg[rng.integers(0, 90), rng.integers(0, 120)] = k % 2 == 0
        for p in params:
            np.testing.assert_array_equal(clean_silhouette(fg, p), clean_whole_frame(fg, p))
    assert not clean_silhouette(np.zeros((20, 30), bool), CleanupParams()).any()


def _jpeg(img: np.ndarray, quality: int = 90) -> np.ndarray:
    """The image through JPEG (OpenCV's encoder: 4:2:0, as cameras and image_transport send it)."""
    import cv2

    ok, buf = cv2.imencode(".jpg", np.ascontiguousarray(img[..., ::-1]), [cv2.IMWRITE_JPEG_QUALITY, quality])
    assert ok
    return cv2.imdecode(buf, cv2.IMREAD_COLOR)[..., ::-1]


@pytest.mark.parametrize(("colour", "min_recall"), [((60, 50, 130), 0.99), ((200, 180, 90), 0.99),
                                                   ((190, 70, 60), 0.96)])
def test_chroma_bleed_of_jpeg_is_taken_off_and_only_that(colour, min_recall) -> None:
    """A body and an arm of one colour on a shaded background, through JPEG q90: the codec smears
    their chromaticity a few pixels past the outline at the background's brightness, which the
    settings for compressed input without chroma_bleed_px call foreground (precision 0.79-0.83
    against the true outline). chroma_bleed_px takes that rim off (precision up by at least 0.07)
    and keeps the person (recall >= 0.99); a patch of another hue at the background's brightness
    (no brightness change near it) is kept whole. (190, 70, 60) is itself at the background's
    brightness over much of its outline: there the rim next to a brightness change goes too
    (recall 0.97)."""
    from voxpose_segmentation.horprasert import COMPRESSED_INPUT

    rng = np.random.default_rng(4)
    yy, xx = np.mgrid[0:240, 0:320]
    bg = np.stack([110 + 30 * np.sin(xx / 25.0), 110 + 20 * np.cos(yy / 19.0), 100 + 10 * np.sin((xx + yy) / 31.0)], -1)

    def frame() -> np.ndarray:
        return np.clip(np.round(bg + rng.normal(0, 2.0, bg.shape)), 0, 255).astype(np.uint8)

    empty = np.stack([_jpeg(frame()) for _ in range(20)])
    person = np.zeros((240, 320), bool)
    person[40:200, 60:95] = True
    person[60:70, 95:170] = True
    hue = np.zeros((240, 320), bool)
    hue[50:90, 230:280] = True
    img = frame().astype(float)
    img[person] = colour
    img[hue] += (30, -30, 0)
    img = _jpeg(np.clip(img, 0, 255).astype(np.uint8))
    scores = []
    for bleed in (0, COMPRESSED_INPUT["chroma_bleed_px"]):
        m = HorprasertModel(HorprasertParams(**{**COMPRESSED_INPUT, "chroma_bleed_px": bleed}))
        m.train(empty)
        sil = clean_silhouette(m.foreground(img), CleanupParams()) > 0
        assert np.array_equal(m.classify(img) == FOREGROUND, m.foreground(img))
        body, truth = sil[:, :200], person[:, :200]
        scores.append(((body & truth).sum() / body.sum(), (body & truth).sum() / truth.sum(), sil[hue].mean()))
    (p0, r0, h0), (p1, r1, h1) = scores
    assert p0 < 0.85 and r0 > 0.99 and h0 > 0.99, scores  # the rim the plain test keeps
    assert p1 > p0 + 0.07 and r1 > min_recall and h1 > 0.98, scores
