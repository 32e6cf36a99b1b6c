"""Camera sources without ROS: parsing, stamps and pacing of files, loops, skipping, reconnection."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from voxpose_capture.source import (
    Backoff,
    CaptureSettings,
    Event,
    Frame,
    SourceError,
    SourceSpec,
    VideoSource,
    open_capture,
    parse_source,
)


def write_video(path: Path, frames: int = 12, fps: float = 15.0, size: tuple[int, int] = (64, 48)) -> Path:
    """An MJPG AVI whose frame k is filled with grey level 10 k (so a frame shows its index)."""
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, size)
    assert w.isOpened()
    for k in range(frames):
        w.write(np.full((size[1], size[0], 3), 10 * k, np.uint8))
    w.release()
    return path


def test_parse_source() -> None:
    assert parse_source("0") == SourceSpec("device", 0)
    assert parse_source("/dev/video2") == SourceSpec("device", "/dev/video2")
    assert parse_source("rtsp://10.0.0.2/stream1") == SourceSpec("stream", "rtsp://10.0.0.2/stream1")
    assert parse_source("clips/cam0.mp4").kind == "file"
    assert not parse_source("a.avi").live and parse_source("http://x/y").live
    with pytest.raises(SourceError):
        parse_source("  ")


def test_backoff_doubles_to_its_maximum_and_resets() -> None:
    b = Backoff(0.5, 4.0)
    assert [b.next() for _ in range(5)] == [0.5, 1.0, 2.0, 4.0, 4.0]
    b.reset()
    assert b.next() == 0.5


def test_a_file_is_stamped_from_its_start_and_frame_rate(tmp_path) -> None:
    video = write_video(tmp_path / "v.avi", frames=12, fps=15.0)
    src = VideoSource(parse_source(str(video)), rate=0.0, start_stamp_ns=1_000_000_000)
    items = list(src.run())
    frames = [i for i in items if isinstance(i, Frame)]
    assert [f.index for f in frames] == list(range(12))
    assert [f.stamp_ns for f in frames] == [1_000_000_000 + round(k * 1e9 / 15) for k in range(12)]
    # the decoded frames are the written ones (MJPG is lossy: within a few grey levels)
    assert all(abs(float(f.image.mean()) - 10 * f.index) < 3 for f in frames)
    assert [e.kind for e in items if isinstance(e, Event)] == ["opened", "ended", "finished"]
    assert "64x48 at 15 fps" in items[0].message and "12 frames" in items[0].message


def test_a_file_plays_at_its_own_rate(tmp_path) -> None:
    """Paced by a fake clock: each frame is read at start + i / (fps rate)."""
    video = write_video(tmp_path / "v.avi", frames=6, fps=10.0)
    clock = [100.0]
    read_at = []
    src = VideoSource(parse_source(str(video)), rate=2.0, start_stamp_ns=0, monotonic=lambda: clock[0],
                      sleep=lambda s: clock.__setitem__(0, clock[0] + s))
    for item in src.run():
        if isinstance(item, Frame):
            read_at.append(clock[0] - 100.0)
    assert np.allclose(read_at, [k * 0.05 for k in range(6)], atol=1e-9)


def test_a_file_behind_the_clock_skips_frames_unless_lossless(tmp_path) -> None:
    """Every frame costs 0.25 s of (fake) time at 10 fps: a camera would have moved on."""
    video = write_video(tmp_path / "v.avi", frames=20, fps=10.0)
    for lossless, expect_all in ((False, False), (True, True)):
        clock = [0.0]
        src = VideoSource(parse_source(str(video)), rate=1.0, lossless=lossless, start_stamp_ns=0,
                          monotonic=lambda c=clock: c[0], sleep=lambda s, c=clock: c.__setitem__(0, c[0] + s))
        got, skipped = [], 0
        for item in src.run():
            if isinstance(item, Frame):
                got.append(item.index)
                clock[0] += 0.25
            elif item.kind == "skipped":
                skipped += item.count
        assert (got == list(range(20))) is expect_all
        if not lossless:
            assert skipped > 0 and len(got) + skipped == 20
            # stamps stay on the file's time line: frame i is i / fps after the first
            assert got == sorted(set(got))


def test_a_looping_file_keeps_its_stamps_increasing(tmp_path) -> None:
    video = write_video(tmp_path / "v.avi", frames=5, fps=10.0)
    src = VideoSource(parse_source(str(video)), rate=0.0, loop=True, start_stamp_ns=0)
    frames = []
    for item in src.run(lambda: len(frames) >= 12):
        if isinstance(item, Frame):
            frames.append(item)
    assert [f.stamp_ns for f in frames] == [round(k * 1e8) for k in range(12)]
    assert [round(float(f.image.mean()) / 10) for f in frames] == [k % 5 for k in range(12)]


class _FakeCapture:
    def __init__(self, frames: int) -> None:
        self.left = frames

    def read(self):
        if self.left <= 0:
            return False, None
        self.left -= 1
        return True, np.zeros((4, 4, 3), np.uint8)

    def get(self, prop):
        return {cv2.CAP_PROP_FRAME_WIDTH: 4, cv2.CAP_PROP_FRAME_HEIGHT: 4, cv2.CAP_PROP_FPS: 30}.get(prop, 0)

    def release(self) -> None:
        pass


def test_a_stream_that_fails_and_ends_is_reopened_with_backoff() -> None:
    """Fails to open twice, delivers 3 frames, ends, fails once, delivers 2: the delays are the
    back-off's (0.5, 1.0, then reset by the frames: 0.5, 1.0) and every frame has a capture stamp."""
    script = ["fail", "fail", 3, "fail", 2]
    opened = []

    def opener(spec, settings):
        step = script.pop(0) if script else 0
        if step == "fail":
            raise SourceError("connection refused")
        opened.append(step)
        return _FakeCapture(step)

    slept = []
    clock = [0.0]

    def sleep(s):
        slept.append(s)
        clock[0] += s

    wall = iter(range(1000, 10**6, 7))
    src = VideoSource(SourceSpec("stream", "rtsp://cam"), opener=opener, wall_ns=lambda: next(wall),
                      monotonic=lambda: clock[0], sleep=sleep)
    items = []
    for item in src.run(lambda: len([i for i in items if isinstance(i, Frame)]) >= 5):
        items.append(item)
    kinds = [i.kind if isinstance(i, Event) else "frame" for i in items]
    assert kinds == ["open_failed", "open_failed", "opened", "frame", "frame", "frame", "ended", "open_failed",
                     "opened", "frame", "frame"]
    assert [m for m in (i.message for i in items if isinstance(i, Event) and i.kind != "opened")] == [
        "cannot open stream rtsp://cam: connection refused; retrying in 0.5 s",
        "cannot open stream rtsp://cam: connection refused; retrying in 1.0 s",
        "stream rtsp://cam stopped delivering after 3 frames; reconnecting in 0.5 s",
        "cannot open stream rtsp://cam: connection refused; retrying in 1.0 s"]
    stamps = [i.stamp_ns for i in items if isinstance(i, Frame)]
    assert stamps == sorted(stamps) and len(set(stamps)) == 5
    assert abs(sum(slept) - 3.0) < 1e-9


def test_a_missing_file_is_one_line() -> None:
    with pytest.raises(SourceError, match=r"^no such file$"):
        open_capture(parse_source("/nope/cam0.avi"), CaptureSettings())


def test_files_with_a_common_start_time_play_in_step(tmp_path) -> None:
    """start_time (wall clock) is when frame 0 is due: a source opened 1 s early waits 1 s; one
    opened 0.35 s late at 10 fps skips the 3 frames already past (a camera started with the
    others), and its stamps stay those of its file's time line."""
    video = write_video(tmp_path / "v.avi", frames=8, fps=10.0)
    start = 5_000_000_000
    for wall_at_open, first_read, first_index in ((start - 1_000_000_000, 1.0, 0), (start + 350_000_000, 0.0, 3)):
        clock = [0.0]
        src = VideoSource(parse_source(str(video)), rate=1.0, start_stamp_ns=start, start_time_ns=start,
                          wall_ns=lambda w=wall_at_open: w, monotonic=lambda c=clock: c[0],
                          sleep=lambda s, c=clock: c.__setitem__(0, c[0] + s))
        frames = [(clock[0], f) for f in src.run() if isinstance(f, Frame)]
        assert abs(frames[0][0] - first_read) < 1e-9
        assert frames[0][1].index == first_index
        assert frames[0][1].stamp_ns == start + first_index * 100_000_000
