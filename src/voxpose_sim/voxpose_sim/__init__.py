"""Synthetic multi-camera studio with ground truth (body, motion, cameras, rendering, recordings).
Import the modules named here."""

__all__ = [
    "body",  # the studio's body: skeleton and capsules
    "bvh",  # motion-capture clips
    "motion",  # poses over time
    "record",  # recordings with ground truth
    "recordings",  # the committed recordings' specifications
    "studio",  # cameras, room and rendering
    "truth",  # ground-truth messages
    "variation",  # the varied suite
]
