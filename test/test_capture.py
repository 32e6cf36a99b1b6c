"""Live cameras without a ROS driver (issue 20): capture nodes reading video files feed the graph
and give the poses `process` gives on the same frames; bad sources are one line; a stream that
ends is reported and retried."""

from __future__ import annotations

import functools
import http.server
import subprocess
import threading
from pathlib import Path

import cv2
import numpy as np
import pytest

from graph_helpers import PAPER_YAML, ROOT, executable, next_domain_id
from voxpose_common.bag_io import open_reader
from voxpose_common.dds import ros_env
from voxpose_common.stamps import stamp_to_ns

BAG = ROOT / "bags" / "slow"
RIG = BAG / "rig.yaml"


def studio_videos(out: Path) -> list[Path]:
    """The committed recording's camera images as four MJPG videos at its 15 Hz (as a real rig's
    synchronised footage: the empty room first, then the person), in the rig's order."""
    from voxpose_bench.graph_bench import bench_videos

    return bench_videos(BAG, out, 15.0, "MJPG")


def poses(bag: Path) -> list[tuple[int, int, np.ndarray]]:
    out = []
    with open_reader(bag) as r:
        conns = [c for c in r.connections if c.topic == "/voxpose/body_pose"]
        for c, _t, raw in r.messages(connections=conns):
            m = r.deserialize(raw, c.msgtype)
            out.append((stamp_to_ns(m.header.stamp), int(m.tracking_state),
                        np.array([[p.x, p.y, p.z] for p in m.joint_positions])))
    return sorted(out, key=lambda p: p[0])


def _voxpose(*args: str, timeout: float = 300) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROOT / "ros2_ws" / "voxpose"), *args], capture_output=True, text=True,
                          env=ros_env(next_domain_id()), timeout=timeout)


@pytest.mark.slow
def test_live_video_files_give_the_poses_process_gives(tmp_path) -> None:
    """Four capture nodes playing four video files (lossless) through the whole graph, recorded by
    `voxpose live`, against `voxpose bag from-videos` + `voxpose process` on the same files: the
    same 40 poses, frame by frame (stamps relative to the first, states, joints); the paper's
    pipeline (with the default's keypoints, which grid waits for which keypoints depends on
    timing)."""
    videos = studio_videos(tmp_path)
    r = _voxpose("bag", "from-videos", "--rig", str(RIG), *map(str, videos), "--out", str(tmp_path / "vbag"))
    assert r.returncode == 0, r.stderr
    assert "wrote 60 frame sets of 4 cameras" in r.stdout
    r = _voxpose("process", "--bag", str(tmp_path / "vbag"), "--rig", str(RIG), "--out", str(tmp_path / "offline"),
                 "--rate", "2", "--params", str(PAPER_YAML))
    assert r.returncode == 0, r.stderr
    r = _voxpose("live", "--rig", str(RIG), "--sources", *map(str, videos), "--record", str(tmp_path / "live"),
                 "--lossless", "--params", str(PAPER_YAML))
    assert r.returncode == 0, r.stderr
    assert "voxpose live: graph on ROS domain" in r.stderr
    offline, live = poses(tmp_path / "offline"), poses(tmp_path / "live")
    assert len(offline) == len(live) == 40
    assert [s - offline[0][0] for s, _, _ in offline] == [s - live[0][0] for s, _, _ in live]
    assert [st for _, st, _ in offline] == [st for _, st, _ in live]
    assert sum(st == 2 for _, st, _ in live) >= 35  # tracking, not a run of lost frames
    worst = max(float(np.abs(a - b).max()) for (_, _, a), (_, _, b) in zip(offline, live, strict=True) if a.size)
    assert worst < 1e-4, worst
    # every capture node published all 60 frames of its file and skipped none
    logs = tmp_path / "live_logs"
    for cam in ("cam0", "cam1", "cam2", "cam3"):
        assert "final: published 60, skipped 0, reconnects 0, dropped {}" in (logs / f"{cam}_capture.log").read_text()


@pytest.mark.slow
def test_live_bad_sources_are_one_line(tmp_path) -> None:
    videos = [tmp_path / f"cam{i}.avi" for i in range(4)]
    for v in videos[:3]:
        v.write_bytes(b"")
    r = _voxpose("live", "--rig", str(RIG), "--sources", *map(str, videos), timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1] == f"voxpose live: error: source 3 (cam3): file {videos[3]} not found"
    r = _voxpose("live", "--rig", str(RIG), "--sources", *map(str, videos[:3]), timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1] == ("voxpose live: error: the rig has 4 cameras (cam0, cam1, cam2, cam3), "
                                                 "3 sources given: give one per camera, in the rig's order")
    r = _voxpose("bag", "from-videos", "--rig", str(RIG), *map(str, videos), "--out", str(tmp_path / "b"), timeout=120)
    assert r.returncode == 2
    assert r.stderr.strip().splitlines()[-1].startswith("voxpose bag: error: cam0: cannot read ")


def test_bag_from_videos_of_different_lengths_says_which(tmp_path) -> None:
    from voxpose_capture.source import SourceError
    from voxpose_capture.videos import bag_from_videos
    from voxpose_common.rig import load_rig

    paths = []
    for i, n in enumerate((10, 10, 7, 10)):
        paths.append(tmp_path / f"cam{i}.avi")
        w = cv2.VideoWriter(str(paths[-1]), cv2.VideoWriter_fourcc(*"MJPG"), 15.0, (320, 240))
        for k in range(n):
            w.write(np.full((240, 320, 3), k, np.uint8))
        w.release()
    with pytest.raises(SourceError, match="the videos differ in length: cam0 10 frames, cam1 10 frames, "
                                          "cam2 7 frames, cam3 10 frames"):
        bag_from_videos(load_rig(RIG), paths, tmp_path / "b")


def _videos(tmp_path: Path, sizes: list[tuple[int, int]], n: int = 4) -> list[Path]:
    """One MJPG video per size (w, h), n frames of a gradient (each pixel's value from its column)."""
    paths = []
    for i, (w, h) in enumerate(sizes):
        paths.append(tmp_path / f"v{i}.avi")
        out = cv2.VideoWriter(str(paths[-1]), cv2.VideoWriter_fourcc(*"MJPG"), 15.0, (w, h))
        for _ in range(n):
            out.write(np.repeat(np.tile((np.arange(w) % 200 + 30).astype(np.uint8), (h, 1))[..., None], 3, axis=2))
        out.release()
    return paths


def _rig_of(tmp_path: Path, sizes: list[tuple[int, int]]) -> Path:
    import yaml

    rig = yaml.safe_load(RIG.read_text())
    for cam, (w, h) in zip(rig["cameras"], sizes, strict=True):
        cam["width"], cam["height"] = w, h
    path = tmp_path / "rig.yaml"
    path.write_text(yaml.safe_dump(rig))
    return path


@pytest.mark.slow
def test_bag_from_videos_pads_the_codecs_padding_and_says_so(tmp_path) -> None:
    """A video 8 px narrower than the rig says (312 coded as 320), another 8 px taller (232 coded as
    240): padded or cropped to the rig's size on the right / at the bottom, one warning per such
    camera; the pixels keep their coordinates."""
    from voxpose_common.image_conversions import image_to_array

    rig = _rig_of(tmp_path, [(320, 240), (320, 240), (320, 240), (320, 232)])
    videos = _videos(tmp_path, [(312, 240), (320, 240), (320, 240), (320, 240)])
    r = _voxpose("bag", "from-videos", "--rig", str(rig), *map(str, videos), "--out", str(tmp_path / "b"), timeout=120)
    assert r.returncode == 0, r.stderr
    warnings = [ln for ln in r.stderr.splitlines() if "warning" in ln]
    assert warnings == [
        "voxpose bag: warning: cam0: the video is 312x240, the rig says 320x240: taken as the codec's padding, padded "
        "with 8 black columns on the right (pixel coordinates unchanged)",
        "voxpose bag: warning: cam3: the video is 320x240, the rig says 320x232: taken as the codec's padding, cropped "
        "by 8 rows at the bottom (pixel coordinates unchanged)"], r.stderr
    with open_reader(tmp_path / "b") as reader:
        imgs = {c.topic: image_to_array(reader.deserialize(raw, c.msgtype)) for c, _, raw in reader.messages()
                if c.topic.endswith("image_raw")}
    assert imgs["/cam0/image_raw"].shape == (240, 320, 3) and not imgs["/cam0/image_raw"][:, 312:].any()
    assert imgs["/cam3/image_raw"].shape == (232, 320, 3)
    diff = imgs["/cam0/image_raw"][:, :312].astype(int) - imgs["/cam1/image_raw"][:, :312]
    assert np.abs(diff[:, 8:-8]).max() <= 8  # the same gradient in the same columns (MJPG: a few grey levels)


def test_bag_from_videos_leaves_nothing_when_it_fails(tmp_path, monkeypatch) -> None:
    """A real size mismatch is refused before anything is written; a failure half-way through
    removes the half-written bag, so that the retry is not blocked."""
    from voxpose_capture import videos as vid
    from voxpose_capture.source import SourceError
    from voxpose_common.rig import load_rig

    rig = load_rig(_rig_of(tmp_path, [(320, 240)] * 4))
    paths = _videos(tmp_path, [(320, 240), (320, 240), (320, 240), (300, 240)])
    with pytest.raises(SourceError, match=r"^cam3: the video is 300x240, the rig says 320x240$"):
        vid.bag_from_videos(rig, paths, tmp_path / "b")
    assert not (tmp_path / "b").exists()
    paths[3] = paths[2]
    calls = []

    def failing(img, w, h):
        calls.append(1)
        if len(calls) == 7:
            raise OSError("disk full")
        return img

    monkeypatch.setattr(vid, "fit_to_rig", failing)
    with pytest.raises(OSError, match="disk full"):
        vid.bag_from_videos(rig, paths, tmp_path / "b")
    assert not (tmp_path / "b").exists()
    monkeypatch.undo()
    assert vid.bag_from_videos(rig, paths, tmp_path / "b") == 4


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args) -> None:
        pass


@pytest.mark.slow
def test_a_stream_that_ends_is_reported_and_retried(tmp_path, domain_id, probe, start_node) -> None:
    """A capture node on an HTTP stream (a local server sending a 60-frame video, then closing):
    it reports the end, reconnects, and delivers the stream again; a source that cannot be opened
    is a log line and a retry, and the node stays up and exits 0 on Ctrl-C."""
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import CameraInfo, CompressedImage, Image

    videos = studio_videos(tmp_path)
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), functools.partial(_Quiet, directory=str(tmp_path)))
    threading.Thread(target=server.serve_forever, daemon=True).start()
    try:
        url = f"http://127.0.0.1:{server.server_address[1]}/{videos[0].name}"
        images: list[int] = []
        raw_means: list[float] = []
        infos: list[CameraInfo] = []
        qos = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)
        def on_image(m: Image) -> None:
            images.append(stamp_to_ns(m.header.stamp))
            raw_means.append(float(np.frombuffer(bytes(m.data), np.uint8).mean()))

        probe.node.create_subscription(Image, "/cam0/image_raw", on_image, qos)
        probe.node.create_subscription(CameraInfo, "/cam0/camera_info", infos.append, qos)
        jpegs: list[CompressedImage] = []
        probe.node.create_subscription(CompressedImage, "/cam0/image_raw/compressed", jpegs.append, qos)
        node = start_node([executable("voxpose_capture", "capture_node"), "--ros-args", "-r", "__ns:=/cam0",
                           "-p", f"source:={url}", "-p", f"rig_file:={RIG}", "-p", "lossless:=true",
                           "-p", "publish_compressed:=true"], domain_id, "capture")
        assert probe.spin_until(lambda: len(images) > 90 and len(jpegs) > 90, timeout=60), node.output()
        # the JPEG decodes to the frame it was made from (same stamp; lossy, so within a few levels).
        # Matched by stamp: either topic can lose its first frames to discovery on a busy machine
        jpeg_at = {stamp_to_ns(j.header.stamp): j for j in jpegs}
        both = [k for k, t in enumerate(images) if t in jpeg_at]
        assert len(both) > 80, (len(images), len(jpegs), len(both))
        k = both[30]
        first = cv2.imdecode(np.frombuffer(bytes(jpeg_at[images[k]].data), np.uint8), cv2.IMREAD_COLOR)
        assert jpeg_at[images[k]].format == "bgr8; jpeg compressed bgr8" and first.shape == (240, 320, 3)
        assert abs(float(first.mean()) - float(raw_means[k])) < 2.0
        out = node.output()
        assert "stopped delivering after 60 frames; reconnecting in 0.5 s" in out, out
        assert out.count(f"opened stream {url}: 320x240 at 15 fps") >= 2, out
        assert images == sorted(images)  # capture stamps, increasing across reconnections
        assert infos[0].header.frame_id == "cam0_optical_frame" and infos[0].width == 320
        assert infos[0].distortion_model == "plumb_bob" and infos[0].k[0] > 0
        assert node.interrupt() == 0
        missing = start_node([executable("voxpose_capture", "capture_node"), "--ros-args", "-r", "__ns:=/cam1",
                              "-p", f"source:={tmp_path / 'nope.avi'}"], domain_id, "missing")
        # the first failure shows at once, the next after the 5 s log throttle (attempts go on between)
        assert probe.spin_until(lambda: missing.output().count("cannot open") >= 2, timeout=30), missing.output()
        assert missing.proc.poll() is None
        first = [ln for ln in missing.output().splitlines() if "cannot open" in ln][0]
        assert first.endswith(f"cannot open file {tmp_path / 'nope.avi'}: no such file; retrying in 0.5 s"), first
        assert missing.interrupt() == 0
        assert "Traceback" not in missing.output() + out
    finally:
        server.shutdown()


@pytest.mark.slow
def test_ctrl_c_on_live_takes_every_node_down(tmp_path) -> None:
    """`voxpose live` on looping files (it would run for ever): once poses flow, SIGINT ends it
    with exit 0, the recording closed, and no capture or graph node left running."""
    import contextlib
    import os
    import signal
    import time

    from test_supervisor_signals import _gone, _graph_pids

    videos = studio_videos(tmp_path)
    params = tmp_path / "params.yaml"
    marker = str(tmp_path)  # every node's command line names a file under it (parameters, videos, recording)
    params.write_text("/**:\n  ros__parameters:\n    training_frames: 20\n")
    p = subprocess.Popen([str(ROOT / "ros2_ws" / "voxpose"), "live", "--rig", str(RIG), "--params", str(params),
                          "--sources", *map(str, videos), "--loop", "--record", str(tmp_path / "rec")],
                         env=ros_env(next_domain_id()), stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        seen = ""
        end = time.monotonic() + 120
        while time.monotonic() < end and p.poll() is None:
            line = p.stdout.readline()
            seen += line
            if "poses/s" in line and " 0 poses" not in line:
                break
        assert "poses/s" in seen, seen
        assert len(_graph_pids(marker)) == 11, _graph_pids(marker)  # 4 capture, 4 segmentation, carving, tracker, recorder
        p.send_signal(signal.SIGINT)
        out, _ = p.communicate(timeout=90)
    finally:
        if p.poll() is None:  # a failed assertion: Ctrl-C, so that live takes its nodes down (a kill would orphan them)
            p.send_signal(signal.SIGINT)
            try:
                p.wait(60)
            except subprocess.TimeoutExpired:
                p.kill()
    out = seen + out
    try:
        assert p.returncode == 0, out
        assert "Traceback" not in out, out
        assert "stopped by SIGINT; the graph is down" in out, out
        assert "recorded into" in out and "/voxpose/body_pose" in out, out
        assert _gone(marker), f"left running: {_graph_pids(marker)}"
    finally:  # whatever failed, nothing of this graph outlives the test
        for pid in _graph_pids(marker):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
