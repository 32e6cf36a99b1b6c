"""Voxels -> body pose: the tracking methods (ekf/: the paper's acquisition and EKF, fit/: the
whole-body fit) behind one contract (contract, factory)."""

from voxpose_tracker.contract import (
    INITIALIZING,
    LEVEL_COARSE,
    LEVEL_FULL,
    LEVEL_INTERMEDIATE,
    LOST,
    NO_PERSON,
    STATE_NAMES,
    TRACKING,
    Configuration,
    Keypoints,
    Tracker,
    TrackResult,
    Views,
)
from voxpose_tracker.ekf.acquisition import Acquisition, acquire
from voxpose_tracker.factory import DEFAULT_METHOD, METHODS, PARAM_GROUPS, default_params, make_tracker, with_overrides
from voxpose_tracker.views import keypoints_from_msg

__all__ = [
    "DEFAULT_METHOD", "INITIALIZING", "LEVEL_COARSE", "LEVEL_FULL", "LEVEL_INTERMEDIATE", "LOST", "METHODS",
    "NO_PERSON", "PARAM_GROUPS", "STATE_NAMES", "TRACKING", "Configuration", "Keypoints", "TrackResult", "Tracker", "Views",
    "Acquisition", "acquire", "default_params", "keypoints_from_msg", "make_tracker", "with_overrides",
]
