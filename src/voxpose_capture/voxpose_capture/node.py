"""Capture node: one camera (a V4L2 device, a stream or a video file, through OpenCV) ->
`image_raw` (sensor_msgs/Image), `camera_info` (from the rig file) and optionally
`image_raw/compressed` (JPEG, as image_transport's compressed plugin), in the camera's namespace.

Run it like the segmentation node: `capture_node --ros-args -r __ns:=/cam0 -p source:=/dev/video0
-p rig_file:=rig.yaml`. The camera's name is the namespace's last part unless `camera` is set.
Frames are read in a thread of their own and published at once with sensor-data QoS: a slow
subscriber loses frames, it never makes the camera queue them. A source that fails is retried
with back-off; a bad frame is dropped and counted; nothing makes the node exit but a file that
ends with `exit_when_done` (or Ctrl-C).
"""

from __future__ import annotations

import sys
import threading
import time
from dataclasses import dataclass

import cv2
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import CameraInfo, CompressedImage, Image

from voxpose_capture.frame_size import SizeMismatch, fit_note, fit_to_rig
from voxpose_capture.source import CaptureSettings, Event, Frame, SourceError, VideoSource, parse_source
from voxpose_common.breakdown import Breakdown
from voxpose_common.image_conversions import fill_image
from voxpose_common.params import param
from voxpose_common.qos import LOSSLESS_QOS, SENSOR_QOS
from voxpose_common.rig import RigError, load_rig
from voxpose_common.ros_node import DropCounter, StageTimer, declare_params, run_node
from voxpose_common.stamps import ns_to_sec_nanosec
from voxpose_common.text import counted

# how each event of a source is logged (the first of a kind always shows, then every 5 s)
LEVELS = {"opened": "info", "open_failed": "error", "ended": "warn", "looped": "info", "bad_frame": "error",
          "skipped": "warn", "finished": "info"}


@dataclass
class CaptureParams:
    """The capture node's parameters."""

    source: str = param("", "a V4L2 device (index or /dev/videoN), a stream URL or a video file", dynamic_typing=True)
    rig_file: str = param("", "rig file: camera_info, frame id and image size of the camera")
    camera: str = param("", "the camera's name in the rig (default: the namespace)")
    width: int = param(0, "width to ask of a device (0: its default)")
    height: int = param(0, "height to ask of a device (0: its default)")
    fps: float = param(0.0, "frame rate to ask of a device (0: its default)")
    pixel_format: str = param("", "FOURCC to ask of a device, e.g. MJPG or YUYV")
    encoding: str = param("rgb8", "image_raw encoding: rgb8 or bgr8")
    publish_compressed: bool = param(False, "also publish image_raw/compressed (JPEG)")
    jpeg_quality: int = param(90, "JPEG quality of image_raw/compressed, 1-100")
    rate: float = param(1.0, "files: playback rate factor (0: as fast as it decodes)")
    loop: bool = param(False, "files: play again at the end (stamps keep increasing)")
    start_stamp: float = param(0.0, "files: stamp of the first frame, s since the epoch (0: now); give every camera "
                                    "the same to get synchronised sets")
    start_time: float = param(0.0, "files: wall-clock time at which frame 0 is due, s since the epoch (0: when "
                                   "opened); a common one plays files in step")
    wait_for_subscribers: float = param(0.0, "files: seconds to wait for a subscriber on image_raw before the first "
                                             "frame")
    settle: float = param(0.0, "files: seconds to wait after that (discovery)")
    exit_when_done: bool = param(False, "shut down when a file (without loop) ends")
    lossless: bool = param(False, "offline: reliable KEEP_ALL out, and a file skips no frame")


class CaptureNode(Node):
    """Publishes one camera's frames, stamped at capture time (files: start + i / fps)."""

    def __init__(self) -> None:
        super().__init__("capture")
        cv2.setNumThreads(1)  # one camera a process, several processes on few cores
        p = declare_params(self, CaptureParams)
        source, rig_file = str(p.source), p.rig_file
        self.camera = p.camera or self.get_namespace().strip("/").split("/")[-1]
        settings = CaptureSettings(width=p.width, height=p.height, fps=p.fps, pixel_format=p.pixel_format)
        self.encoding, self.compressed, self.jpeg_quality = p.encoding, p.publish_compressed, p.jpeg_quality
        rate, loop, start_stamp, start_time = p.rate, p.loop, p.start_stamp, p.start_time
        self.wait_s, self.settle_s = p.wait_for_subscribers, p.settle
        self.exit_when_done, lossless = p.exit_when_done, p.lossless
        self.drops = DropCounter(self)
        self.timer = StageTimer(f"capture {self.camera}")
        self.breakdown = Breakdown(f"capture {self.camera}")
        self.counts = {"published": 0, "skipped": 0, "reconnects": 0}
        self._last_log: dict[str, float] = {}
        qos = LOSSLESS_QOS if lossless else SENSOR_QOS
        self.pub = self.create_publisher(Image, "image_raw", qos)
        self.pub_info = self.create_publisher(CameraInfo, "camera_info", qos)
        self.pub_jpeg = self.create_publisher(CompressedImage, "image_raw/compressed", qos) if self.compressed else None
        self.info: CameraInfo | None = None
        self.size: tuple[int, int] | None = None
        self._fit_logged = ""  # the codec-padding note last logged
        self.frame_id = f"{self.camera}_optical_frame"
        self.stop = threading.Event()
        if self.encoding not in ("rgb8", "bgr8"):
            self.get_logger().error(f"encoding must be rgb8 or bgr8, not {self.encoding!r}: using rgb8")
            self.encoding = "rgb8"
        if rig_file:
            self._camera_from_rig(rig_file)
        else:
            self.get_logger().warn("no rig_file: no camera_info, frame id " + self.frame_id + ", any image size")
        try:
            spec = parse_source(source)
        except SourceError as exc:
            self.get_logger().error(f"{exc}: nothing to capture")
            return
        self.source = VideoSource(spec, settings, rate=rate, loop=loop, lossless=lossless,
                                  start_stamp_ns=int(round(start_stamp * 1e9)) if start_stamp > 0 else None,
                                  start_time_ns=int(round(start_time * 1e9)) if start_time > 0 else None)
        self.create_timer(10.0, self.breakdown.callback("report timer", self.report))
        self._thread = threading.Thread(target=self._capture, daemon=True)
        self._thread.start()

    def _camera_from_rig(self, rig_file: str) -> None:
        try:
            spec = load_rig(rig_file).camera(self.camera)
        except RigError as exc:
            self.get_logger().error(f"{exc}: no camera_info, any image size")
            return
        except KeyError:
            self.get_logger().error(f"camera {self.camera!r} is not in {rig_file}: no camera_info, any image size")
            return
        info = CameraInfo()
        fields = spec.camera_info_fields()
        info.width, info.height, info.distortion_model = fields["width"], fields["height"], fields["distortion_model"]
        info.d = [float(v) for v in fields["d"]]
        info.k = [float(v) for v in fields["k"]]
        info.r = [float(v) for v in fields["r"]]
        info.p = [float(v) for v in fields["p"]]
        info.header.frame_id = spec.frame_id
        self.info, self.size, self.frame_id = info, (spec.width, spec.height), spec.frame_id

    def _log(self, event: Event) -> None:
        now = time.monotonic()
        if event.kind in ("opened", "finished", "looped") or now - self._last_log.get(event.kind, -1e9) >= 5.0:
            self._last_log[event.kind] = now
            level = LEVELS.get(event.kind, "info")
            # one call site per severity: rclpy refuses a severity change at one site
            if level == "error":
                self.get_logger().error(event.message)
            elif level == "warn":
                self.get_logger().warning(event.message)
            else:
                self.get_logger().info(event.message)

    def _wait_for_subscribers(self) -> None:
        end = time.monotonic() + self.wait_s
        while self.wait_s > 0 and time.monotonic() < end and not self.stop.is_set():
            if self.pub.get_subscription_count() > 0:
                break
            time.sleep(0.05)
        if self.settle_s > 0:
            self.stop.wait(self.settle_s)

    def _capture(self) -> None:
        try:
            if self.source.spec.kind == "file":
                self._wait_for_subscribers()
            for item in self.source.run(lambda: self.stop.is_set() or not rclpy.ok(context=self.context)):
                if isinstance(item, Frame):
                    t0 = time.perf_counter()
                    self.breakdown.add("read", item.read_s)
                    self.publish(item)
                    # the capture cost of a frame: reading and decoding, converting, publishing
                    self.timer.add(item.read_s + time.perf_counter() - t0)
                    continue
                if item.kind == "skipped":
                    self.counts["skipped"] += item.count
                if item.kind in ("ended", "open_failed") and self.source.spec.live:
                    self.counts["reconnects"] += 1
                if item.kind == "bad_frame":
                    self.drops.drop("bad_frame", item.message)
                else:
                    self._log(item)
        except Exception as exc:  # noqa: BLE001 - a capture failure is logged, never a crash
            self.get_logger().error(f"capture stopped: {type(exc).__name__}: {exc}")
        if self.exit_when_done and not self.stop.is_set():
            self.get_logger().info(f"done: {counted(self.counts['published'], 'frame')} published")
            rclpy.try_shutdown(context=self.context)

    def publish(self, frame: Frame) -> None:
        """The frame on image_raw; camera_info and image_raw/compressed while somebody subscribes."""
        start = time.monotonic()
        h, w = frame.image.shape[:2]
        image = frame.image
        if self.size is not None and (w, h) != self.size:
            try:
                note = fit_note(self.camera, (w, h), self.size)
            except SizeMismatch:
                self.drops.drop("wrong_size", f"{self.camera}: the source gives {w}x{h}, the rig says "
                                f"{self.size[0]}x{self.size[1]} (set width/height, or calibrate at this size)")
                return
            if note and note != self._fit_logged:
                self.get_logger().warn(note)
                self._fit_logged = note
            image = fit_to_rig(image, *self.size)
        sec, nanosec = ns_to_sec_nanosec(frame.stamp_ns)
        msg = Image()
        msg.header.stamp.sec, msg.header.stamp.nanosec = sec, nanosec
        msg.header.frame_id = self.frame_id
        bd = self.breakdown
        with bd.section("publish image_raw"):
            # cvtColor: 0.07 ms at 320x240, against 1.3 ms for a reversed-channel copy
            fill_image(msg, cv2.cvtColor(image, cv2.COLOR_BGR2RGB) if self.encoding == "rgb8" else image,
                       self.encoding)
            self.pub.publish(msg)
        published = time.monotonic()
        if self.info is not None and self.pub_info.get_subscription_count():
            with bd.section("publish camera_info"):
                self.info.header.stamp = msg.header.stamp
                self.pub_info.publish(self.info)
        if self.pub_jpeg is not None and self.pub_jpeg.get_subscription_count():
            self._publish_jpeg(msg, image, frame.index)
        self.counts["published"] += 1
        bd.frame(frame.stamp_ns, start, published)

    def _publish_jpeg(self, msg: Image, image, index: int) -> None:
        assert self.pub_jpeg is not None
        with self.breakdown.section("publish image_raw/compressed"):
            ok, data = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, int(self.jpeg_quality)])
            if ok:
                jpeg = CompressedImage()
                jpeg.header = msg.header
                jpeg.format = "bgr8; jpeg compressed bgr8"
                jpeg.data = data.tobytes()
                self.pub_jpeg.publish(jpeg)
            else:
                self.drops.drop("jpeg_failed", f"{self.camera}: frame {index} could not be JPEG-encoded")

    def report(self) -> None:
        self.get_logger().info(f"published {self.counts['published']}, skipped {self.counts['skipped']}, "
                               f"reconnects {self.counts['reconnects']}, dropped {dict(self.drops.counts)}")

    def destroy_node(self) -> None:
        self.stop.set()
        thread = getattr(self, "_thread", None)
        if thread is not None:
            thread.join(timeout=2.0)
        self.timer.print_summary()
        self.breakdown.print_summary()
        print(f"[capture {self.camera}] final: published {self.counts['published']}, skipped {self.counts['skipped']}, "
              f"reconnects {self.counts['reconnects']}, dropped {dict(self.drops.counts)}", file=sys.stderr, flush=True)
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(CaptureNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
