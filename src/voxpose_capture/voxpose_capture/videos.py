"""Synchronised video files -> a rosbag2 (mcap) with each camera's image_raw and camera_info,
stamped the way the capture node stamps a file: frame i at start + offset + i / fps. `process`
runs on the bag; the capture node playing the same files gives the same frames and stamps."""

from __future__ import annotations

import itertools
import shutil
import sys
from collections.abc import Callable, Iterator
from pathlib import Path

import cv2
import numpy as np

from voxpose_capture.frame_size import SizeMismatch, fit_note, fit_to_rig
from voxpose_capture.source import CaptureSettings, SourceError, open_capture, parse_source
from voxpose_common.bag_io import BagWriter, make_msg
from voxpose_common.rig import Rig
from voxpose_common.stamps import ns_to_sec_nanosec

START_NS = 1_700_000_000_000_000_000  # the studio's epoch, so bags from videos look like its recordings


def video_frames(path: Path) -> tuple[float, int, Iterator[np.ndarray]]:
    """(fps, frame count, BGR frames) of a video file; SourceError in one line when unreadable."""
    cap = open_capture(parse_source(str(path)), CaptureSettings())
    fps = float(cap.get(cv2.CAP_PROP_FPS) or 0.0)
    n = int(cap.get(cv2.CAP_PROP_FRAME_COUNT) or 0)

    def frames() -> Iterator[np.ndarray]:
        try:
            while True:
                ok, img = cap.read()
                if not ok:
                    return
                yield img
        finally:
            cap.release()

    return fps, n, frames()


Opened = tuple[float, int, Iterator[np.ndarray]]  # a video's fps, frame count and frames


def open_videos(rig: Rig, videos: list[Path], warn: Callable[[str], None]) -> list[Opened]:
    """(fps, frame count, frames) of each camera's video, its first frame read: SourceError naming
    the camera when a video cannot be read or its size is not the rig's (beyond the codec's
    padding, which `warn` is told about; the frames are then fitted to the rig's size)."""
    opened: list[Opened] = []
    for cam, path in zip(rig.cameras, videos, strict=True):
        try:
            fps, n, frames = video_frames(path)
        except SourceError as exc:
            raise SourceError(f"{cam.name}: cannot read {path}: {exc}") from exc
        first = next(frames, None)
        if first is None:
            raise SourceError(f"{cam.name}: cannot read {path}: no frame in it")
        try:
            note = fit_note(cam.name, (first.shape[1], first.shape[0]), (cam.width, cam.height))
        except SizeMismatch as exc:
            raise SourceError(str(exc)) from exc
        if note:
            warn(note)
        opened.append((fps, n, itertools.chain([first], frames)))
    return opened


def bag_from_videos(rig: Rig, videos: list[Path], out: Path, rate: float = 0.0, start_ns: int = START_NS,
                    offsets_s: list[float] | None = None, start_s: float = 0.0, frames: int = 0,
                    progress: bool = False, warn: Callable[[str], None] | None = None) -> int:
    """Write the bag; returns the frame sets written. rate: frames per second (0: the videos'
    own); start_s / frames: where to start in the videos and how many frame sets (0: to the
    shortest video's end); stamps count from the first frame written. A video whose size differs
    from the rig's only by the codec's padding is padded or cropped to it (`warn` says so).
    Raises SourceError naming the camera when a video cannot be read, its size is not the rig's,
    or the videos' lengths differ by more than one frame; nothing is left at `out` then."""
    if len(videos) != len(rig.cameras):
        raise SourceError(f"the rig has {len(rig.cameras)} cameras, {len(videos)} videos given")
    offsets_s = offsets_s or [0.0] * len(videos)
    opened = open_videos(rig, videos, warn or (lambda text: print(f"warning: {text}", file=sys.stderr)))
    counts = {cam.name: n for cam, (_, n, _) in zip(rig.cameras, opened, strict=True)}
    if max(counts.values()) - min(counts.values()) > 1:
        raise SourceError("the videos differ in length: " + ", ".join(f"{k} {v} frames" for k, v in counts.items()))
    fps = rate or opened[0][0]
    if fps <= 0:
        raise SourceError(f"{rig.cameras[0].name}: the video has no frame rate; give one")
    first = int(round(start_s * (opened[0][0] or fps)))
    last = min(counts.values()) if not frames else min(min(counts.values()), first + frames)
    existed = out.exists()
    try:
        return _write(rig, [it for _, _, it in opened], out, fps, start_ns, offsets_s, first, last, progress)
    except BaseException:
        if not existed:
            shutil.rmtree(out, ignore_errors=True)  # a half-written bag would block the retry
        raise


def _write(rig: Rig, iters: list[Iterator[np.ndarray]], out: Path, fps: float, start_ns: int,
           offsets_s: list[float], first: int, last: int, progress: bool) -> int:
    """Frames first..last-1 of every video into the bag at out; the frame sets written."""
    written = 0
    with BagWriter(out) as w:
        for cam in rig.cameras:
            w.add_topic(cam.image_topic, "sensor_msgs/msg/Image", reliable=False)
            w.add_topic(cam.camera_info_topic, "sensor_msgs/msg/CameraInfo", reliable=False)
        for i in range(last):
            got = [next(it, None) for it in iters]
            imgs = [im for im in got if im is not None]
            if len(imgs) < len(got):
                break
            if i < first:
                continue
            for cam, img, off in zip(rig.cameras, imgs, offsets_s, strict=True):
                try:
                    fit_note(cam.name, (img.shape[1], img.shape[0]), (cam.width, cam.height))
                except SizeMismatch as exc:
                    raise SourceError(f"{exc} (frame {i})") from exc
                stamp = start_ns + round(off * 1e9) + round((i - first) * 1e9 / fps)
                rgb = np.ascontiguousarray(fit_to_rig(img, cam.width, cam.height)[:, :, ::-1])
                msg = make_msg("sensor_msgs/msg/Image", encoding="rgb8", height=rgb.shape[0], width=rgb.shape[1],
                               step=rgb.shape[1] * 3, data=rgb.reshape(-1))
                info = make_msg("sensor_msgs/msg/CameraInfo", **cam.camera_info_fields())
                for m in (msg, info):
                    m.header.stamp.sec, m.header.stamp.nanosec = ns_to_sec_nanosec(stamp)
                    m.header.frame_id = cam.frame_id
                w.write(cam.image_topic, stamp, msg)
                w.write(cam.camera_info_topic, stamp, info)
            written += 1
            if progress and (written % 50 == 0 or i + 1 == last):
                sys.stderr.write(f"[voxpose bag] frame set {i + 1}/{last}\n")
    return written
