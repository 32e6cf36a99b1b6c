"""Playback paced by the graph (plain Python, no ROS): the bag player groups what it plays into
frame sets and holds set j back until the graph's output has caught up with set j - window.

A frame set is one message per played topic: a set ends when a topic repeats (a camera that
dropped a frame leaves its set short; nothing else is assumed about the stamps). Its stamps are
the header stamps of its messages. The graph's output (a pose per frame set, stamped with the
newest stamp of its set) has caught up with set k when an output stamped at or after set k's
first stamp arrived: the graph works in stamp order, so set k is then done, with or without an
output of its own. The first `free` sets are never held (segmentation's training frames, which
give no output); after `timeout` seconds without a new output the next set goes anyway (a graph
that stalled, or a stage slower than that), counted.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field


@dataclass
class FrameSets:
    """The frame sets played so far: [first stamp, last stamp] (ns) of each, in order."""

    stamps: list[list[int]] = field(default_factory=list)
    _topics: set[str] = field(default_factory=set)

    def add(self, topic: str, stamp_ns: int) -> tuple[int, bool]:
        """A message about to be played: (the index of its set, whether it starts a new one)."""
        new = not self.stamps or topic in self._topics
        if new:
            self._topics = set()
            self.stamps.append([stamp_ns, stamp_ns])
        self._topics.add(topic)
        span = self.stamps[-1]
        span[0], span[1] = min(span[0], stamp_ns), max(span[1], stamp_ns)
        return len(self.stamps) - 1, new


STALL_FACTOR = 3.0  # no output for this many times the longest gap between two outputs: stalled


def stall_limit(minimum_s: float, longest_gap_s: float) -> float:
    """How long without an output the graph is taken to have stalled: minimum_s, or STALL_FACTOR
    times the longest gap between two of its outputs so far if that is longer (a slow stage)."""
    return max(minimum_s, STALL_FACTOR * longest_gap_s)


class Pacer:
    """Holds frame sets back until the graph's output catches up (thread-safe: `output` comes
    from the subscription's callback, `wait_before` from the playing thread).

    A set waits at most stall_limit(timeout_s, longest gap) from when it began to wait or from the
    last output, whichever is later; then it goes, and the sets after it go without waiting until
    the next output (a graph that gives no output for a stretch of sets must not cost a timeout
    for each)."""

    def __init__(self, window: int, free: int = 0, timeout_s: float = 10.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.window = max(1, int(window))
        self.free = max(0, int(free))
        self.timeout_s = float(timeout_s)
        self.clock = clock
        self.newest_output: int | None = None  # the newest output stamp, ns
        self.outputs = 0
        self.longest_gap_s = 0.0  # between two outputs
        self.timeouts = 0  # sets released because no output came in time
        self.held_s = 0.0  # time spent holding sets back
        self.stalled = False  # released by a timeout, no output since
        self._last_output: float | None = None
        self._cond = threading.Condition()

    def output(self, stamp_ns: int) -> None:
        """The graph gave an output stamped stamp_ns."""
        with self._cond:
            now = self.clock()
            if self._last_output is not None:
                self.longest_gap_s = max(self.longest_gap_s, now - self._last_output)
            self._last_output = now
            self.outputs += 1
            self.newest_output = stamp_ns if self.newest_output is None else max(self.newest_output, stamp_ns)
            self.stalled = False
            self._cond.notify_all()

    def caught_up(self, first_stamp_ns: int) -> bool:
        """An output at or after this stamp has arrived."""
        return self.newest_output is not None and self.newest_output >= first_stamp_ns

    def wait_before(self, index: int, sets: FrameSets, stop: Callable[[], bool] = lambda: False) -> bool:
        """Block until set `index` may be played: True when the graph has caught up (or the set
        is not held), False when it goes because the graph stalled (or stop() became true)."""
        if index < self.free + self.window:
            return True
        ref = sets.stamps[index - self.window][0]
        t0 = self.clock()
        try:
            with self._cond:
                while not self.caught_up(ref):
                    if self.stalled or stop():
                        return False
                    waited = self.clock() - max(t0, self._last_output or t0)
                    limit = stall_limit(self.timeout_s, self.longest_gap_s)
                    if waited >= limit:
                        self.timeouts += 1
                        self.stalled = True
                        return False
                    self._cond.wait(timeout=min(0.2, limit - waited))
            return True
        finally:
            self.held_s += self.clock() - t0
