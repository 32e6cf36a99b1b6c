"""BodyPose and VoxelGrid written into an mcap rosbag2 with rosbags read back field for field:
by rosbags, by rclpy's deserializer, and by the third-party mcap reader."""

from __future__ import annotations

import numpy as np
import yaml

from voxpose_common.bag_io import BagWriter, make_msg, open_reader
from voxpose_common.voxel_conversions import Grid, grid_to_msg, msg_to_grid


def _pose():
    part = make_msg("voxpose_msgs/msg/BodyPart", name="thigh_left", id=6, shape=1, voxel_count=42, measured=True,
                    covariance_diagonal=np.arange(9, dtype=np.float64) * 1e-4)
    part.pose.position.x, part.pose.position.y, part.pose.position.z = 0.1, -0.2, 0.7
    part.pose.orientation.w, part.pose.orientation.z = np.sqrt(0.5), np.sqrt(0.5)
    part.half_lengths.x, part.half_lengths.y, part.half_lengths.z = 0.07, 0.08, 0.21
    pose = make_msg("voxpose_msgs/msg/BodyPose", tracking_state=2, parts=[part], joint_names=["head", "neck"],
                    region_names=["arm_left", "leg_left"], region_levels=np.array([3, 2], np.uint8),
                    head_score=0.75, voxel_count=400, unexplained_fraction=0.03, cameras_used=4)
    pose.header.stamp.sec, pose.header.stamp.nanosec, pose.header.frame_id = 12, 345, "world"
    pose.joint_positions = [make_msg("geometry_msgs/msg/Point", x=0.0, y=0.1, z=1.7),
                            make_msg("geometry_msgs/msg/Point", x=0.0, y=0.1, z=1.55)]
    return pose


def _grid():
    rng = np.random.default_rng(3)
    occ = rng.random((7, 5, 9)) > 0.6
    grid = Grid(occ, np.array([-1.0, -0.5, 0.0]), 0.05, labels=rng.integers(0, 10, occ.sum()).astype(np.uint8),
                cameras_used=["cam0", "cam2", "cam3"], cameras_expected=4)
    msg = grid_to_msg(grid, make_msg("voxpose_msgs/msg/VoxelGrid"))
    msg.occupancy = np.frombuffer(msg.occupancy, np.uint8).copy()  # rosbags wants ndarrays
    msg.labels = np.frombuffer(msg.labels, np.uint8).copy()
    msg.header.stamp.sec, msg.header.frame_id = 12, "world"
    return grid, msg


def _check_pose(p) -> None:
    assert p.header.stamp.sec == 12 and p.header.stamp.nanosec == 345 and p.header.frame_id == "world"
    assert p.tracking_state == 2 and list(p.joint_names) == ["head", "neck"]
    assert [(q.x, q.y, q.z) for q in p.joint_positions] == [(0.0, 0.1, 1.7), (0.0, 0.1, 1.55)]
    assert list(p.region_names) == ["arm_left", "leg_left"] and list(p.region_levels) == [3, 2]
    assert abs(p.head_score - 0.75) < 1e-6 and p.voxel_count == 400 and p.cameras_used == 4
    (part,) = p.parts
    assert part.name == "thigh_left" and part.id == 6 and part.shape == 1 and part.voxel_count == 42 and part.measured
    assert (part.pose.position.x, part.pose.position.y, part.pose.position.z) == (0.1, -0.2, 0.7)
    assert abs(part.pose.orientation.w - np.sqrt(0.5)) < 1e-15 and abs(part.pose.orientation.z - np.sqrt(0.5)) < 1e-15
    assert (part.half_lengths.x, part.half_lengths.y, part.half_lengths.z) == (0.07, 0.08, 0.21)
    np.testing.assert_array_equal(np.asarray(part.covariance_diagonal), np.arange(9) * 1e-4)


def _check_grid(msg, grid: Grid) -> None:
    back = msg_to_grid(msg)
    np.testing.assert_array_equal(back.occupancy, grid.occupancy)
    np.testing.assert_array_equal(back.labels, grid.labels)
    np.testing.assert_allclose(back.origin, grid.origin)
    assert abs(back.voxel_size - 0.05) < 1e-7 and back.cameras_used == grid.cameras_used and back.cameras_expected == 4


def _write(tmp_path):
    grid, grid_msg = _grid()
    bag = tmp_path / "roundtrip"
    with BagWriter(bag) as w:
        w.add_topic("/voxpose/body_pose", "voxpose_msgs/msg/BodyPose")
        w.add_topic("/voxpose/voxels", "voxpose_msgs/msg/VoxelGrid")
        w.write("/voxpose/body_pose", 12_000_000_345, _pose())
        w.write("/voxpose/voxels", 12_000_000_000, grid_msg)
    return bag, grid


def test_rosbags_roundtrip(tmp_path) -> None:
    bag, grid = _write(tmp_path)
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    with open_reader(bag) as r:
        msgs = {c.topic: r.deserialize(raw, c.msgtype) for c, _, raw in r.messages()}
    _check_pose(msgs["/voxpose/body_pose"])
    _check_grid(msgs["/voxpose/voxels"], grid)


def test_rclpy_deserializes_rosbags_bytes(tmp_path) -> None:
    from rclpy.serialization import deserialize_message

    from voxpose_msgs.msg import BodyPose, VoxelGrid

    bag, grid = _write(tmp_path)
    with open_reader(bag) as r:
        raws = {c.topic: raw for c, _, raw in r.messages()}
    _check_pose(deserialize_message(raws["/voxpose/body_pose"], BodyPose))
    _check_grid(deserialize_message(raws["/voxpose/voxels"], VoxelGrid), grid)


def test_third_party_mcap_reader(tmp_path) -> None:
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    bag, grid = _write(tmp_path)
    (path,) = list(bag.glob("*.mcap"))
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_summary().chunk_indexes[0].compression == "zstd"
        msgs = {ch.topic: m for _, ch, _, m in reader.iter_decoded_messages()}
    _check_pose(msgs["/voxpose/body_pose"])
    _check_grid(msgs["/voxpose/voxels"], grid)
