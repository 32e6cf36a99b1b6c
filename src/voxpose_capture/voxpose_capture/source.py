"""Camera sources through OpenCV's VideoCapture: V4L2 devices, network streams, video files.

No ROS here: `VideoSource.run()` yields what a camera gives (frames, each stamped) and what
happens to it (opened with these settings, failed to open, ended, a bad frame, frames skipped),
and the capture node publishes the first and logs the rest.

- A **device** (`0`, `/dev/video2`) and a **stream** (`rtsp://…`, `http://…`) are live: a frame
  is stamped with the wall clock when it is read (capture time). When one cannot be opened or
  stops delivering, it is reopened after a back-off (0.5 s doubling to 10 s, reset by a frame).
- A **file** is played at its own frame rate (times `rate`; 0 = as fast as it decodes), like a
  camera: frame i is stamped start + i / fps, so that files started together give identical
  stamps (synchronised sets); with a common start time (wall clock) they also play in step, as
  cameras started together would. When decoding falls behind the clock, frames are skipped (counted)
  rather than delivered late, unless `lossless`. At its end a file loops (stamps keep
  increasing) or the source finishes.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from voxpose_common.text import counted


class SourceError(RuntimeError):
    """A source that cannot be opened, in one line."""


@dataclass(frozen=True)
class SourceSpec:
    kind: str  # "device", "stream" or "file"
    target: str | int

    @property
    def live(self) -> bool:
        return self.kind != "file"

    def __str__(self) -> str:
        return f"{self.kind} {self.target}"


def parse_source(text: str) -> SourceSpec:
    """`0` or `/dev/videoN`: a V4L2 device; `scheme://…`: a stream; anything else: a video file."""
    s = str(text).strip()
    if not s:
        raise SourceError("empty source (a device index, /dev/videoN, a stream URL or a video file)")
    if s.isdigit():
        return SourceSpec("device", int(s))
    if s.startswith("/dev/video"):
        return SourceSpec("device", s)
    if "://" in s:
        return SourceSpec("stream", s)
    return SourceSpec("file", str(Path(s).expanduser()))


@dataclass
class CaptureSettings:
    """What to ask of a device (0 / "" = its default); files and streams give what they hold."""

    width: int = 0
    height: int = 0
    fps: float = 0.0
    pixel_format: str = ""  # a FOURCC such as MJPG or YUYV


@dataclass
class Actual:
    """What the source really delivers (logged, since devices round what they are asked)."""

    width: int
    height: int
    fps: float
    fourcc: str
    frames: int  # frames in a file (0: unknown or live)

    def __str__(self) -> str:
        n = f", {counted(self.frames, 'frame')}" if self.frames else ""
        return f"{self.width}x{self.height} at {self.fps:g} fps, {self.fourcc or 'default format'}{n}"


def open_capture(spec: SourceSpec, settings: CaptureSettings) -> cv2.VideoCapture:
    """An opened VideoCapture, or SourceError saying why not."""
    if spec.kind == "file":
        if not Path(str(spec.target)).is_file():
            raise SourceError("no such file")
        cap = cv2.VideoCapture(str(spec.target))
    elif spec.kind == "stream":
        cap = cv2.VideoCapture(str(spec.target), cv2.CAP_FFMPEG)
    else:
        cap = cv2.VideoCapture(spec.target, cv2.CAP_V4L2)
        if settings.pixel_format:
            cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter.fourcc(*settings.pixel_format[:4].ljust(4)))
        if settings.width > 0:
            cap.set(cv2.CAP_PROP_FRAME_WIDTH, settings.width)
        if settings.height > 0:
            cap.set(cv2.CAP_PROP_FRAME_HEIGHT, settings.height)
        if settings.fps > 0:
            cap.set(cv2.CAP_PROP_FPS, settings.fps)
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # the newest frame, not a queue of old ones
    if not cap.isOpened():
        cap.release()
        raise SourceError("OpenCV cannot open it (no such device, stream unreachable, or a format it cannot read)")
    return cap


def actual_settings(cap: cv2.VideoCapture, spec: SourceSpec) -> Actual:
    code = int(cap.get(cv2.CAP_PROP_FOURCC))
    fourcc = "".join(chr((code >> (8 * i)) & 0xFF) for i in range(4)).strip("\x00 ") if code > 0 else ""
    frames = int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) if spec.kind == "file" else 0
    return Actual(int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT)),
                  float(cap.get(cv2.CAP_PROP_FPS) or 0.0), fourcc, max(frames, 0))


@dataclass
class Backoff:
    """Delays between reconnection attempts: initial, doubling, at most maximum; reset by success."""

    initial: float = 0.5
    maximum: float = 10.0
    attempt: int = 0

    def next(self) -> float:
        delay = min(self.initial * 2 ** self.attempt, self.maximum)
        self.attempt += 1
        return delay

    def reset(self) -> None:
        self.attempt = 0


@dataclass
class Frame:
    image: np.ndarray  # (H, W, 3) uint8, BGR as OpenCV decodes
    index: int  # frames of this source so far (files: position in the file's time line)
    stamp_ns: int
    read_s: float = 0.0  # time spent reading and decoding it


@dataclass
class Event:
    kind: str  # opened | open_failed | ended | looped | bad_frame | skipped | finished
    message: str
    count: int = 1


class VideoSource:
    """One camera's frames; see the module docstring for stamping, pacing and reconnection."""

    def __init__(self, spec: SourceSpec, settings: CaptureSettings | None = None, rate: float = 1.0,
                 loop: bool = False, lossless: bool = False, start_stamp_ns: int | None = None,
                 start_time_ns: int | None = None,
                 backoff: Backoff | None = None, opener: Callable = open_capture,
                 wall_ns: Callable[[], int] = time.time_ns, monotonic: Callable[[], float] = time.monotonic,
                 sleep: Callable[[float], None] = time.sleep) -> None:
        self.spec, self.settings = spec, settings or CaptureSettings()
        self.rate, self.loop, self.lossless = float(rate), bool(loop), bool(lossless)
        self.start_stamp_ns = start_stamp_ns
        self.start_time_ns = start_time_ns  # files: wall-clock time at which frame 0 is due
        self._t0: float | None = None  # files: monotonic time at which frame 0 is (was) due
        self.backoff = backoff or Backoff()
        self.opener, self.wall_ns, self.monotonic, self.sleep = opener, wall_ns, monotonic, sleep
        self.actual: Actual | None = None

    def _pause(self, seconds: float, stop: Callable[[], bool]) -> None:
        end = self.monotonic() + seconds
        while not stop() and self.monotonic() < end:
            self.sleep(min(0.05, max(0.0, end - self.monotonic())))

    def run(self, stop: Callable[[], bool] = lambda: False) -> Iterator[Frame | Event]:
        """Frames and events until stop() is true or a file (without loop) has ended."""
        index = 0
        start_ns = self.start_stamp_ns
        while not stop():
            try:
                cap = self.opener(self.spec, self.settings)
            except SourceError as exc:
                delay = self.backoff.next()
                yield Event("open_failed", f"cannot open {self.spec}: {exc}; retrying in {delay:.1f} s")
                self._pause(delay, stop)
                continue
            try:
                self.actual = actual_settings(cap, self.spec)
                yield Event("opened", f"opened {self.spec}: {self.actual}")
                fps = self.actual.fps if self.actual.fps > 0 else (self.settings.fps or 30.0)
                if start_ns is None:
                    start_ns = self.wall_ns()
                delivered = yield from self._read(cap, fps, index, start_ns, stop)
            finally:
                cap.release()
            n_this = delivered - index
            index = delivered
            if stop():
                return
            if self.spec.kind == "file":
                if self.loop and n_this > 0:
                    yield Event("looped", f"end of {self.spec} after {counted(n_this, 'frame')}: playing it again")
                    continue
                yield Event("ended", f"end of {self.spec} after {counted(n_this, 'frame')}")
                yield Event("finished", f"{self.spec} finished: {counted(index, 'frame')}")
                return
            if n_this > 0:
                self.backoff.reset()
            delay = self.backoff.next()
            yield Event("ended", f"{self.spec} stopped delivering after {counted(n_this, 'frame')}; reconnecting in {delay:.1f} s")
            self._pause(delay, stop)

    def _read(self, cap: cv2.VideoCapture, fps: float, index: int, start_ns: int, stop: Callable[[], bool]):
        """Frames of one opened capture; returns the index after the last one."""
        paced = self.spec.kind == "file" and self.rate > 0
        period = 1.0 / (fps * self.rate) if paced else 0.0
        if self._t0 is None:  # a looping file keeps its time line
            late = (self.wall_ns() - self.start_time_ns) / 1e9 if self.start_time_ns is not None else 0.0
            self._t0 = self.monotonic() - late
        t0 = self._t0
        while not stop():
            if paced:
                due = t0 + index * period
                wait = due - self.monotonic()
                if wait > 0:
                    self._pause(wait, stop)
                elif not self.lossless and -wait > period:
                    behind = int(-wait / period)  # skip to the frame that is due now
                    skipped = sum(1 for _ in range(behind) if cap.grab())
                    index += skipped
                    if skipped:
                        yield Event("skipped", f"{self.spec}: decoding behind the clock, skipped {counted(skipped, 'frame')}",
                                    skipped)
                    if skipped < behind:
                        return index
                    continue
            t_read = time.perf_counter()
            ok, image = cap.read()
            t_read = time.perf_counter() - t_read
            if not ok:
                return index
            stamp = (start_ns + round(index * 1e9 / fps)) if self.spec.kind == "file" else self.wall_ns()
            if image is None or image.ndim != 3 or image.shape[2] != 3 or image.dtype != np.uint8:
                yield Event("bad_frame", f"{self.spec}: frame {index} is not an 8-bit colour image "
                            f"({None if image is None else (image.shape, image.dtype)})")
                index += 1
                continue
            yield Frame(image, index, stamp, t_read)
            index += 1
        return index
