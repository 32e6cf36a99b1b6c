"""QoS profiles of the project (REP 2003)."""

from __future__ import annotations

from dataclasses import dataclass

from rclpy.qos import (
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

from voxpose_common.params import param
from voxpose_common.ros_node import declare_params

# Camera input: best effort (as qos_profile_sensor_data), so both sensor-data and reliable
# publishers connect; depth 10 rather than 5 absorbs the burst of a frame set on a busy machine.
SENSOR_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT,
                        durability=qos_profile_sensor_data.durability)
# Results (silhouettes, voxels, poses): reliable, keep last 10 (contract section 3).
RESULT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
# Stage inputs that follow a reliable result topic: best effort accepts reliable publishers too,
# and a stage that stays slower than its input drops old frames instead of queueing them. Depth 30
# (1 s at 30 Hz) absorbs the transients of a live start: the segmentation backlog of the background
# learning, then the tracker's acquisition (about 0.1 s).
STAGE_INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=30, reliability=ReliabilityPolicy.BEST_EFFORT)


# Offline processing (voxpose process / demo): every stage subscribes and publishes reliably and
# keeps all samples (KEEP_ALL), so a busy machine slows the publishers down instead of losing frame
# sets. Live cameras keep SENSOR_QOS in and RESULT_QOS (depth 10) out.
LOSSLESS_QOS = QoSProfile(history=HistoryPolicy.KEEP_ALL, reliability=ReliabilityPolicy.RELIABLE)


@dataclass
class StageQoSParams:
    """The parameter every stage node has for its QoS."""

    lossless: bool = param(False, "offline processing: reliable KEEP_ALL in and out, no frame lost (needs reliable "
                                  "publishers)")


def stage_qos(node, default_input: QoSProfile) -> tuple[QoSProfile, QoSProfile]:
    """(input QoS, output QoS) of a stage node, from its `lossless` parameter."""
    lossless = declare_params(node, StageQoSParams).lossless
    return (LOSSLESS_QOS, LOSSLESS_QOS) if lossless else (default_input, RESULT_QOS)
