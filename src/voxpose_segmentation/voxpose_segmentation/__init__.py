"""Per-camera silhouettes: images -> silhouettes (the first stage of the voxpose graph).

Modules: `horprasert` (the background model), `cleanup` (silhouette clean-up, codec chroma
bleed), `mog2` (OpenCV's MOG2, for comparison), `learned` (a learned person segmentation),
`background` (one camera's stream: learning, backlog, retrain, lossy input; method auto), `segmented`
(what a stream gives back), `person` (BlazePose per
camera: silhouette and 2D landmarks, `LANDMARK_NAMES`), `node` (the ROS node).
"""

from voxpose_segmentation.background import KEYPOINT_METHODS, METHODS, UNTRAINED, StreamParams, StreamSegmenter
from voxpose_segmentation.cleanup import CleanupParams, clean_silhouette, clean_whole_frame
from voxpose_segmentation.horprasert import (
    BACKGROUND,
    CLASS_COLOURS,
    COMPRESSED_INPUT,
    FOREGROUND,
    HIGHLIGHT,
    SHADOW,
    HorprasertModel,
    HorprasertParams,
    for_lossy_input,
)
from voxpose_segmentation.learned import LearnedSegmenter, default_model_path
from voxpose_segmentation.mog2 import Mog2Segmenter
from voxpose_segmentation.person import LANDMARK_NAMES, PersonModel, PersonParams, PersonResult, keypoints_of
from voxpose_segmentation.segmented import Event, InlineExecutor, Segmented

__all__ = [
    "BACKGROUND", "CLASS_COLOURS", "COMPRESSED_INPUT", "FOREGROUND", "HIGHLIGHT", "KEYPOINT_METHODS", "LANDMARK_NAMES", "METHODS",
    "SHADOW", "UNTRAINED", "CleanupParams", "Event", "HorprasertModel", "HorprasertParams", "InlineExecutor",
    "LearnedSegmenter", "Mog2Segmenter", "PersonModel", "PersonParams", "PersonResult", "Segmented", "StreamParams",
    "StreamSegmenter", "clean_silhouette", "clean_whole_frame", "default_model_path", "for_lossy_input",
    "keypoints_of",
]
