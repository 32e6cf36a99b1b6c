"""Segmentation node, one per camera: image_raw -> silhouette (mono8, 255 = person)."""

from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import Image

from voxpose_common.image_conversions import ImageFormatError, fill_image, image_to_array
from voxpose_common.qos import RESULT_QOS, SENSOR_QOS, input_qos
from voxpose_common.ros_node import DropCounter, declare, run_node
from voxpose_segmentation.mean_difference import MeanDifferenceBackground


class SegmentationNode(Node):
    """Learns the empty scene from the first frames, then publishes a silhouette per frame."""

    def __init__(self) -> None:
        super().__init__("segmentation")
        n = declare(self, "training_frames", 20, "frames of the empty scene the background is learned from")
        thr = declare(self, "difference_threshold", 40.0, "per-channel difference (0-255) that makes a pixel foreground")
        self.background = MeanDifferenceBackground(n, thr)
        self.drops = DropCounter(self)
        self.input_qos = input_qos(self, SENSOR_QOS)
        self.frames = 0
        self.pub = self.create_publisher(Image, "silhouette", RESULT_QOS)
        self.sub = self.create_subscription(Image, "image_raw", self.on_image, self.input_qos)
        self.get_logger().info(f"segmentation on '{self.sub.topic_name}' -> '{self.pub.topic_name}', training on {n} frames")

    def on_image(self, msg: Image) -> None:
        try:
            img = image_to_array(msg)
        except ImageFormatError as exc:
            self.drops.drop("bad_image", str(exc))
            return
        self.frames += 1
        if not self.background.trained:
            self.background.train(img)
            if self.background.trained:
                self.get_logger().info(f"background learned from {self.background.training_frames} frames")
            return
        if self.background.mean is not None and self.background.mean.shape != img.shape:
            self.get_logger().warn(f"image size changed to {img.shape}: re-training")
            self.background.reset()
            self.background.train(img)
            return
        out = Image(header=msg.header)
        fill_image(out, self.background.apply(img), "mono8")
        self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    return run_node(SegmentationNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
