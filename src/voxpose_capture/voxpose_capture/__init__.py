"""Cameras -> images: V4L2 devices, streams and video files through OpenCV. Import the modules named here."""

__all__ = [
    "source",  # opening, pacing, stamping and back-off of a source
    "videos",  # synchronised video files -> a rosbag2
]
