"""What one camera's stream gives back (voxpose_segmentation.background): a segmented frame and a
line for the node's log; a frame's layout; an executor that runs at once. No ROS."""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import Executor, Future
from dataclasses import dataclass
from typing import Any

import numpy as np

from voxpose_segmentation.horprasert import HorprasertModel
from voxpose_segmentation.person import PersonResult


@dataclass(frozen=True)
class Event:
    """A line for the node's log (level info, warn or error), or a drop (level drop) by reason."""

    level: str
    text: str
    reason: str = ""


@dataclass
class Segmented:
    """A frame's silhouette (uint8, 255 = person), its classes (with `classes`), the seconds it
    took, the tag the frame came with (the message header, say), and method person's answer
    (landmarks, timings)."""

    tag: Any
    silhouette: np.ndarray
    classes: np.ndarray | None
    seconds: float
    person: PersonResult | None = None


class InlineExecutor(Executor):
    """Runs what is submitted at once, in the caller's thread (a synchronous training)."""

    def submit(self, fn: Callable, /, *args: Any, **kwargs: Any) -> Future:
        future: Future = Future()
        try:
            future.set_result(fn(*args, **kwargs))
        except BaseException as exc:  # noqa: BLE001 - handed to whoever reads the future
            future.set_exception(exc)
        return future


def frame_layout(img: np.ndarray) -> tuple:
    """(shape, encoding) of a frame: what a background model is learned on."""
    return img.shape, "mono" if img.ndim == 2 else "colour"


def model_layout(model: HorprasertModel) -> tuple:
    h, w = (int(v) for v in model.shape)
    return ((h, w), "mono") if model.channels == 1 else ((h, w, model.channels), "colour")


def describe(layout: tuple | None) -> str:
    """'640x480 colour' for a layout."""
    if layout is None:
        return "nothing"
    shape, encoding = layout
    return f"{shape[1]}x{shape[0]} {encoding}"
