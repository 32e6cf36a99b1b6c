"""Carving node: N silhouette topics -> voxpose/voxels (VoxelGrid) and voxpose/voxels/points.

Foundation version: it groups silhouettes with identical stamps into sets and publishes an empty
grid of the configured room volume per set. The lookup-table carving arrives with issue 9.
"""

from __future__ import annotations

from functools import partial

import numpy as np
from rclpy.node import Node
from sensor_msgs.msg import Image, PointCloud2, PointField

from voxpose_common.image_conversions import ImageFormatError, image_to_array
from voxpose_common.qos import RESULT_QOS, STAGE_INPUT_QOS, input_qos
from voxpose_common.rig import RigError, load_rig
from voxpose_common.ros_node import DropCounter, declare, run_node
from voxpose_common.stamps import stamp_to_ns
from voxpose_common.voxel_conversions import Grid, fill_point_cloud, grid_to_msg
from voxpose_msgs.msg import VoxelGrid


class CarvingNode(Node):
    """Subscribes every camera's silhouette, publishes one voxel grid per complete set."""

    def __init__(self) -> None:
        super().__init__("carving")
        rig_file = declare(self, "rig_file", "", "rig calibration file (contract section 2)")
        self.voxel_size = declare(self, "voxel_size", 0.05, "voxel edge length, metres")
        self.room_min = np.array(declare(self, "room_min", [-1.75, -1.75, 0.0], "room volume min corner, m"))
        self.room_max = np.array(declare(self, "room_max", [1.75, 1.75, 2.2], "room volume max corner, m"))
        self.frame_id = "world"
        self.drops = DropCounter(self)
        self.input_qos = input_qos(self, STAGE_INPUT_QOS)
        self.pending: dict[int, dict[str, np.ndarray]] = {}
        self.cameras: list[str] = []
        self.pub = self.create_publisher(VoxelGrid, "voxpose/voxels", RESULT_QOS)
        self.pub_points = self.create_publisher(PointCloud2, "voxpose/voxels/points", RESULT_QOS)
        if not rig_file:
            self.get_logger().error("no rig_file parameter: carving is idle until restarted with one")
            return
        try:
            rig = load_rig(rig_file)
        except RigError as exc:
            self.get_logger().error(f"bad rig file: {exc}; carving is idle")
            return
        self.frame_id = rig.frame_id
        self.cameras = rig.names
        self.subs = [
            self.create_subscription(Image, c.silhouette_topic.lstrip("/"), partial(self.on_silhouette, c.name), self.input_qos)
            for c in rig.cameras
        ]
        self.get_logger().info(f"carving {len(self.cameras)} cameras: {', '.join(self.cameras)}")

    def on_silhouette(self, camera: str, msg: Image) -> None:
        try:
            sil = image_to_array(msg, encodings=("mono8",))
        except ImageFormatError as exc:
            self.drops.drop("bad_silhouette", f"{camera}: {exc}")
            return
        t = stamp_to_ns(msg.header.stamp)
        frame = self.pending.setdefault(t, {})
        frame[camera] = sil
        if len(frame) == len(self.cameras):
            del self.pending[t]
            self.publish(msg.header.stamp)
        while len(self.pending) > 30:  # bounded memory
            self.pending.pop(min(self.pending))
            self.drops.drop("incomplete_set", "a silhouette set never completed")

    def publish(self, stamp) -> None:
        shape = np.maximum(np.ceil((self.room_max - self.room_min) / self.voxel_size).astype(int), 1)
        grid = Grid(np.zeros(tuple(shape), bool), self.room_min.astype(float), float(self.voxel_size),
                    cameras_used=list(self.cameras), cameras_expected=len(self.cameras))
        out = grid_to_msg(grid, VoxelGrid())
        out.header.stamp, out.header.frame_id = stamp, self.frame_id
        self.pub.publish(out)
        pts = fill_point_cloud(PointCloud2(), PointField, grid.centres())
        pts.header = out.header
        self.pub_points.publish(pts)


def main(args: list[str] | None = None) -> int:
    return run_node(CarvingNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
