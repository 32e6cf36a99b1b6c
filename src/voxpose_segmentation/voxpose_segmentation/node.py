"""Segmentation node, one per camera: image_raw -> silhouette (mono8, 255 = person, same header).

Learns the empty scene from the first `training_frames` frames (or loads a saved background
model), then classifies every pixel as background, shadow, highlight or foreground (Horprasert et
al.); foreground, cleaned up, is the silhouette. `method: opencv_mog2` uses OpenCV's MOG2 instead,
for comparison. ~/retrain (std_srvs/Trigger) learns the background again from the next frames; a
change of image size or encoding does so automatically. JPEG frames (image_transport compressed)
get the background model's settings for compressed input (`lossy_input`).

Learning takes a few hundred ms (four cameras at once stall two cores): it runs in a worker thread,
and the frames that arrive meanwhile wait in a backlog (`training_backlog` frames; unbounded when
lossless) that is segmented, in order, once the model is ready, instead of being lost.
"""

from __future__ import annotations

import time
from collections import deque
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
from rclpy.node import Node
from rclpy.timer import Timer
from sensor_msgs.msg import CompressedImage, Image
from std_srvs.srv import Trigger

from voxpose_common.image_conversions import (
    ImageFormatError,
    compressed_to_array,
    fill_image,
    image_to_array,
    silhouette_to_compressed,
)
from voxpose_common.params import param
from voxpose_common.qos import LOSSLESS_QOS, SENSOR_QOS, stage_qos
from voxpose_common.ros_node import DropCounter, LiveParameters, StageTimer, declare_params, run_node
from voxpose_segmentation.horprasert import (
    CLASS_COLOURS,
    COMPRESSED_INPUT,
    CleanupParams,
    HorprasertModel,
    HorprasertParams,
    Mog2Segmenter,
    clean_silhouette,
    for_lossy_input,
)
from voxpose_segmentation.learned import LearnedSegmenter

METHODS = ("horprasert", "opencv_mog2", "learned")


@dataclass
class SegmentationSettings:
    """The node's own parameters (the background model's and the clean-up's are their cores')."""

    method: str = param("horprasert", "horprasert (background model), opencv_mog2, or learned (MediaPipe's selfie "
                                      "segmentation: no empty frames needed)", choices=METHODS)
    training_frames: int = param(20, "frames of the empty scene to learn from (at least 2)")
    background_model: str = param("", "load the background model from this .npz if it exists")
    save_background_model: str = param("", "save the learned background model here (.npz)")
    publish_classes: bool = param(False, "publish ~/classes (rgb8 debug image)")
    training_backlog: int = param(60, "frames kept while the background model is being learned, segmented when it "
                                      "is ready (lossless: all)")
    learned_model: str = param("", "learned: the .tflite model (default: the one setup installs)")
    learned_threshold: float = param(0.5, "learned: person probability threshold")
    image_transport: str = param("raw", "raw: sensor_msgs/Image on image_raw; compressed: sensor_msgs/CompressedImage "
                                        "(JPEG or PNG) on image_raw/compressed", choices=("raw", "compressed"))
    lossy_input: str = param("auto", "the background model's settings for lossy input (COMPRESSED_INPUT, for each of "
                                     "its parameters left at the default): auto: when the frames arrive as JPEG; "
                                     "true: always (a camera whose driver decoded MJPG, say); false: never",
                             choices=("auto", "true", "false"))


class SegmentationNode(Node):
    """Background model of one camera, its silhouettes, and an optional debug image of the classes."""

    def __init__(self) -> None:
        super().__init__("segmentation")
        self.settings = declare_params(self, SegmentationSettings)
        self.method = self.settings.method
        self.training_frames = max(2, self.settings.training_frames)
        self.params = declare_params(self, HorprasertParams)
        self.lossy_params = for_lossy_input(self.params)
        self.lossy_mode = self.settings.lossy_input
        self.input_lossy = self.lossy_mode == "true"  # the latest frame's, as lossy_input says
        self.model_lossy: bool | None = None  # the settings the background model has (None: its own)
        self.live = LiveParameters(self)
        self.cleanup = declare_params(self, CleanupParams, live=self.live)
        self.model_file = self.settings.background_model
        self.save_file = self.settings.save_background_model
        self.publish_classes = self.settings.publish_classes
        self.input_qos, self.output_qos = stage_qos(self, SENSOR_QOS)
        backlog = self.settings.training_backlog
        self.backlog: deque = deque(maxlen=None if self.input_qos is LOSSLESS_QOS else max(1, backlog))
        self._worker = ThreadPoolExecutor(max_workers=1, thread_name_prefix="training")
        self._training: Future | None = None
        self._training_poll: Timer | None = None
        self._generation = 0  # a retrain discards a training already running
        self.drops = DropCounter(self)
        self.timer = StageTimer(f"segmentation {self.get_namespace().strip('/') or ''}".strip())
        self.learned_model = self.settings.learned_model
        self.learned_threshold = self.settings.learned_threshold
        self.segmenter: LearnedSegmenter | HorprasertModel | Mog2Segmenter | None = None
        if self.method == "learned":
            try:
                self.segmenter = LearnedSegmenter(self.learned_model or None, self.learned_threshold)
            except (FileNotFoundError, cv2.error) as exc:
                self.get_logger().error(f"learned segmentation unavailable ({exc}): using horprasert")
                self.method = "horprasert"
        self.training: list[np.ndarray] = []
        self.layout: tuple | None = None  # (shape, encoding) the model was learned on
        self.frames = 0
        self.pub = self.create_publisher(Image, "silhouette", self.output_qos)
        # the same silhouette as a 1-bit PNG (about 0.5 kB instead of 77 kB), encoded only while
        # somebody subscribes: what carving on another host reads (issue 18)
        self.pub_compressed = self.create_publisher(CompressedImage, "silhouette/compressed", self.output_qos)
        self.pub_classes = self.create_publisher(Image, "~/classes", 10) if self.publish_classes else None
        self.create_service(Trigger, "~/retrain", self.on_retrain)
        if self.model_file and Path(self.model_file).exists():
            try:
                self.segmenter = HorprasertModel.load(self.model_file, self.params)
                self.get_logger().info(f"background model loaded from {self.model_file}")
            except (OSError, KeyError, ValueError) as exc:
                self.get_logger().error(f"cannot load {self.model_file}: {exc}; learning from the stream")
        self.transport = self.settings.image_transport
        self.decode_timer = StageTimer(f"decode {self.get_namespace().strip('/')}".strip())
        if self.transport == "compressed":
            self.sub = self.create_subscription(CompressedImage, "image_raw/compressed", self.on_compressed,
                                                self.input_qos)
        else:
            self.sub = self.create_subscription(Image, "image_raw", self.on_image, self.input_qos)
        self.live.activate()  # the clean-up applies live; the rest is read at start-up
        self.get_logger().info(f"segmentation ({self.method}) on '{self.sub.topic_name}' -> '{self.pub.topic_name}'")

    def on_retrain(self, request, response):
        if self.method == "learned":
            response.success, response.message = True, "learned segmentation: nothing to learn"
            return response
        self.segmenter, self.training, self.layout = None, [], None
        self._generation += 1
        self.backlog.clear()
        response.success = True
        response.message = f"learning the background from the next {self.training_frames} frames"
        self.get_logger().info(response.message)
        return response

    def on_compressed(self, msg: CompressedImage) -> None:
        try:
            with self.decode_timer.measure():
                img = compressed_to_array(msg)
        except ImageFormatError as exc:
            self.drops.drop("bad_compressed_image", str(exc))
            return
        if self.lossy_mode == "auto":
            self.input_lossy = bytes(msg.data[:2]) == b"\xff\xd8"  # JPEG's start-of-image marker
        self.on_image(msg, img)

    def on_image(self, msg: Image | CompressedImage, img: np.ndarray | None = None) -> None:
        if img is None:
            try:
                img = image_to_array(msg)
            except ImageFormatError as exc:
                self.drops.drop("bad_image", str(exc))
                return
        if self._training is not None:  # learning in the worker: keep the frame for later
            if len(self.backlog) == self.backlog.maxlen:
                self.drops.drop("training_backlog_full", "background still being learned: oldest waiting frame dropped")
            self.backlog.append((msg, img))
            return
        self._drain_backlog()
        self._handle(msg, img)

    def _handle(self, msg: Image, img: np.ndarray) -> None:
        layout = (img.shape, "mono" if img.ndim == 2 else "colour")
        if self.segmenter is not None and getattr(self.segmenter, "shape", img.shape[:2]) != img.shape[:2]:
            self.get_logger().warn(f"image size changed to {img.shape[1]}x{img.shape[0]}: learning the background again")
            self.segmenter, self.training = None, []
        if self.segmenter is None:
            if self.training and self.layout != layout:
                self.get_logger().warn("image size or encoding changed during training: starting again")
                self.training = []
            self.layout = layout
            self.training.append(img)
            if len(self.training) >= self.training_frames:
                self._start_training()
            return
        if self.layout is not None and self.layout != layout:
            self.get_logger().warn("image encoding changed: learning the background again")
            self.segmenter, self.training, self.layout = None, [img], layout
            return
        if isinstance(self.segmenter, HorprasertModel) and self.model_lossy != self.input_lossy:
            self._use_settings(self.segmenter, self.input_lossy)
        self.frames += 1
        with self.timer.measure():
            self._segment(msg, img)

    def _use_settings(self, model: HorprasertModel, lossy: bool) -> None:
        """The parameters for lossy input or the declared ones (a loaded model, or input whose kind
        changed: the classification's part; a model learned here had them from the start)."""
        if lossy:
            changed = {k: getattr(self.lossy_params, k) for k in COMPRESSED_INPUT
                       if getattr(self.lossy_params, k) != getattr(self.params, k)}
            why = "JPEG frames" if self.lossy_mode == "auto" else "lossy_input true"
            self.get_logger().info(f"lossy input ({why}): the settings for compressed input"
                                   + (f" ({', '.join(f'{k} {v}' for k, v in changed.items())})" if changed else ""))
        elif self.model_lossy:
            self.get_logger().info("lossless input: the declared settings")
        if model.p is not self._params_for(lossy):  # (a model learned here has them already)
            model.set_params(self._params_for(lossy))
        self.model_lossy = lossy

    def _params_for(self, lossy: bool) -> HorprasertParams:
        return self.lossy_params if lossy else self.params

    def _segment(self, msg: Image, img) -> None:
        seg = self.segmenter
        if seg is None:  # not learned yet: the frame waits in the backlog
            return
        try:
            classify = getattr(seg, "classify", None)  # the background model's classes (debug image)
            if self.pub_classes is not None and classify is not None:
                classes = classify(img)
                fg = classes == 3
                dbg = Image(header=msg.header)
                fill_image(dbg, CLASS_COLOURS[classes], "rgb8")
                self.pub_classes.publish(dbg)
            else:
                fg = seg.foreground(img)
        except ValueError as exc:
            self.drops.drop("model_mismatch", str(exc))
            return
        sil = clean_silhouette(fg, self.cleanup)
        out = Image(header=msg.header)
        fill_image(out, sil, "mono8")
        self.pub.publish(out)
        if self.pub_compressed.get_subscription_count() > 0:
            self.pub_compressed.publish(silhouette_to_compressed(CompressedImage(header=msg.header), sil))

    def _learn(self, frames: np.ndarray, lossy: bool):
        """The background model of frames (runs in the worker thread; numpy releases the GIL)."""
        t0 = time.perf_counter()
        seg = HorprasertModel(self._params_for(lossy)) if self.method == "horprasert" else Mog2Segmenter()
        seg.train(frames)
        self._training_ms = 1000.0 * (time.perf_counter() - t0)
        return seg

    def _start_training(self) -> None:
        frames = np.stack(self.training)
        self.training = []
        self._training = self._worker.submit(self._learn, frames, self.input_lossy)
        self._training_generation = self._generation
        self._training_frames = len(frames)
        self._training_poll = self.create_timer(0.005, self._poll_training)

    def _poll_training(self) -> None:
        if self._training is None or not self._training.done():
            return
        future, self._training = self._training, None
        if self._training_poll is not None:
            self.destroy_timer(self._training_poll)
        if self._training_generation != self._generation:  # retrained meanwhile
            self.backlog.clear()
            return
        try:
            seg = future.result()
        except (ValueError, MemoryError) as exc:
            self.drops.drop("training_failed", f"learning the background failed: {exc}; learning again")
            self.layout = None
            self.backlog.clear()
            return
        self.segmenter, self.model_lossy = seg, None
        self.get_logger().info(f"background learned from {self._training_frames} frames ({self.method}) in "
                               f"{self._training_ms:.0f} ms; {len(self.backlog)} frames waited")
        if self.save_file and isinstance(seg, HorprasertModel):
            seg.save(self.save_file)
            self.get_logger().info(f"background model saved to {self.save_file}")
        self._drain_backlog()

    def _drain_backlog(self) -> None:
        """Segment the frames that came while the model was being learned, oldest first."""
        while self.backlog and self._training is None:
            self._handle(*self.backlog.popleft())

    def destroy_node(self) -> None:
        self._worker.shutdown(wait=True, cancel_futures=True)
        self.timer.print_summary()
        if self.transport == "compressed":
            self.decode_timer.print_summary()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(SegmentationNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
