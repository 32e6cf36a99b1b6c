"""The segmentation of one camera's stream, without ROS: learning the background from the first
frames (or loading a saved model), then a silhouette per frame.

Learning takes a few hundred ms (four cameras at once stall two cores): it runs in an executor
(a worker thread by default), and the frames that arrive meanwhile wait in a backlog that is
segmented, in order, once the model is ready (bounded: the oldest is dropped and counted;
lossless: unbounded). `retrain()` learns again from the next frames and discards a training still
running.

The first frame's layout (size and encoding) is the one the background is learned on. A frame of
another layout, while the training frames are collected or after, is dropped and counted
(`layout_mismatch`): a stray frame (1x1, mono8 in a colour stream, another size) must not make
the model learn again from frames with the person in view. Only `relearn_after` frames in a row of
one new layout (a camera that was reconfigured) learn the background again on it, or `retrain()`.

Frames that were lossy (JPEG) get the background model's settings for compressed input
(`for_lossy_input`: COMPRESSED_INPUT for every parameter left at its default), as `lossy_input`
says: auto: the frames that arrived as JPEG; true: all; false: none.

Methods learned and person learn nothing: every frame is segmented on its own from the first.
Method person (voxpose_segmentation.person) also gives each frame's landmarks (`Segmented.person`);
its silhouette is the model's mask as it is (no clean-up), empty in a frame without a person.

What the node logs comes back as events (`take_events`): info, warn and error lines, and drops
by reason (also counted in `counts`).
"""

from __future__ import annotations

import time
from collections import Counter, deque
from concurrent.futures import Executor, Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from voxpose_common.params import param
from voxpose_common.text import counted
from voxpose_segmentation.cleanup import CleanupParams, clean_silhouette
from voxpose_segmentation.horprasert import (
    COMPRESSED_INPUT,
    FOREGROUND,
    HorprasertModel,
    HorprasertParams,
    for_lossy_input,
)
from voxpose_segmentation.learned import LearnedSegmenter
from voxpose_segmentation.mog2 import Mog2Segmenter
from voxpose_segmentation.person import PersonModel, PersonParams, PersonResult
from voxpose_segmentation.segmented import Event, Segmented, describe, frame_layout, model_layout

METHODS = ("auto", "horprasert", "opencv_mog2", "learned", "person")
LOSSY_MODES = ("auto", "true", "false")
UNTRAINED = ("learned", "person")  # the methods that learn nothing from the stream
KEYPOINT_METHODS = ("person", "auto")  # the methods that give the person model's keypoints

Segmenter = HorprasertModel | Mog2Segmenter | LearnedSegmenter | PersonModel


@dataclass
class StreamParams:
    """How a camera's stream is segmented (segmentation_node parameters of the same names)."""

    method: str = param("auto", "auto (the default: the background model's silhouettes where the scene was seen empty "
                                      "first, else the person model's; the person model's 2D keypoints always), "
                                      "horprasert (background model), opencv_mog2, learned (MediaPipe's selfie "
                                      "segmentation) or person (BlazePose: the person's silhouette and 2D keypoints); "
                                      "learned and person need no empty frames", choices=METHODS)
    training_frames: int = param(20, "frames of the empty scene to learn from, frames (at least 2)")
    background_model: str = param("", "load the background model from this .npz file if it exists (path; empty: "
                                      "learn from the stream)")
    save_background_model: str = param("", "save the learned background model to this .npz file (path; empty: "
                                           "not saved)")
    training_backlog: int = param(60, "most frames kept while the background model is being learned (segmented when "
                                      "it is ready), frames (lossless: all)")
    learned_model: str = param("", "learned: the .tflite model file (path; empty: the one setup installs)")
    learned_threshold: float = param(0.5, "learned: person probability threshold, 0 to 1")
    relearn_after: int = param(30, "frames in a row of one other size or encoding (layout) after which the "
                                   "background is learned again on it, frames (0: only on ~/retrain); until then "
                                   "such frames are dropped (layout_mismatch)", minimum=0)
    lossy_input: str = param("auto", "the background model's settings for lossy input (COMPRESSED_INPUT, for each of "
                                     "its parameters left at the default): auto: when the frames arrive as JPEG; "
                                     "true: always (a camera whose driver decoded MJPG, say); false: never",
                             choices=LOSSY_MODES)


class StreamSegmenter:
    """One camera's frames in, silhouettes out, with the background learned in an executor."""

    def __init__(self, p: StreamParams | None = None, params: HorprasertParams | None = None,
                 cleanup: CleanupParams | None = None, lossless: bool = False, executor: Executor | None = None,
                 classes: bool = False, person: PersonParams | None = None) -> None:
        """method person: the model files are loaded here (ModelFileError, naming the file, when
        one is missing or unreadable)."""
        self.p = p or StreamParams()
        self.method = self.p.method
        self.training_frames = max(2, self.p.training_frames)
        self.params = params or HorprasertParams()
        self.lossy_params = for_lossy_input(self.params)
        self.cleanup = cleanup or CleanupParams()  # read every frame (the node applies it live)
        self.classes = classes  # also classify (the debug image of the classes)
        self.backlog: deque = deque(maxlen=None if lossless else max(1, self.p.training_backlog))
        self._own_executor = executor is None
        self._executor = executor or ThreadPoolExecutor(max_workers=1, thread_name_prefix="training")
        self._training: Future | None = None
        self._training_generation = 0
        self._training_count = 0
        self._generation = 0  # a retrain discards a training already running
        self.events: list[Event] = []
        self.counts: Counter[str] = Counter()  # drops by reason
        self.segmenter: Segmenter | None = None
        self.collected: list[np.ndarray] = []  # training frames so far
        self.layout: tuple | None = None  # (shape, encoding) the model is learned (or the frames collected) on
        self._run: tuple[tuple | None, int] = (None, 0)  # frames in a row of another layout: (it, how many)
        self.model_lossy: bool | None = None  # the settings the model has (None: its own)
        self.frames = 0  # frames segmented
        self.person_found: bool | None = None  # method person: whether the last frame had a person
        # method auto: the person model, for every frame's keypoints (and the silhouettes while no
        # empty scene was seen)
        self.keypointer: PersonModel | None = PersonModel(person) if self.method == "auto" else None
        if self.method == "person":
            self.segmenter = PersonModel(person)
        if self.method == "learned":
            try:
                self.segmenter = LearnedSegmenter(self.p.learned_model or None, self.p.learned_threshold)
            except (FileNotFoundError, cv2.error) as exc:
                self._log("error", f"learned segmentation unavailable ({exc}): using horprasert")
                self.method = "horprasert"
        model_file = self.p.background_model
        if model_file and Path(model_file).exists():
            try:
                model = HorprasertModel.load(model_file, self.params)
                self.segmenter, self.layout = model, model_layout(model)
                self._log("info", f"background model loaded from {model_file} ({describe(self.layout)})"
                          + ("; the person model's keypoints" if self.keypointer is not None else ""))
            except (OSError, KeyError, ValueError) as exc:
                self._log("error", f"cannot load {model_file}: {exc}; learning from the stream")

    @property
    def person_model(self) -> PersonModel | None:
        """The person model this stream runs (methods person and auto), for its counts."""
        if self.keypointer is not None:
            return self.keypointer
        return self.segmenter if isinstance(self.segmenter, PersonModel) else None

    @property
    def keypoints(self) -> bool:
        """Whether this stream gives the person model's keypoints (methods person and auto)."""
        return self.method in KEYPOINT_METHODS

    # -- what the node calls -----------------------------------------------------------------
    @property
    def training(self) -> bool:
        """A background model is being learned (poll() until it is not)."""
        return self._training is not None

    def push(self, tag: Any, img: np.ndarray, jpeg: bool = False, stamp: float | None = None) -> list[Segmented]:
        """A frame (H, W, 3) RGB or (H, W) mono uint8 taken at `stamp` seconds (method person's
        time base; None: frame count / its frame_rate), jpeg: it arrived as JPEG. Returns the
        frames segmented now, in order: those that waited for a model that is ready, then this one
        (none while the model is being learned: it waits too)."""
        out = self.poll()
        lossy = self._lossy(jpeg)
        if self._training is not None:  # learning: the frame waits
            if len(self.backlog) == self.backlog.maxlen:
                self._drop("training_backlog_full", "background still being learned: oldest waiting frame dropped")
            self.backlog.append((tag, img, lossy, stamp))
            return out
        out += self._drain_backlog()
        out += self._handle(tag, img, lossy, stamp)
        return out

    def poll(self) -> list[Segmented]:
        """The frames that waited, once a training has finished (its model in use from now)."""
        if self._training is None or not self._training.done():
            return []
        future, self._training = self._training, None
        if self._training_generation != self._generation:  # retrained meanwhile
            self.backlog.clear()
            return []
        try:
            seg, ms = future.result()
        except (ValueError, MemoryError) as exc:
            self._drop("training_failed", f"learning the background failed: {exc}; learning again")
            self.layout = None
            self.backlog.clear()
            return []
        self.segmenter, self.model_lossy = seg, None
        self._log("info", f"background learned from {counted(self._training_count, 'frame')} ({self.method}) in {ms:.0f} ms; "
                          f"{counted(len(self.backlog), 'frame')} waited"
                          + ("; silhouettes from the background model, keypoints from the person model"
                             if self.keypointer is not None else ""))
        if self.p.save_background_model and isinstance(seg, HorprasertModel):
            seg.save(self.p.save_background_model)
            self._log("info", f"background model saved to {self.p.save_background_model}")
        return self._drain_backlog()

    def retrain(self) -> tuple[bool, str]:
        """Learn the background again from the next frames (a training running is discarded)."""
        if self.method in UNTRAINED:
            if isinstance(self.segmenter, PersonModel):
                self.segmenter.reset()
                return True, "person model: nothing to learn; the person is detected again"
            return True, "learned segmentation: nothing to learn"
        if self.keypointer is not None:
            self.keypointer.reset()
        self.segmenter, self.collected, self.layout, self._run = None, [], None, (None, 0)
        self._generation += 1
        self.backlog.clear()
        message = f"learning the background from the next {counted(self.training_frames, 'frame')}"
        self._log("info", message)
        return True, message

    def take_events(self) -> list[Event]:
        """The events since the last call, oldest first."""
        events, self.events = self.events, []
        return events

    def shutdown(self) -> None:
        """Stop the worker (a training running is finished, one waiting cancelled)."""
        if self._own_executor:
            self._executor.shutdown(wait=True, cancel_futures=True)

    # -- the state machine -------------------------------------------------------------------
    def _lossy(self, jpeg: bool) -> bool:
        mode = self.p.lossy_input
        return jpeg if mode == "auto" else mode == "true"

    def _handle(self, tag: Any, img: np.ndarray, lossy: bool, stamp: float | None = None) -> list[Segmented]:
        layout = frame_layout(img)
        if self.layout is not None and layout != self.layout:
            if not self._stretch_of(layout):
                return []
        else:
            self._run = (None, 0)
        if self.segmenter is None:
            self.layout = layout
            if self.keypointer is not None:  # method auto: is the scene empty?
                seen = self.keypointer.process(img, stamp)
                if seen.found:  # a person before an empty scene was seen: the person model's silhouettes
                    self.segmenter, self.collected = self.keypointer, []
                    self._log("info", "a person in view before the empty scene was seen: silhouettes and keypoints "
                                      "from the person model")
                    self.frames += 1
                    return [self._person_frame(tag, seen)]
            self.collected.append(img)
            if len(self.collected) >= self.training_frames:
                self._start_training(lossy)
            return []
        self.layout = layout  # (a learned segmentation: the first frame's)
        if isinstance(self.segmenter, HorprasertModel) and self.model_lossy != lossy:
            self._use_settings(self.segmenter, lossy)
        self.frames += 1
        if isinstance(self.segmenter, PersonModel):
            return [self._person_frame(tag, self.segmenter.process(img, stamp))]
        out = self._segment(tag, img)
        if out and self.keypointer is not None:  # method auto: the background's silhouette, the person's keypoints
            t0 = time.perf_counter()
            out[0].person = self.keypointer.process(img, stamp)
            out[0].seconds += time.perf_counter() - t0
        return out

    def _stretch_of(self, layout: tuple) -> bool:
        """A frame of another layout than the background's: dropped and counted (False), unless it
        makes relearn_after in a row of that layout: then the background is learned again on it,
        from this frame on (True)."""
        other, count = self._run
        count = count + 1 if other == layout else 1
        self._run = (layout, count)
        if self.p.relearn_after <= 0 or count < self.p.relearn_after:
            state = "collected" if self.segmenter is None else "learned"
            self._drop("layout_mismatch", f"a {describe(layout)} frame; the background is {state} on "
                                          f"{describe(self.layout)}")
            return False
        self._log("warn", f"{counted(count, 'frame')} in a row of {describe(layout)} (the background's: "
                          f"{describe(self.layout)}): learning the background again")
        if self.method not in UNTRAINED:
            self.segmenter, self.model_lossy = None, None
        self.collected, self.layout, self._run = [], None, (None, 0)
        return True

    def _use_settings(self, model: HorprasertModel, lossy: bool) -> None:
        """The parameters for lossy input or the declared ones (a loaded model, or input whose kind
        changed: the classification's part; a model learned here had them from the start)."""
        if lossy:
            changed = {k: getattr(self.lossy_params, k) for k in COMPRESSED_INPUT
                       if getattr(self.lossy_params, k) != getattr(self.params, k)}
            why = "JPEG frames" if self.p.lossy_input == "auto" else "lossy_input true"
            self._log("info", f"lossy input ({why}): the settings for compressed input"
                              + (f" ({', '.join(f'{k} {v}' for k, v in changed.items())})" if changed else ""))
        elif self.model_lossy:
            self._log("info", "lossless input: the declared settings")
        if model.p is not self._params_for(lossy):  # (a model learned here has them already)
            model.set_params(self._params_for(lossy))
        self.model_lossy = lossy

    def _params_for(self, lossy: bool) -> HorprasertParams:
        return self.lossy_params if lossy else self.params

    def _segment(self, tag: Any, img: np.ndarray) -> list[Segmented]:
        seg = self.segmenter
        if seg is None or isinstance(seg, PersonModel):  # (the person model's: _person_frame)
            return []
        t0 = time.perf_counter()
        classes = None
        try:
            classify = getattr(seg, "classify", None)  # the background model's classes (debug image)
            if self.classes and classify is not None:
                classes = classify(img)
                fg = classes == FOREGROUND
            else:
                fg = seg.foreground(img)
        except (ValueError, cv2.error) as exc:  # a frame the model cannot take (the layout rule keeps them out)
            self._drop("model_mismatch", str(exc).strip().splitlines()[-1])
            return []
        sil = clean_silhouette(fg, self.cleanup)
        return [Segmented(tag, sil, classes, time.perf_counter() - t0)]

    def _person_frame(self, tag: Any, res: PersonResult) -> Segmented:
        """The person model's silhouette and landmarks of a frame; a change between frames with and
        without a person is logged."""
        if res.found != self.person_found:
            self._log("info", "person found" if res.found else "no person found: empty silhouettes until one is")
            self.person_found = res.found
        return Segmented(tag, res.silhouette, None, res.timings_ms.get("total", 0.0) / 1000.0, res)

    def _learn(self, frames: np.ndarray, params: HorprasertParams) -> tuple[Segmenter, float]:
        """The background model of frames and the ms it took (in the executor; numpy releases the GIL)."""
        t0 = time.perf_counter()
        seg = Mog2Segmenter() if self.method == "opencv_mog2" else HorprasertModel(params)  # (auto: Horprasert)
        seg.train(frames)
        return seg, 1000.0 * (time.perf_counter() - t0)

    def _start_training(self, lossy: bool) -> None:
        frames = np.stack(self.collected)
        self.collected = []
        self._training_generation = self._generation
        self._training_count = len(frames)
        self._training = self._executor.submit(self._learn, frames, self._params_for(lossy))

    def _drain_backlog(self) -> list[Segmented]:
        """Segment the frames that came while the model was being learned, oldest first."""
        out: list[Segmented] = []
        while self.backlog and self._training is None:
            out += self._handle(*self.backlog.popleft())
        return out

    def _log(self, level: str, text: str) -> None:
        self.events.append(Event(level, text))

    def _drop(self, reason: str, detail: str) -> None:
        self.counts[reason] += 1
        self.events.append(Event("drop", detail, reason))


