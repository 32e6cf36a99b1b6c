"""Across processes over DDS, with a test-unique ROS_DOMAIN_ID and discovery kept on localhost."""

from __future__ import annotations

import sys
import textwrap

import pytest

from graph_helpers import next_domain_id

TALKER = textwrap.dedent(
    """
    import os, sys, rclpy
    from voxpose_msgs.msg import BodyPose, BodyPart
    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    rclpy.init()
    node = rclpy.create_node("talker")
    pub = node.create_publisher(BodyPose, "voxpose/body_pose", 10)
    count = [0]
    def tick():
        msg = BodyPose(tracking_state=BodyPose.STATE_TRACKING, joint_names=["head"])
        msg.header.frame_id = "world"
        msg.header.stamp.sec = count[0]
        msg.parts.append(BodyPart(name="head", id=BodyPart.PART_HEAD))
        msg.parts[0].half_lengths.z = 0.11
        pub.publish(msg)
        count[0] += 1
    node.create_timer(0.05, tick)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    """
)


def _received(probe, domain_proc, start_node, timeout: float = 15.0) -> list:
    from voxpose_msgs.msg import BodyPose

    got: list = []
    probe.node.create_subscription(BodyPose, "voxpose/body_pose", got.append, 10)
    start_node([sys.executable, "-c", TALKER], domain_proc, "talker")
    probe.spin_until(lambda: len(got) >= 3, timeout)
    return got


def test_message_crosses_processes(domain_id, probe, start_node) -> None:
    got = _received(probe, domain_id, start_node)
    assert len(got) >= 3
    msg = got[-1]
    assert msg.tracking_state == msg.STATE_TRACKING and msg.header.frame_id == "world"
    assert msg.parts[0].name == "head" and abs(msg.parts[0].half_lengths.z - 0.11) < 1e-12
    stamps = [m.header.stamp.sec for m in got]
    assert stamps == sorted(stamps)


@pytest.mark.slow
def test_other_domain_sees_nothing(domain_id, probe, start_node) -> None:
    other = next_domain_id()
    assert other != domain_id
    assert _received(probe, other, start_node, timeout=4.0) == []
