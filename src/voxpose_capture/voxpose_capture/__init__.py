"""Cameras -> images: V4L2 devices, streams and video files through OpenCV. Import the modules named here."""

__all__ = [
    "frame_size",  # a frame against the rig's size: the codec's padding (pad or crop) or a mismatch
    "source",  # opening, pacing, stamping and back-off of a source
    "videos",  # synchronised video files -> a rosbag2
]
