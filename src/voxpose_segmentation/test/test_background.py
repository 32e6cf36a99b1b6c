"""The stream's state machine (voxpose_segmentation.background) without DDS: training then
segmenting, the backlog while a training runs, retrain, a change of size or encoding, the settings
for lossy input; each silhouette against a HorprasertModel trained directly on the same frames."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor, Future
from typing import Any

import numpy as np
import pytest

from voxpose_segmentation.background import StreamParams, StreamSegmenter
from voxpose_segmentation.cleanup import CleanupParams, clean_silhouette
from voxpose_segmentation.horprasert import HorprasertModel, HorprasertParams, for_lossy_input
from voxpose_segmentation.segmented import InlineExecutor

SHAPE = (48, 64)


class ManualExecutor(Executor):
    """Holds what is submitted until run(): a training that is still running meanwhile."""

    def __init__(self) -> None:
        self.pending: list[tuple[Future, Callable, tuple]] = []

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> Future:
        future: Future = Future()
        self.pending.append((future, fn, args))
        return future

    def run(self) -> None:
        for future, fn, args in self.pending:
            future.set_result(fn(*args))
        self.pending = []


def frame(rng, person: bool = False, colour=(120, 100, 80), shape=SHAPE) -> np.ndarray:
    img = np.clip(np.round(np.array(colour) + rng.normal(0, 2, (*shape, 3))), 0, 255).astype(np.uint8)
    if person:
        img[10:40, 20:36] = (30, 160, 40)
    return img


def expected(train: list[np.ndarray], frames: list[np.ndarray], params: HorprasertParams | None = None,
             cleanup: CleanupParams | None = None) -> list[np.ndarray]:
    """The silhouettes of a HorprasertModel trained directly on `train`."""
    model = HorprasertModel(params or HorprasertParams())
    model.train(np.stack(train))
    return [clean_silhouette(model.foreground(f), cleanup or CleanupParams()) for f in frames]


def push_all(core: StreamSegmenter, frames: list[np.ndarray], first_tag: int = 0, jpeg: bool = False) -> list:
    out = []
    for k, f in enumerate(frames):
        out += core.push(first_tag + k, f, jpeg=jpeg)
    return out


def assert_same(got, tags: list[int], sils: list[np.ndarray]) -> None:
    assert [s.tag for s in got] == tags
    for s, e in zip(got, sils, strict=True):
        assert s.silhouette.dtype == np.uint8 and np.array_equal(s.silhouette, e)


def test_learns_from_the_first_frames_then_segments_as_the_model_does() -> None:
    rng = np.random.default_rng(0)
    empty = [frame(rng) for _ in range(20)]
    person = [frame(rng, True) for _ in range(5)]
    core = StreamSegmenter(StreamParams(training_frames=20), executor=InlineExecutor())
    assert push_all(core, empty) == []
    got = push_all(core, person, 100)
    assert_same(got, [100, 101, 102, 103, 104], expected(empty, person))
    assert got[0].silhouette[25, 28] == 255 and got[0].silhouette[2, 2] == 0
    assert core.frames == 5 and not core.counts
    assert any("background learned from 20 frames" in e.text for e in core.take_events())


@pytest.mark.parametrize("lossless", [True, False])
def test_frames_that_arrive_while_learning_wait_and_are_segmented_in_order(lossless) -> None:
    """Lossless: every frame that came during the training (more than the backlog's bound) is
    segmented once the model is ready; otherwise the oldest beyond training_backlog are dropped
    and counted."""
    rng = np.random.default_rng(1)
    empty = [frame(rng) for _ in range(20)]
    person = [frame(rng, True) for _ in range(12)]
    worker = ManualExecutor()
    core = StreamSegmenter(StreamParams(training_frames=20, training_backlog=5), lossless=lossless, executor=worker)
    push_all(core, empty)
    assert core.training and len(worker.pending) == 1
    assert push_all(core, person, 100) == []  # all wait
    worker.run()
    got = core.poll()
    kept = 12 if lossless else 5
    assert_same(got, list(range(100 + 12 - kept, 112)), expected(empty, person[12 - kept:]))
    assert core.counts["training_backlog_full"] == 12 - kept and not core.training
    assert_same(core.push(200, person[0]), [200], expected(empty, person[:1]))


def test_a_frame_after_the_training_finished_comes_after_those_that_waited() -> None:
    rng = np.random.default_rng(2)
    empty = [frame(rng) for _ in range(20)]
    person = [frame(rng, True) for _ in range(4)]
    worker = ManualExecutor()
    core = StreamSegmenter(StreamParams(training_frames=20), executor=worker)
    push_all(core, empty)
    push_all(core, person[:3], 100)
    worker.run()  # done, not yet polled: the next frame brings the model and the backlog first
    assert_same(core.push(103, person[3]), [100, 101, 102, 103], expected(empty, person))


def test_retrain_discards_a_training_still_running() -> None:
    """Trained on frames with the person in view, retrained before that finished: the model in use
    is the one of the empty frames that came after, which sees the person."""
    rng = np.random.default_rng(3)
    with_person = [frame(rng, True) for _ in range(20)]
    empty = [frame(rng) for _ in range(20)]
    person = [frame(rng, True) for _ in range(3)]
    worker = ManualExecutor()
    core = StreamSegmenter(StreamParams(training_frames=20), executor=worker)
    push_all(core, with_person)
    ok, message = core.retrain()
    assert ok and "next 20 frames" in message
    worker.run()
    assert core.poll() == [] and core.segmenter is None and not core.training
    push_all(core, empty)
    worker.run()
    got = push_all(core, person, 100)
    assert_same(got, [100, 101, 102], expected(empty, person))
    assert got[0].silhouette[25, 28] == 255


def test_retrain_after_learning_learns_the_next_frames() -> None:
    rng = np.random.default_rng(4)
    empty = [frame(rng) for _ in range(20)]
    with_person = [frame(rng, True) for _ in range(20)]
    core = StreamSegmenter(StreamParams(training_frames=20), executor=InlineExecutor())
    push_all(core, empty)
    core.push(0, with_person[0])
    core.retrain()
    push_all(core, with_person)
    later = [frame(rng, True) for _ in range(2)]
    got = push_all(core, later, 50)
    assert_same(got, [50, 51], expected(with_person, later))
    assert all(s.silhouette.max() == 0 for s in got)  # the person is background now


def test_a_frame_of_another_size_or_encoding_is_dropped_not_relearned() -> None:
    """After training and while the training frames are collected: a frame of another size or
    encoding is dropped and counted (layout_mismatch), and the model stays the one of the frames
    of the stream's layout."""
    rng = np.random.default_rng(5)
    core = StreamSegmenter(StreamParams(training_frames=4), executor=InlineExecutor())
    empty = [frame(rng) for _ in range(4)]
    core.push(0, empty[0])
    assert core.push(1, frame(rng, shape=(24, 32))) == [] and core.push(2, frame(rng)[..., 0]) == []
    push_all(core, empty[1:], 3)
    person = [frame(rng, True) for _ in range(3)]
    got = core.push(10, person[0])
    assert core.push(11, frame(rng, shape=(24, 32))) == [] and core.push(12, frame(rng)[..., 0]) == []
    got += push_all(core, person[1:], 13)
    assert_same(got, [10, 13, 14], expected(empty, person))
    assert core.counts["layout_mismatch"] == 4
    assert any("a 32x24 colour frame; the background is collected on 64x48 colour" in e.text for e in core.take_events())


def test_a_stretch_of_a_new_layout_learns_the_background_on_it() -> None:
    """relearn_after frames in a row of one new layout: learned again on it, from the frame that
    made the stretch; a frame of the old layout in between starts the count again."""
    rng = np.random.default_rng(11)
    core = StreamSegmenter(StreamParams(training_frames=4, relearn_after=3), executor=InlineExecutor())
    push_all(core, [frame(rng) for _ in range(4)])
    small = [frame(rng, shape=(24, 32)) for _ in range(8)]
    push_all(core, small[:2], 10)
    core.push(12, frame(rng))  # the old layout again: no stretch
    push_all(core, small[2:4], 13)
    assert core.counts["layout_mismatch"] == 4 and core.segmenter is not None
    core.push(15, small[4])  # the third in a row
    assert core.segmenter is None and len(core.collected) == 1
    assert any("3 frames in a row of 32x24 colour" in e.text and e.level == "warn" for e in core.take_events())
    push_all(core, small[5:8], 16)
    test = frame(rng, shape=(24, 32))
    assert_same(core.push(20, test), [20], expected(small[4:8], [test]))


def test_relearn_after_zero_learns_again_only_on_retrain() -> None:
    rng = np.random.default_rng(12)
    core = StreamSegmenter(StreamParams(training_frames=4, relearn_after=0), executor=InlineExecutor())
    empty = [frame(rng) for _ in range(4)]
    push_all(core, empty)
    push_all(core, [frame(rng, shape=(24, 32)) for _ in range(50)], 10)
    assert core.counts["layout_mismatch"] == 50
    test = frame(rng, True)
    assert_same(core.push(99, test), [99], expected(empty, [test]))
    core.retrain()
    small = [frame(rng, shape=(24, 32)) for _ in range(5)]
    assert_same(push_all(core, small, 100), [104], expected(small[:4], small[4:]))


def test_a_stray_first_frame_is_outvoted_by_a_stretch_of_the_streams_layout() -> None:
    """A 1x1 frame first: the training frames collected on it give way once relearn_after frames
    of the stream's layout have come in a row."""
    rng = np.random.default_rng(13)
    core = StreamSegmenter(StreamParams(training_frames=4, relearn_after=3), executor=InlineExecutor())
    core.push(0, frame(rng, shape=(1, 1)))
    empty = [frame(rng) for _ in range(6)]
    push_all(core, empty, 1)  # two dropped, then the stretch: collected from the third
    assert core.counts["layout_mismatch"] == 2
    test = frame(rng, True)
    assert_same(core.push(10, test), [10], expected(empty[2:6], [test]))


@pytest.mark.parametrize(("mode", "jpeg", "lossy"), [("auto", True, True), ("auto", False, False),
                                                     ("true", False, True), ("false", True, False)])
def test_lossy_input_gives_the_model_of_the_settings_for_compressed_input(mode, jpeg, lossy) -> None:
    """The silhouettes are those of HorprasertModel(for_lossy_input(params)) for lossy frames (a
    parameter set by hand, sigma_floor, kept), of HorprasertModel(params) otherwise."""
    rng = np.random.default_rng(6)
    params = HorprasertParams(sigma_floor=2.5)
    empty = [frame(rng) for _ in range(20)]
    person = [frame(rng, True) for _ in range(3)]
    core = StreamSegmenter(StreamParams(lossy_input=mode), params, executor=InlineExecutor())
    push_all(core, empty, jpeg=jpeg)
    got = push_all(core, person, 100, jpeg=jpeg)
    want = for_lossy_input(params) if lossy else params
    assert want.sigma_floor == 2.5 and (want.chroma_bleed_px > 0) == lossy
    assert core.segmenter is not None and core.segmenter.p == want
    assert_same(got, [100, 101, 102], expected(empty, person, want))
    lines = [e.text for e in core.take_events()]
    assert any("lossy input" in t and "chroma_bleed_px 4" in t and "sigma_floor" not in t for t in lines) == lossy


def test_input_that_turns_lossy_gets_the_classification_settings_for_it() -> None:
    """Learned on raw frames, then JPEG frames (auto): the model's classification takes the
    settings for compressed input, its training (the floors) stays; back to raw: the declared."""
    rng = np.random.default_rng(7)
    empty = [frame(rng) for _ in range(20)]
    person = [frame(rng, True) for _ in range(2)]
    core = StreamSegmenter(StreamParams(), executor=InlineExecutor())
    push_all(core, empty)
    ref = HorprasertModel(HorprasertParams())
    ref.train(np.stack(empty))
    ref.set_params(for_lossy_input(HorprasertParams()))
    got = push_all(core, person, 100, jpeg=True)
    assert core.segmenter is not None and core.segmenter.p == for_lossy_input(HorprasertParams())
    assert_same(got, [100, 101], [clean_silhouette(ref.foreground(f), CleanupParams()) for f in person])
    ref.set_params(HorprasertParams())
    got = push_all(core, person, 200)
    assert core.segmenter.p == HorprasertParams()
    assert_same(got, [200, 201], [clean_silhouette(ref.foreground(f), CleanupParams()) for f in person])
    assert any(e.text == "lossless input: the declared settings" for e in core.take_events())


def test_saved_model_is_loaded_and_a_mismatched_frame_is_dropped(tmp_path) -> None:
    rng = np.random.default_rng(8)
    empty = [frame(rng) for _ in range(20)]
    person = [frame(rng, True) for _ in range(2)]
    path = tmp_path / "bg.npz"
    first = StreamSegmenter(StreamParams(save_background_model=str(path)), executor=InlineExecutor())
    push_all(first, empty)
    first.poll()
    assert path.exists()
    core = StreamSegmenter(StreamParams(background_model=str(path)), executor=InlineExecutor())
    assert any("loaded from" in e.text for e in core.take_events())
    assert_same(push_all(core, person, 100), [100, 101], expected(empty, person))
    assert core.push(102, person[0][..., 0]) == []  # mono on a colour model of the same size
    assert core.counts["layout_mismatch"] == 1


def test_a_failed_training_is_counted_and_learning_starts_again() -> None:
    class Failing(Executor):
        def submit(self, fn, /, *args, **kwargs):
            future: Future = Future()
            future.set_exception(MemoryError("no memory"))
            return future

    rng = np.random.default_rng(9)
    core = StreamSegmenter(StreamParams(training_frames=3), executor=Failing())
    push_all(core, [frame(rng) for _ in range(3)])
    assert core.push(3, frame(rng)) == [] and core.counts["training_failed"] == 1 and core.segmenter is None
    assert len(core.collected) == 1


def test_learned_method_without_its_model_falls_back_to_the_background_model(tmp_path) -> None:
    core = StreamSegmenter(StreamParams(method="learned", learned_model=str(tmp_path / "none.tflite")),
                           executor=InlineExecutor())
    assert core.method == "horprasert"
    assert any(e.level == "error" and "learned segmentation unavailable" in e.text for e in core.take_events())


def test_classes_come_with_the_silhouette_when_asked() -> None:
    rng = np.random.default_rng(10)
    empty = [frame(rng) for _ in range(20)]
    person = frame(rng, True)
    core = StreamSegmenter(StreamParams(), executor=InlineExecutor(), classes=True)
    push_all(core, empty)
    (got,) = core.push(0, person)
    model = HorprasertModel()
    model.train(np.stack(empty))
    np.testing.assert_array_equal(got.classes, model.classify(person))
    np.testing.assert_array_equal(got.silhouette, expected(empty, [person])[0])
