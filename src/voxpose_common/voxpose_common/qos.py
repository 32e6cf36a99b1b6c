"""QoS profiles of the project (REP 2003)."""

from __future__ import annotations

from rclpy.qos import (
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

# Camera input: best effort (as qos_profile_sensor_data), so both sensor-data and reliable
# publishers connect; depth 10 rather than 5 absorbs the burst of a frame set on a busy machine.
SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=qos_profile_sensor_data.durability)
# Results (silhouettes, voxels, poses): reliable, keep last 10 (contract section 3).
RESULT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
# Stage inputs that follow a reliable result topic: best effort accepts reliable publishers too,
# and a slow stage drops old frames instead of queueing them.
STAGE_INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)


# Offline processing (voxpose process / demo): every stage subscribes reliably and keeps all
# samples until its callback takes them, and the player publishes reliably, so no frame set is
# lost when the machine is busy (the publishers are slowed down instead).
LOSSLESS_INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)


def input_qos(node, default: QoSProfile) -> QoSProfile:
    """The node's input QoS: default, or LOSSLESS_INPUT_QOS when its reliable_input parameter is true."""
    from voxpose_common.ros_node import declare

    lossless = declare(node, "reliable_input", False,
                       "subscribe reliably (offline processing: lossless, but needs reliable publishers)")
    return LOSSLESS_INPUT_QOS if lossless else default
