"""Segmentation `method: person` in the stream core (what the node runs): no training frames, the
model's silhouette and landmarks for every frame from the first, a frame without a person an empty
silhouette (counted and logged, never an exception), the keypoints as Keypoints2D carries them,
and a missing model file an error at construction."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import cv2
import numpy as np
import pytest

from voxpose_segmentation import LANDMARK_NAMES, PersonModel, PersonParams, StreamParams, StreamSegmenter, keypoints_of
from voxpose_segmentation.tflite_model import ModelFileError

DATA = Path(__file__).resolve().parents[3] / "bags" / "pose2sim_balancing"


@cache
def video(cam: str, n: int) -> tuple[np.ndarray, ...]:
    """The first n RGB frames of a camera of the real recording."""
    cap = cv2.VideoCapture(str(DATA / f"{cam}.mp4"))
    frames = []
    while len(frames) < n:
        ok, bgr = cap.read()
        assert ok, f"{cam}: {len(frames)} frames decoded"
        frames.append(cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB))
    cap.release()
    return tuple(frames)


def test_landmark_names_are_mediapipe_poses() -> None:
    """The 33 names in MediaPipe Pose's order (mediapipe.solutions.pose.PoseLandmark, lower case)."""
    assert len(LANDMARK_NAMES) == 33 and len(set(LANDMARK_NAMES)) == 33
    assert LANDMARK_NAMES[0] == "nose" and LANDMARK_NAMES[-1] == "right_foot_index"
    assert [LANDMARK_NAMES[i] for i in (11, 12, 15, 16, 23, 24, 27, 28)] == [
        "left_shoulder", "right_shoulder", "left_wrist", "right_wrist", "left_hip", "right_hip", "left_ankle",
        "right_ankle"]
    assert LANDMARK_NAMES[1:7] == ("left_eye_inner", "left_eye", "left_eye_outer", "right_eye_inner", "right_eye",
                                   "right_eye_outer")


def test_every_frame_is_segmented_from_the_first_with_its_landmarks() -> None:
    frames = video("cam01", 3)
    core = StreamSegmenter(StreamParams(method="person"))
    alone = PersonModel()  # the model by itself on the same frames: the stream adds nothing
    for k, rgb in enumerate(frames):
        out = core.push(f"tag{k}", rgb, stamp=k / 60.0)
        assert len(out) == 1 and out[0].tag == f"tag{k}"
        seg = out[0]
        ref = alone.process(rgb, k / 60.0)
        assert seg.person is not None and seg.person.found
        assert np.array_equal(seg.silhouette, ref.silhouette)  # the model's mask as it is: no clean-up
        assert np.allclose(seg.person.landmarks, ref.landmarks)
        kp = keypoints_of(seg.person)
        assert kp.names == list(LANDMARK_NAMES) and kp.model == "blazepose_full"
        assert np.allclose(kp.u, ref.landmarks[:, 0]) and np.allclose(kp.v, ref.landmarks[:, 1])
        assert np.allclose(kp.confidence, ref.visibility * ref.presence)
        assert kp.confidence.min() >= 0.0 and kp.confidence.max() <= 1.0 and 0.5 <= kp.score <= 1.0
        assert seg.seconds > 0
    assert core.frames == 3 and not core.training
    assert [e.text for e in core.take_events()] == ["person found"]
    assert core.retrain()[1] == "person model: nothing to learn; the person is detected again"


def test_a_frame_without_a_person_is_an_empty_silhouette_counted_and_logged() -> None:
    frames = video("cam02", 2)
    core = StreamSegmenter(StreamParams(method="person"))
    core.push("a", frames[0])
    blank = np.zeros_like(frames[0])
    out = core.push("b", blank)
    assert len(out) == 1 and out[0].person is not None and not out[0].person.found
    assert out[0].silhouette.shape == blank.shape[:2] and not out[0].silhouette.any()
    kp = keypoints_of(out[0].person)
    assert kp.names == [] and kp.u.size == kp.v.size == kp.confidence.size == 0 and kp.score == 0.0
    assert core.push("c", frames[1])[0].person.found  # type: ignore[union-attr]
    assert isinstance(core.segmenter, PersonModel) and core.segmenter.counts.not_found == 1
    assert [e.text for e in core.take_events()] == ["person found", "no person found: empty silhouettes until one is",
                                                    "person found"]


def test_a_missing_model_file_is_an_error_at_construction(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match=r"absent\.tflite not found"):
        StreamSegmenter(StreamParams(method="person"), person=PersonParams(landmark_model=str(tmp_path / "absent.tflite")))
