"""TF from the tracker node, seen by a tf2_msgs/TFMessage subscriber in this process: the rig's
cameras on /tf_static (transient local: a subscriber that comes late still gets them) and the
tracked body on /tf, each transform the BodyPose's own numbers; nothing for a pose without a
person. Also: the workspace's tf2_msgs is wire-identical to Jazzy's."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from graph_helpers import ROOT, executable
from voxpose_common.rig import STUDIO_VOLUME, load_rig
from voxpose_common.tf_frames import frame_of, joint_frame, part_frame

RIG = ROOT / "bags" / "slow" / "rig.yaml"


def test_tf2_msgs_is_wire_identical_to_jazzys() -> None:
    """The TFMessage in use (the compat package in wheels mode, else the system's) has the fields
    and the type hash (RIHS01) of Jazzy's tf2_msgs/msg/TFMessage."""
    from ament_index_python.packages import get_package_share_directory
    from rosbags.typesys import Stores, get_typestore
    from tf2_msgs.msg import TFMessage

    assert TFMessage.get_fields_and_field_types() == {"transforms": "sequence<geometry_msgs/TransformStamped>"}
    desc = json.loads((Path(get_package_share_directory("tf2_msgs")) / "msg" / "TFMessage.json").read_text())
    hashes = {h["type_name"]: h["hash_string"] for h in desc["type_hashes"]}
    assert hashes["tf2_msgs/msg/TFMessage"] == get_typestore(Stores.ROS2_JAZZY).hash_rihs01("tf2_msgs/msg/TFMessage")


def _grids(n: int) -> list:
    """n VoxelGrids of the slow recording's true body (its first person frames), then an empty one."""
    from voxpose_common.bag_io import read_topics
    from voxpose_common.voxel_conversions import Grid, grid_to_msg
    from voxpose_msgs.msg import VoxelGrid
    from voxpose_sim.record import spec_from_rig, truth_occupancy

    rig = load_rig(RIG)
    spec = spec_from_rig(rig)
    truth = read_topics(ROOT / "bags" / "slow", lambda t: t == "/ground_truth/body_pose")["/ground_truth/body_pose"]
    stamps = [t for t in sorted(truth) if truth[t].tracking_state != 0][:n]
    lo, hi = (np.array(v) for v in STUDIO_VOLUME)
    shape = tuple(int(v) for v in np.round((hi - lo) / 0.05))
    out = []
    for t in [*stamps, stamps[-1] + 66_666_667]:
        occ = truth_occupancy(spec, t, lo, shape, 0.05) if t in stamps else np.zeros(shape, bool)
        msg = grid_to_msg(Grid(occ, lo, 0.05, cameras_used=list(rig.names), cameras_expected=4), VoxelGrid())
        msg.header.frame_id = rig.frame_id
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t, 1_000_000_000)
        out.append(msg)
    return out


@pytest.mark.slow
def test_the_tracker_publishes_the_cameras_and_the_body_on_tf(domain_id, probe, start_node) -> None:
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from tf2_msgs.msg import TFMessage

    from voxpose_common.stamps import stamp_to_ns
    from voxpose_msgs.msg import BodyPose, VoxelGrid

    tracker = start_node([executable("voxpose_tracker", "tracker_node"), "--ros-args", "-p", f"rig_file:={RIG}",
                          "-p", "tf_prefix:=person/"], domain_id, "tracker")
    node = probe.node
    reliable = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE)
    poses: dict[int, BodyPose] = {}
    tf: dict[int, TFMessage] = {}
    node.create_subscription(BodyPose, "/voxpose/body_pose", lambda m: poses.__setitem__(stamp_to_ns(m.header.stamp), m),
                             reliable)
    node.create_subscription(TFMessage, "/tf", lambda m: tf.__setitem__(stamp_to_ns(m.transforms[0].header.stamp), m),
                             reliable)
    pub = node.create_publisher(VoxelGrid, "/voxpose/voxels", reliable)
    assert probe.spin_until(lambda: pub.get_subscription_count() > 0 and node.count_publishers("/tf") > 0, 30), \
        tracker.output()
    grids = _grids(12)
    for g in grids:
        pub.publish(g)
        probe.spin_until(lambda: False, 0.05)
    assert probe.spin_until(lambda: len(poses) == len(grids), 30), (len(poses), tracker.output())
    # /tf_static subscribed only now, after the tracker published it: transient local hands it over
    static: list[TFMessage] = []
    node.create_subscription(TFMessage, "/tf_static", static.append,
                             QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                                        durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert probe.spin_until(lambda: len(static) > 0 and len(tf) >= 3, 10), tracker.output()
    rig = load_rig(RIG)
    cams = {f.child: f for f in map(frame_of, static[0].transforms)}
    assert set(cams) == {c.frame_id for c in rig.cameras}
    for c in rig.cameras:
        f = cams[c.frame_id]
        assert f.parent == rig.frame_id == "world"
        x_w = np.array([0.3, -0.2, 1.1])
        np.testing.assert_allclose(f.apply(c.R @ x_w + c.T), x_w, atol=1e-9)  # x_c = R x_w + T inverted

    framed = [t for t, p in poses.items() if p.tracking_state in (BodyPose.STATE_TRACKING, BodyPose.STATE_INITIALIZING)]
    assert len(framed) >= len(grids) - 3 and set(tf) == set(framed)  # nothing for the empty grid's NO_PERSON
    assert poses[stamp_to_ns(grids[-1].header.stamp)].tracking_state == BodyPose.STATE_NO_PERSON
    for t in framed:
        pose, frames = poses[t], {f.child: f for f in map(frame_of, tf[t].transforms)}
        assert all(f.parent == "world" for f in frames.values())
        assert len(frames) == len(pose.joint_names) + len(pose.parts) > 0
        for name, p in zip(pose.joint_names, pose.joint_positions, strict=True):
            np.testing.assert_allclose(frames[joint_frame("person/", name)].translation, (p.x, p.y, p.z), atol=1e-6)
        for part in pose.parts:
            f = frames[part_frame("person/", part.name)]
            c, q = part.pose.position, part.pose.orientation
            np.testing.assert_allclose(f.translation, (c.x, c.y, c.z), atol=1e-6)
            assert abs(abs(float(np.dot(f.rotation, (q.w, q.x, q.y, q.z)))) - 1.0) < 1e-9
