"""QoS profiles of the project (REP 2003)."""

from __future__ import annotations

from rclpy.qos import (
    HistoryPolicy,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)

# Camera input: best effort, so both sensor-data and reliable publishers connect.
SENSOR_QOS: QoSProfile = qos_profile_sensor_data
# Results (silhouettes, voxels, poses): reliable, keep last 10 (contract section 3).
RESULT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE)
# Stage inputs that follow a reliable result topic: best effort accepts reliable publishers too,
# and a slow stage drops old frames instead of queueing them.
STAGE_INPUT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
