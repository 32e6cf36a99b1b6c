"""Segmentation node, one per camera: image_raw -> silhouette (mono8, 255 = person, same header).

Learns the empty scene from the first `training_frames` frames (or loads a saved background
model), then classifies every pixel as background, shadow, highlight or foreground (Horprasert et
al.); foreground, cleaned up, is the silhouette. `method: opencv_mog2` uses OpenCV's MOG2 instead,
for comparison. ~/retrain (std_srvs/Trigger) learns the background again from the next frames;
frames of another size or encoding than the background's are dropped (`layout_mismatch`) unless
`relearn_after` of them come in a row. JPEG frames (image_transport compressed) get the background
model's settings for compressed input (`lossy_input`).

`method: person` (BlazePose, voxpose_segmentation.person; no training frames) publishes the model's
mask as the silhouette and the person's 2D keypoints on `keypoints` (voxpose_msgs/Keypoints2D, the
image's header; an empty one, score 0, when no person is found); its `person.*` parameters are the
model's. A model file that is missing or unreadable ends the node at start, in one error line.

Hostile input: with `rig_file`, every frame must be the rig camera's size (the camera is the
namespace's last part), else at most `max_image_pixels`; both are checked before the data is read
or decoded (a PNG's or JPEG's size from its header), and a frame that cannot be read is a counted
drop, never an exception out of a callback.

The stream's state machine (training in a worker thread, the backlog of frames that arrive
meanwhile, retrain, the settings for lossy input) is `voxpose_segmentation.background`; this node
declares the parameters, converts the messages, and publishes and logs what that core reports.
"""

from __future__ import annotations

import sys
import time
from contextlib import nullcontext
from dataclasses import dataclass

from rclpy.node import Node
from rclpy.timer import Timer
from sensor_msgs.msg import CompressedImage, Image
from std_srvs.srv import Trigger

from voxpose_common.breakdown import Breakdown
from voxpose_common.image_conversions import (
    DEFAULT_MAX_PIXELS,
    ImageFormatError,
    ImageSizeError,
    fill_image,
    frame_to_array,
    silhouette_to_compressed,
)
from voxpose_common.params import param
from voxpose_common.qos import LOSSLESS_QOS, SENSOR_QOS, stage_qos
from voxpose_common.rig import RigError, load_rig
from voxpose_common.ros_node import DropCounter, LiveParameters, StageTimer, StartError, declare_params, run_node
from voxpose_common.stamps import stamp_to_ns
from voxpose_msgs.msg import Keypoints2D
from voxpose_segmentation.background import StreamParams, StreamSegmenter
from voxpose_segmentation.cleanup import CleanupParams
from voxpose_segmentation.horprasert import CLASS_COLOURS, HorprasertParams
from voxpose_segmentation.person import PersonParams, PersonResult, keypoints_of
from voxpose_segmentation.segmented import Segmented
from voxpose_segmentation.tflite_model import ModelFileError


@dataclass
class SegmentationSettings:
    """The node's own parameters (the stream's, the background model's and the clean-up's are
    their cores')."""

    publish_classes: bool = param(False, "publish ~/classes (rgb8 debug image of the pixel classes)")
    image_transport: str = param("raw", "raw: sensor_msgs/Image on image_raw; compressed: sensor_msgs/CompressedImage "
                                        "(JPEG or PNG) on image_raw/compressed", choices=("raw", "compressed"))
    rig_file: str = param("", "rig file (path): the camera's image size, which every frame must have (the camera "
                              "is the namespace's last part; empty: any size up to max_image_pixels)")
    max_image_pixels: int = param(DEFAULT_MAX_PIXELS, "largest frame accepted when the rig gives no size, pixels "
                                                      "(width x height; default 4096 x 4096)", minimum=1)


class SegmentationNode(Node):
    """Background model of one camera, its silhouettes, and an optional debug image of the classes."""

    def __init__(self) -> None:
        super().__init__("segmentation")
        self.settings = declare_params(self, SegmentationSettings)
        stream = declare_params(self, StreamParams)
        self.params = declare_params(self, HorprasertParams)
        self.live = LiveParameters(self)
        self.cleanup = declare_params(self, CleanupParams, live=self.live)
        person = declare_params(self, PersonParams, "person")
        self.input_qos, self.output_qos = stage_qos(self, SENSOR_QOS)
        self.drops = DropCounter(self)
        self.camera = self.get_namespace().strip("/").split("/")[-1]
        self.shape = self._rig_shape(self.settings.rig_file)  # (height, width) every frame must have, or None
        self.max_pixels = self.settings.max_image_pixels
        try:
            self.core = StreamSegmenter(stream, self.params, self.cleanup, lossless=self.input_qos is LOSSLESS_QOS,
                                        classes=self.settings.publish_classes, person=person)
        except ModelFileError as exc:
            raise StartError(f"segmentation method {stream.method}: {exc}") from exc
        self._training_poll: Timer | None = None
        self._start = time.monotonic()  # when the callback of the frame being segmented began
        ns = self.get_namespace().strip("/")
        self.timer = StageTimer(f"segmentation {ns}".strip())
        self.breakdown = Breakdown(f"segmentation {ns}".strip())
        # method person: the model's own steps, each frame (the detector only on the frames it ran)
        self.person_timers = {step: StageTimer(f"person {step} {ns}".strip()) for step in ("detector", "landmarks",
                                                                                          "mask")}
        self.pub_keypoints = (self.create_publisher(Keypoints2D, "keypoints", self.output_qos)
                              if self.core.keypoints else None)
        self.pub = self.create_publisher(Image, "silhouette", self.output_qos)
        # the same silhouette as a 1-bit PNG (about 0.5 kB instead of 77 kB), encoded only while
        # somebody subscribes: what carving on another host reads (issue 18)
        self.pub_compressed = self.create_publisher(CompressedImage, "silhouette/compressed", self.output_qos)
        self.pub_classes = self.create_publisher(Image, "~/classes", 10) if self.settings.publish_classes else None
        self.create_service(Trigger, "~/retrain", self.breakdown.callback("retrain", self.on_retrain))
        self._report()
        self.transport = self.settings.image_transport
        self.decode_timer = StageTimer(f"decode {self.get_namespace().strip('/')}".strip())
        if self.transport == "compressed":
            self.sub = self.create_subscription(CompressedImage, "image_raw/compressed",
                                                self.breakdown.callback("image", self.on_compressed), self.input_qos)
        else:
            self.sub = self.create_subscription(Image, "image_raw", self.breakdown.callback("image", self.on_image),
                                                self.input_qos)
        self.live.activate()  # the clean-up applies live; the rest is read at start-up
        also = f" and '{self.pub_keypoints.topic_name}'" if self.pub_keypoints is not None else ""
        self.get_logger().info(f"segmentation ({self.core.method}) on '{self.sub.topic_name}' -> "
                               f"'{self.pub.topic_name}'{also}")

    def _rig_shape(self, rig_file: str) -> tuple[int, int] | None:
        """The rig camera's (height, width), or None (no rig_file, or the camera is not in it)."""
        if not rig_file:
            return None
        try:
            spec = load_rig(rig_file).camera(self.camera)
        except RigError as exc:
            self.get_logger().error(f"{exc}: frames of any size up to {self.settings.max_image_pixels} pixels")
            return None
        except KeyError:
            self.get_logger().error(f"camera {self.camera!r} is not in {rig_file}: frames of any size up to "
                                    f"{self.settings.max_image_pixels} pixels")
            return None
        self.get_logger().info(f"{self.camera}: {spec.width}x{spec.height} frames (the rig's)")
        return int(spec.height), int(spec.width)

    def on_retrain(self, request, response):
        response.success, response.message = self.core.retrain()
        self._after([])
        return response

    def on_compressed(self, msg: CompressedImage) -> None:
        self._on_frame(msg, "bad_compressed_image", self.decode_timer)

    def on_image(self, msg: Image) -> None:
        self._on_frame(msg, "bad_image")

    def _on_frame(self, msg: Image | CompressedImage, bad: str, timer: StageTimer | None = None) -> None:
        """A frame of the expected size (read, or decoded, only then) to the core; a drop otherwise."""
        self._start = time.monotonic()
        try:
            with timer.measure() if timer is not None else nullcontext(), self.breakdown.section("convert"):
                img, jpeg = frame_to_array(msg, self.shape, self.max_pixels)
        except ImageSizeError as exc:
            self.drops.drop(exc.reason, str(exc))
            return
        except ImageFormatError as exc:
            self.drops.drop(bad, str(exc))
            return
        with self.breakdown.section("core"):
            done = self.core.push(msg.header, img, jpeg=jpeg, stamp=stamp_to_ns(msg.header.stamp) * 1e-9)
        self._after(done)

    def _poll_training(self) -> None:
        self._start = time.monotonic()
        self._after(self.core.poll())

    def _after(self, done: list[Segmented]) -> None:
        """Publish what the core segmented, log what it reports, and poll a training it runs."""
        self._report()
        for seg in done:
            self._publish(seg)
        if self.core.training and self._training_poll is None:
            self._training_poll = self.create_timer(0.005, self.breakdown.callback("training timer",
                                                                                   self._poll_training))
        elif not self.core.training and self._training_poll is not None:
            self.destroy_timer(self._training_poll)
            self._training_poll = None

    def _report(self) -> None:
        log = self.get_logger()
        for e in self.core.take_events():
            if e.level == "drop":
                self.drops.drop(e.reason, e.text)
            elif e.level == "error":
                log.error(e.text)
            elif e.level == "warn":
                log.warn(e.text)
            else:
                log.info(e.text)

    def _publish(self, seg: Segmented) -> None:
        t0 = time.perf_counter()
        bd = self.breakdown
        if self.pub_classes is not None and seg.classes is not None:
            with bd.section("publish ~/classes"):
                dbg = Image(header=seg.tag)
                fill_image(dbg, CLASS_COLOURS[seg.classes], "rgb8")
                self.pub_classes.publish(dbg)
        if seg.person is not None:  # before the silhouette: the tracker has them when the grid comes
            with bd.section("publish keypoints"):
                self._publish_keypoints(seg.tag, seg.person)
        with bd.section("publish silhouette"):
            out = Image(header=seg.tag)
            fill_image(out, seg.silhouette, "mono8")
            self.pub.publish(out)
        if self.pub_compressed.get_subscription_count() > 0:
            with bd.section("publish silhouette/compressed"):
                self.pub_compressed.publish(silhouette_to_compressed(CompressedImage(header=seg.tag), seg.silhouette))
        self.timer.add(seg.seconds + time.perf_counter() - t0)
        bd.frame(stamp_to_ns(seg.tag.stamp), self._start)

    def _publish_keypoints(self, header, result: PersonResult) -> None:
        """The frame's keypoints (empty without a person) and the model's step timings."""
        kp = keypoints_of(result)
        if self.pub_keypoints is not None:
            self.pub_keypoints.publish(Keypoints2D(header=header, names=kp.names, u=kp.u.tolist(), v=kp.v.tolist(),
                                                   confidence=kp.confidence.tolist(), score=kp.score, model=kp.model))
        for step, timer in self.person_timers.items():
            if step != "detector" or result.detected:
                timer.add(result.timings_ms.get(step, 0.0) / 1000.0)

    def destroy_node(self) -> None:
        self.core.shutdown()
        self.timer.print_summary()
        self.breakdown.print_summary()
        person = self.core.person_model
        model = person.counts if person is not None else None
        if model is not None:
            for timer in self.person_timers.values():
                timer.print_summary()
            print(f"[segmentation {self.get_namespace().strip('/')}] person: {model.frames} frames, {model.found} "
                  f"with a person, {model.not_found} without; detector ran {model.detector_runs} times, landmarks "
                  f"{model.landmark_runs}", file=sys.stderr, flush=True)
        if self.transport == "compressed":
            self.decode_timer.print_summary()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(SegmentationNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
