"""Shared pieces of voxpose: conversions, the rig file and camera models, the body, parameters,
QoS and DDS defaults, bag I/O and node helpers. Import the modules named here."""

__all__ = [
    "bag_io",  # the one rosbag2 reader and writer
    "body",  # the articulated body, defined once
    "breakdown",  # where a node's time goes: sections, callbacks, the trace of its frames
    "calibration_import",  # rig files from other tools' calibrations
    "camera_models",  # Tsai and pinhole projection
    "dds",  # the environment of every ROS process, domain claims
    "image_conversions",  # Image / CompressedImage <-> numpy
    "params",  # parameter dataclass fields
    "qos",  # the QoS profiles
    "node_runtime",  # a node process's executor, threads, allocator and the watch on its stop
    "rig",  # the rig file
    "ros_node",  # node helpers (rclpy)
    "rotations",  # the one quaternion convention
    "stamps",  # ROS stamps <-> nanoseconds
    "text",  # counts with their nouns in the right number
    "tf_frames",  # the TF frames of the rig's cameras and the tracked body
    "volume",  # the capture volume
    "voxel_conversions",  # VoxelGrid / PointCloud2 <-> numpy, the grids' limits
]
