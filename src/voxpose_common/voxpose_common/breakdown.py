"""Where a node's time goes (no rclpy): the named sections of its per-frame work (`core`,
`convert`, `publish <topic>`), its callbacks and timers by name, and a trace of its frames.

A node times each part of a frame with `section(name)`, wraps every callback and timer it
creates with `callback(name, fn)`, and says when a frame is done with `frame(stamp_ns, start)`.
At shutdown `line()` is one log line, `[<name>] breakdown: {json}`, which `voxpose bench graph`
reads beside the process's CPU time; with `$VOXPOSE_TRACE_DIR` set, `save_trace()` writes the
frames' trace (header stamp, when the node began and ended the frame, `time.monotonic()`, which
every process of a machine shares) to `<dir>/<name>.npz`, so that a frame's way through the graph
can be followed from node to node. Bounded: the trace keeps the newest `capacity` frames.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

TRACE_ENV = "VOXPOSE_TRACE_DIR"


class Breakdown:
    """One node's time by section, by callback, and per frame (see the module)."""

    def __init__(self, name: str, capacity: int = 10_000) -> None:
        self.name = name
        self.sections: dict[str, list[float]] = {}  # name -> [count, wall seconds, CPU seconds]
        self.callbacks: dict[str, list[float]] = {}  # name -> [count, wall seconds, CPU seconds]
        self._calls: dict[str, np.ndarray] = {}  # name -> the newest calls' wall seconds (a ring)
        self._capacity = max(1, int(capacity))
        self._stamps = np.zeros(max(1, int(capacity)), np.int64)  # header stamps, ns
        self._times = np.full((max(1, int(capacity)), 2), np.nan)  # start, end (time.monotonic(), s)
        self.frames = 0

    @contextmanager
    def section(self, name: str) -> Iterator[None]:
        """Time the block as section `name` of the current frame's work."""
        t0, c0 = time.perf_counter(), time.thread_time()
        try:
            yield
        finally:
            self.add(name, time.perf_counter() - t0, time.thread_time() - c0)

    def add(self, name: str, seconds: float, cpu_seconds: float | None = None) -> None:
        """Count `seconds` (wall; CPU: the same unless given) under section `name` (work timed
        elsewhere, in a core, say)."""
        entry = self.sections.setdefault(name, [0, 0.0, 0.0])
        entry[0] += 1
        entry[1] += seconds
        entry[2] += seconds if cpu_seconds is None else cpu_seconds

    def callback(self, name: str, fn: Callable[..., Any]) -> Callable[..., Any]:
        """fn, timed as callback `name` at every call (for create_subscription / create_timer)."""
        entry = self.callbacks.setdefault(name, [0, 0.0, 0.0])
        ring = self._calls.setdefault(name, np.full(self._capacity, np.nan))

        def timed(*args: Any) -> Any:
            t0, c0 = time.perf_counter(), time.thread_time()
            try:
                return fn(*args)
            finally:
                wall = time.perf_counter() - t0
                ring[int(entry[0]) % len(ring)] = wall
                entry[0] += 1
                entry[1] += wall
                entry[2] += time.thread_time() - c0

        return timed

    def frame(self, stamp_ns: int, start: float, end: float | None = None) -> None:
        """A frame is done: its header stamp, and when the node began (and ended) it, monotonic s."""
        i = self.frames % len(self._stamps)
        self._stamps[i] = int(stamp_ns)
        self._times[i] = (start, time.monotonic() if end is None else end)
        self.frames += 1

    @property
    def trace(self) -> tuple[np.ndarray, np.ndarray]:
        """The frames kept, oldest first: stamps (n,) ns, and (n, 2) start and end, s."""
        n = len(self._stamps)
        if self.frames <= n:
            return self._stamps[: self.frames].copy(), self._times[: self.frames].copy()
        order = np.roll(np.arange(n), -(self.frames % n))
        return self._stamps[order], self._times[order]

    def summary(self) -> dict[str, Any]:
        """Frames; per section and callback its count and its total wall and CPU milliseconds, and per
        callback also the p10 and median of one call's wall time, ms (the p10: its uncontended
        speed, which other load on the machine hardly moves)."""
        def table(d: dict[str, list[float]]) -> dict[str, list[float]]:
            return {k: [int(c), round(1000.0 * w, 3), round(1000.0 * cpu, 3)] for k, (c, w, cpu) in d.items()}

        calls = table(self.callbacks)
        for name, ring in self._calls.items():
            kept = ring[np.isfinite(ring)]
            if len(kept):
                calls[name] += [round(1000.0 * float(np.percentile(kept, q)), 3) for q in (10, 50)]
        return {"frames": self.frames, "sections": table(self.sections), "callbacks": calls}

    def line(self) -> str:
        """The summary as one log line (what `voxpose bench graph` parses)."""
        return f"[{self.name}] breakdown: {json.dumps(self.summary(), separators=(',', ':'))}"

    def print_summary(self) -> None:
        """The line on stderr (the context may be shut down), and the trace where asked for."""
        import sys

        print(self.line(), file=sys.stderr, flush=True)
        self.save_trace()

    def save_trace(self, folder: str | None = None) -> Path | None:
        """Write the trace to <folder or $VOXPOSE_TRACE_DIR>/<name>.npz (arrays `stamp`, `start`,
        `end`); None when neither is set."""
        folder = folder or os.environ.get(TRACE_ENV, "")
        if not folder:
            return None
        path = Path(folder) / (self.name.replace("/", "_").replace(" ", "_") + ".npz")
        path.parent.mkdir(parents=True, exist_ok=True)
        stamps, times = self.trace
        np.savez(path, stamp=stamps, start=times[:, 0], end=times[:, 1])
        return path


def load_trace(path: str | Path) -> dict[int, tuple[float, float]]:
    """A saved trace as stamp ns -> (start, end) of the frame; a stamp traced more than once (the
    player's images of one frame set) spans from its first start to its last end."""
    out: dict[int, tuple[float, float]] = {}
    with np.load(path) as z:
        for s, a, b in zip(z["stamp"].tolist(), z["start"].tolist(), z["end"].tolist(), strict=True):
            if s in out:
                a, b = min(a, out[s][0]), max(b, out[s][1])
            out[s] = (a, b)
    return out


def parse_line(text: str) -> dict[str, dict[str, Any]]:
    """Every `[<name>] breakdown: {json}` line of a log text, by name."""
    out: dict[str, dict[str, Any]] = {}
    for line in text.splitlines():
        head, sep, body = line.partition("] breakdown: ")
        if sep and head.startswith("["):
            try:
                out[head[1:]] = json.loads(body)
            except ValueError:
                continue
    return out
