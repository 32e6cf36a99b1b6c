"""Tracker node: voxpose/voxels -> voxpose/body_pose and voxpose/body_markers.

Foundation version: reports STATE_NO_PERSON for an empty grid and STATE_INITIALIZING otherwise;
acquisition (issue 5) and the extended Kalman filter (issue 6) fill in the parts and joints.
"""

from __future__ import annotations

from rclpy.node import Node
from visualization_msgs.msg import MarkerArray

from voxpose_common.qos import STAGE_INPUT_QOS, stage_qos
from voxpose_common.ros_node import DropCounter, declare, run_node
from voxpose_common.voxel_conversions import msg_to_grid
from voxpose_msgs.msg import BodyPose, VoxelGrid


class TrackerNode(Node):
    """One BodyPose per VoxelGrid, with the grid's stamp and frame."""

    def __init__(self) -> None:
        super().__init__("tracker")
        self.min_voxels = declare(self, "min_voxels", 20, "fewer occupied voxels than this: no person in view")
        self.drops = DropCounter(self)
        self.input_qos, self.output_qos = stage_qos(self, STAGE_INPUT_QOS)
        self.pub = self.create_publisher(BodyPose, "voxpose/body_pose", self.output_qos)
        self.pub_markers = self.create_publisher(MarkerArray, "voxpose/body_markers", self.output_qos)
        self.sub = self.create_subscription(VoxelGrid, "voxpose/voxels", self.on_voxels, self.input_qos)

    def on_voxels(self, msg: VoxelGrid) -> None:
        try:
            grid = msg_to_grid(msg)
        except ValueError as exc:
            self.drops.drop("bad_grid", str(exc))
            return
        n = int(grid.occupancy.sum())
        pose = BodyPose(header=msg.header)
        pose.voxel_count = n
        pose.cameras_used = len(grid.cameras_used)
        pose.tracking_state = BodyPose.STATE_NO_PERSON if n < self.min_voxels else BodyPose.STATE_INITIALIZING
        self.pub.publish(pose)
        self.pub_markers.publish(MarkerArray())


def main(args: list[str] | None = None) -> int:
    return run_node(TrackerNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
