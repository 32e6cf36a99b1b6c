"""Method auto without DDS: after frames of the empty scene, the background model's silhouettes
and the person model's keypoints; with a person in view from the first frame, the person model's
silhouettes and keypoints; with a saved background, the background model's from the first frame.
Each against the method it stands for, run on the same frames."""

from __future__ import annotations

from functools import cache
from pathlib import Path

import numpy as np
import pytest

from voxpose_common.bag_io import read_topics
from voxpose_segmentation.background import StreamParams, StreamSegmenter
from voxpose_segmentation.horprasert import HorprasertModel, HorprasertParams
from voxpose_segmentation.person import PersonModel
from voxpose_segmentation.segmented import InlineExecutor

BAG = Path(__file__).resolve().parents[3] / "bags" / "slow"  # 20 frames of the empty room, then the person
EMPTY = 20


@cache
def frames(n: int = EMPTY + 6) -> tuple[np.ndarray, ...]:
    """cam0's first n RGB frames."""
    msgs = read_topics(BAG, lambda t: t == "/cam0/image_raw")["/cam0/image_raw"]
    out = []
    for stamp in sorted(msgs)[:n]:
        m = msgs[stamp]
        out.append(np.frombuffer(m.data, np.uint8).reshape(m.height, m.width, 3))
    return tuple(out)


def run(method: str, images, **params) -> list:
    core = StreamSegmenter(StreamParams(method=method, **params), executor=InlineExecutor())
    out = []
    for k, img in enumerate(images):
        out += core.push(k, img, stamp=k / 15.0)
    events = [e.text for e in core.take_events()]
    core.shutdown()
    return [out, events]


def test_after_an_empty_scene_the_background_silhouettes_and_the_person_keypoints() -> None:
    images = frames()
    auto, events = run("auto", images)
    horprasert, _ = run("horprasert", images)
    assert [s.tag for s in auto] == [s.tag for s in horprasert] == list(range(EMPTY, len(images)))
    for a, h in zip(auto, horprasert, strict=True):
        assert np.array_equal(a.silhouette, h.silhouette)  # the background model's
    model = PersonModel()  # the same frames, in the same order, through the person model alone
    alone = [model.process(img, k / 15.0) for k, img in enumerate(images)][EMPTY:]
    assert all(a.person is not None and a.person.found for a in auto)
    for a, p in zip(auto, alone, strict=True):
        assert np.array_equal(a.person.landmarks, p.landmarks)
    assert any("silhouettes from the background model, keypoints from the person model" in e for e in events)


def test_a_person_from_the_first_frame_gets_the_person_models_silhouettes() -> None:
    images = frames()[EMPTY:]
    auto, events = run("auto", images)
    person, _ = run("person", images)
    assert [s.tag for s in auto] == [s.tag for s in person] == list(range(len(images)))  # from the first frame
    for a, p in zip(auto, person, strict=True):
        assert np.array_equal(a.silhouette, p.silhouette) and a.silhouette.any()
        assert np.array_equal(a.person.landmarks, p.person.landmarks)
    assert any("a person in view before the empty scene was seen" in e for e in events)


def test_a_saved_background_gives_its_silhouettes_from_the_first_frame(tmp_path) -> None:
    images = frames()
    model = HorprasertModel(HorprasertParams())
    model.train(np.stack(images[:EMPTY]))
    path = tmp_path / "cam0_background.npz"
    model.save(path)
    auto, events = run("auto", images[EMPTY:], background_model=str(path))
    loaded, _ = run("horprasert", images[EMPTY:], background_model=str(path))
    assert [s.tag for s in auto] == list(range(len(images) - EMPTY))
    for a, h in zip(auto, loaded, strict=True):
        assert np.array_equal(a.silhouette, h.silhouette) and a.person is not None and a.person.found
    assert any("loaded" in e and "keypoints" in e for e in events)


@pytest.mark.parametrize("method", ["auto", "person"])
def test_the_keypoint_methods_say_so(method: str) -> None:
    core = StreamSegmenter(StreamParams(method=method), executor=InlineExecutor())
    assert core.keypoints and core.person_model is not None
    core.shutdown()
    assert not StreamSegmenter(StreamParams(method="horprasert"), executor=InlineExecutor()).keypoints
