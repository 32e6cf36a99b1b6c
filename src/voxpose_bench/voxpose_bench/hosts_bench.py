"""`voxpose bench hosts`: what crosses the wire between hosts, and what a clock offset
between them does to the synchronisation.

1. Silhouette transports: the committed recordings' exact silhouettes (every frame with the
   person) as raw mono8 `Image` and as the 1-bit PNG `CompressedImage` that segmentation publishes
   on `silhouette/compressed`: bytes a frame (the serialized message), encode and decode time
   (median; the latency the PNG adds), and MB/s for 4 cameras at 30 Hz, at 320x240 and at 640x480
   (the silhouettes scaled up 2x).
2. Clock offsets: four cameras at 15 Hz with ±2 ms of stamp jitter, one of them offset by d ms,
   through the carving node's synchroniser (slop 20 ms): which share of the frame sets is carved
   from four cameras, from three (k-of-N leaves the offset camera out), or not at all.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from voxpose_common.bag_io import read_topics
from voxpose_common.image_conversions import compressed_to_array, fill_image, image_to_array, silhouette_to_compressed

BAGS = ("slow", "walk", "arms", "turn", "hard")


def truth_silhouettes(bags_dir: Path = Path("bags")) -> list[np.ndarray]:
    """Every camera's exact silhouette in the frames with the person, over the committed bags."""
    out = []
    for name in BAGS:
        topics = read_topics(bags_dir / name, lambda t: t.endswith("/silhouette_truth"))
        for msgs in topics.values():
            out += [s for s in (image_to_array(m, encodings=("mono8",)) for m in msgs.values()) if s.any()]
    return out


def _median_ms(fn, items, repeat: int = 3) -> float:
    times = []
    for _ in range(repeat):
        for x in items:
            t0 = time.perf_counter()
            fn(x)
            times.append(time.perf_counter() - t0)
    return 1000.0 * float(np.median(times))


def transport_rows(silhouettes: list[np.ndarray]) -> list[dict]:
    """Bytes and encode / decode cost of each transport, at 320x240 and 2x."""
    import cv2
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import CompressedImage, Image

    rows = []
    for scale in (1, 2):
        sils = silhouettes if scale == 1 else [cv2.resize(s, None, fx=2, fy=2, interpolation=cv2.INTER_NEAREST)
                                               for s in silhouettes]
        h, w = sils[0].shape
        raw = [serialize_message(fill_image(Image(), s, "mono8")) for s in sils]
        png = [serialize_message(silhouette_to_compressed(CompressedImage(), s)) for s in sils]
        for name, data, enc, dec in (
            ("raw mono8 Image", raw, lambda s: serialize_message(fill_image(Image(), s, "mono8")),
             lambda b: image_to_array(deserialize_message(b, Image), encodings=("mono8",))),
            ("1-bit PNG CompressedImage", png, lambda s: serialize_message(silhouette_to_compressed(CompressedImage(), s)),
             lambda b: compressed_to_array(deserialize_message(b, CompressedImage))),
        ):
            sizes = np.array([len(b) for b in data], float)
            rows.append({"transport": name, "size": f"{w}x{h}", "frames": len(data),
                         "bytes_median": float(np.median(sizes)), "bytes_max": float(sizes.max()),
                         "mb_per_s_4x30": 4 * 30 * float(np.mean(sizes)) / 1e6,
                         "encode_ms": _median_ms(enc, sils[:400]), "decode_ms": _median_ms(dec, data[:400])})
    return rows


def offset_rows(offsets_ms=(0, 5, 10, 15, 18, 25, 33, 50, 67), frames: int = 450, jitter_ms: float = 2.0,
                slop_ms: float = 20.0, seed: int = 0) -> list[dict]:
    """Share of frame sets carved from 4 cameras, from 3, or not at all, with one camera's clock
    off by d ms, for min_cameras 4 and 3."""
    from voxpose_carving.sync import ApproximateTimeSync

    ms = 1_000_000
    period = 1000.0 / 15.0
    rows = []
    for min_cameras in (4, 3):
        for d in offsets_ms:
            rng = np.random.default_rng(seed)
            sync = ApproximateTimeSync(["cam0", "cam1", "cam2", "cam3"], queue_size=30, slop_ns=int(slop_ms * ms),
                                       min_streams=min_cameras, stall_timeout_ns=500 * ms)
            four = three = 0
            for i in range(frames):
                t = 1000.0 + i * period
                for k in range(4):
                    stamp = t + rng.uniform(-jitter_ms, jitter_ms) + (d if k == 3 else 0.0)
                    done = sync.add(f"cam{k}", int(stamp * ms), k, now_ns=int((t + 5.0) * ms))
                    if done is not None:
                        four += len(done.messages) == 4
                        three += len(done.messages) == 3
            rows.append({"min_cameras": min_cameras, "offset_ms": d, "four": four / frames, "three": three / frames,
                         "none": 1.0 - (four + three) / frames})
    return rows


def run(bags_dir: Path = Path("bags")) -> str:
    sils = truth_silhouettes(bags_dir)
    out = ["Silhouette transports (the committed recordings' exact silhouettes, person frames; serialized "
           "message sizes; encode / decode medians on one core):", "",
           "| transport | size | frames | bytes / frame, median (max) | MB/s, 4 cameras x 30 Hz | encode, ms | "
           "decode, ms |", "|---|---|---|---|---|---|---|"]
    for r in transport_rows(sils):
        out.append(f"| {r['transport']} | {r['size']} | {r['frames']} | {r['bytes_median']:.0f} ({r['bytes_max']:.0f}) | "
                   f"{r['mb_per_s_4x30']:.2f} | {r['encode_ms']:.3f} | {r['decode_ms']:.3f} |")
    out += ["", "One camera's clock off by d ms (4 cameras at 15 Hz, ±2 ms stamp jitter, slop 20 ms, 450 frame "
                "sets): share of the sets carved from four cameras / from three / not at all:", "",
            "| offset d, ms | min_cameras 4 | min_cameras 3 |", "|---|---|---|"]
    rows = offset_rows()
    for d in sorted({r["offset_ms"] for r in rows}):
        cells = []
        for k in (4, 3):
            r = next(x for x in rows if x["offset_ms"] == d and x["min_cameras"] == k)
            cells.append(f"{100 * r['four']:.0f} / {100 * r['three']:.0f} / {100 * r['none']:.0f} %")
        out.append(f"| {d} | {cells[0]} | {cells[1]} |")
    return "\n".join(out)
