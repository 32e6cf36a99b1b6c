"""Segmentation accuracy on the committed recordings (silhouette F1 against ground truth, shadow
pixels called foreground) for Horprasert and OpenCV MOG2 side by side, and speed per camera."""

from __future__ import annotations

import time
from dataclasses import replace
from pathlib import Path

import numpy as np

from voxpose_common.bag_io import read_topics
from voxpose_common.image_conversions import array_to_compressed, compressed_to_array, image_to_array
from voxpose_segmentation import (
    COMPRESSED_INPUT,
    CleanupParams,
    HorprasertModel,
    HorprasertParams,
    LearnedSegmenter,
    Mog2Segmenter,
    clean_silhouette,
)
from voxpose_sim.record import record
from voxpose_sim.recordings import COMMITTED


def make_segmenter(method: str, params: HorprasertParams | None = None):
    if method == "learned":
        return LearnedSegmenter()
    return HorprasertModel(params) if method == "horprasert" else Mog2Segmenter()


def learned_backgrounds(images: dict[str, dict[int, object]], training_frames: int = 20,
                        params: HorprasertParams | None = None, decode=None
                        ) -> dict[str, tuple[HorprasertModel, dict[int, np.ndarray]]]:
    """camera -> (its Horprasert model learned, as the segmentation node does, from its first
    `training_frames` images, {stamp: image} of the later ones), from each camera's Image
    messages by stamp (decode: message -> array, default image_to_array; compressed_to_array
    for CompressedImage)."""
    decode = decode or image_to_array
    out = {}
    for cam, msgs in images.items():
        stamps = sorted(msgs)
        model = HorprasertModel(params)
        model.train(np.stack([decode(msgs[t]) for t in stamps[:training_frames]]))
        out[cam] = (model, {t: decode(msgs[t]) for t in stamps[training_frames:]})
    return out


def read_camera_streams(bag: Path) -> dict[str, dict[str, list[np.ndarray]]]:
    """camera -> {"image": [...], "truth": [...], "shadow": [...]} in stamp order."""
    topics = read_topics(bag, lambda t: t.endswith(("/image_raw", "/silhouette_truth", "/shadow_truth")))
    cams = sorted({t.strip("/").split("/")[0] for t in topics})
    out = {}
    for c in cams:
        imgs = topics[f"/{c}/image_raw"]
        stamps = sorted(imgs)
        out[c] = {
            "image": [image_to_array(imgs[t]) for t in stamps],
            "truth": [image_to_array(topics[f"/{c}/silhouette_truth"][t], ("mono8",)) for t in stamps],
            "shadow": [image_to_array(topics[f"/{c}/shadow_truth"][t], ("mono8",)) for t in stamps],
        }
    return out


def accuracy(bag: Path, method: str, training_frames: int = 20, cleanup: CleanupParams | None = None,
             params: HorprasertParams | None = None, transform=None, streams: dict | None = None) -> dict:
    """Pixel counts over every camera and person frame: F1 and the shadow-as-foreground rate.
    transform: applied to every image first (a codec's round trip, say); streams: the bag's
    read_camera_streams, when already read."""
    cleanup = cleanup or CleanupParams()
    tp = fp = fn = shadow_px = shadow_fg = 0
    for cam in (streams or read_camera_streams(bag)).values():
        seg = make_segmenter(method, params)
        images = [transform(im) for im in cam["image"]] if transform else cam["image"]
        seg.train(np.stack(images[:training_frames]))
        for img, truth, shadow in zip(images[training_frames:], cam["truth"][training_frames:],
                                      cam["shadow"][training_frames:], strict=True):
            sil = clean_silhouette(seg.foreground(img), cleanup) > 0
            t = truth > 0
            tp += int(np.count_nonzero(sil & t))
            fp += int(np.count_nonzero(sil & ~t))
            fn += int(np.count_nonzero(~sil & t))
            s = shadow > 0
            shadow_px += int(s.sum())
            shadow_fg += int((s & sil).sum())
    return {"f1": 2 * tp / max(2 * tp + fp + fn, 1), "shadow_as_fg_percent": 100.0 * shadow_fg / max(shadow_px, 1),
            "precision": tp / max(tp + fp, 1), "recall": tp / max(tp + fn, 1)}


def speed(method: str, width: int, height: int, seconds: float = 1.0) -> float:
    """Frames per second of classify + clean-up on one camera (median of repeated runs)."""
    rng = np.random.default_rng(0)
    frames = rng.integers(60, 200, (20, height, width, 3), dtype=np.uint8)
    seg = make_segmenter(method)
    seg.train(frames)
    test = frames[3].copy()
    test[height // 4: 3 * height // 4, width // 3: width // 2] = (200, 40, 40)
    times: list[float] = []
    end = time.perf_counter() + seconds
    while len(times) < 20 or time.perf_counter() < end:
        t0 = time.perf_counter()
        clean_silhouette(seg.foreground(test), CleanupParams())
        times.append(time.perf_counter() - t0)
    return 1.0 / float(np.median(times))


def run(bags_dir: str = "bags") -> str:
    """Committed recordings, plus two rendered now with fresh sensor noise every frame (sigma 2)
    instead of the committed bags' pool of 4 noise fields, which a background model learns exactly."""
    import tempfile

    tmp = Path(tempfile.mkdtemp(prefix="voxpose_seg_bench_"))
    fresh = [record(replace(COMMITTED[n], name=f"{n}_fresh_noise", noise_pool=0, noise_sigma=2.0), tmp, progress=False)
             for n in ("slow", "hard")]
    rows = ["| recording | Horprasert F1 | shadow as fg | MOG2 F1 | shadow as fg | learned F1 | shadow as fg |",
            "|---|---|---|---|---|---|---|"]
    bags = sorted(p for p in Path(bags_dir).iterdir() if (p / "metadata.yaml").exists()) + fresh
    for bag in bags:
        h, m, le = accuracy(bag, "horprasert"), accuracy(bag, "opencv_mog2"), accuracy(bag, "learned")
        rows.append(f"| {bag.name} | {h['f1']:.3f} | {h['shadow_as_fg_percent']:.1f} % | {m['f1']:.3f} | "
                    f"{m['shadow_as_fg_percent']:.1f} % | {le['f1']:.3f} | {le['shadow_as_fg_percent']:.1f} % |")
    rows += ["", "| method | 320x240 frames/s | 640x480 frames/s |", "|---|---|---|"]
    for method in ("horprasert", "opencv_mog2", "learned"):
        rows.append(f"| {method} | {speed(method, 320, 240):.0f} | {speed(method, 640, 480):.0f} |")
    rows += ["", compressed_table([b for b in bags if b.name in ("slow", "hard", "slow_fresh_noise", "hard_fresh_noise")])]
    return "\n".join(rows)


# Horprasert parameters for compressed input (horprasert.COMPRESSED_INPUT)
COMPRESSED_PARAMS = HorprasertParams(**COMPRESSED_INPUT)


class _CompressedMsg:
    """The two fields of a sensor_msgs/CompressedImage the codec helpers use."""

    format = ""
    data = b""


def codec_round_trip(codec: str, quality: int = 90):
    """image -> CompressedImage -> image, as a camera's compressed stream reaches segmentation."""
    return lambda img: compressed_to_array(array_to_compressed(_CompressedMsg(), img, codec, quality))


def decode_ms(codec: str, width: int, height: int, quality: int = 90, repeats: int = 50) -> float:
    """Median ms to decode one studio-like frame (a smooth scene with noise) of that size."""
    rng = np.random.default_rng(0)
    yy, xx = np.mgrid[0:height, 0:width]
    img = np.stack([90 + 60 * np.sin(xx / 40.0), 110 + 40 * np.cos(yy / 30.0), 100 + 0 * xx], axis=-1)
    img = np.clip(img + rng.normal(0, 2, img.shape), 0, 255).astype(np.uint8)
    msg = array_to_compressed(_CompressedMsg(), img, codec, quality)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        compressed_to_array(msg)
        times.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(times))


def compressed_table(bags: list[Path]) -> str:
    """Silhouette F1 when the cameras' images arrive compressed: PNG (lossless) and
    JPEG at two qualities, with the default parameters and with COMPRESSED_PARAMS; decode cost."""
    cases = [("raw", None), ("png", codec_round_trip("png")), ("jpeg q95", codec_round_trip("jpeg", 95)),
             ("jpeg q80", codec_round_trip("jpeg", 80))]
    rows = ["| recording | " + " | ".join(f"{name} F1 (compressed params)" for name, _ in cases) + " |",
            "|---|" + "---|" * len(cases)]
    for bag in bags:
        streams = read_camera_streams(bag)
        cells = []
        for _, tf in cases:
            a = accuracy(bag, "horprasert", transform=tf, streams=streams)["f1"]
            b = accuracy(bag, "horprasert", transform=tf, streams=streams, params=COMPRESSED_PARAMS)["f1"]
            cells.append(f"{a:.3f} ({b:.3f})")
        rows.append(f"| {bag.name} | " + " | ".join(cells) + " |")
    rows += ["", "| decode, ms / frame (median) | 320x240 | 640x480 |", "|---|---|---|"]
    for codec, q in (("jpeg", 90), ("png", 0)):
        rows.append(f"| {codec}{f' q{q}' if q else ''} | {decode_ms(codec, 320, 240, q or 90):.2f} | "
                    f"{decode_ms(codec, 640, 480, q or 90):.2f} |")
    return "\n".join(rows)
