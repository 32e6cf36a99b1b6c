"""How a node's process runs (used by ros_node.run_node): its executor, its threads and allocator,
and a watch on its stop."""

from __future__ import annotations

import faulthandler
import os
import sys
import threading
import time
from collections.abc import Callable
from typing import Any

from voxpose_common.dds import tune_malloc

EXECUTORS = ("events", "single")


def make_executor() -> Any:
    """The node's executor: rclpy's EventsExecutor (its callbacks dispatched from C++: a third of
    the carving node's time per frame set at 30 Hz, docs/benchmarks.md), or with
    VOXPOSE_EXECUTOR=single rclpy's SingleThreadedExecutor, which rebuilds its wait set in Python
    for every callback."""
    kind = os.environ.get("VOXPOSE_EXECUTOR", "events")
    if kind not in EXECUTORS:
        print(f"VOXPOSE_EXECUTOR={kind!r} is not one of {', '.join(EXECUTORS)}: using events", file=sys.stderr)
    if kind == "single":
        import rclpy

        return rclpy.get_global_executor()
    from rclpy.experimental import EventsExecutor

    return EventsExecutor()


def limit_threads() -> None:
    """One OpenCV thread per node process (OPENCV_FOR_THREADS_NUM, default 1): the graph is
    several processes on few cores, where a thread pool per process only contends; and the
    allocator tuned for messages of images (voxpose_common.dds.tune_malloc)."""
    tune_malloc()
    try:
        import cv2
    except ImportError:
        return
    cv2.setNumThreads(int(os.environ.get("OPENCV_FOR_THREADS_NUM", "1") or 1))


STOP_TIMEOUT_S = 8.0  # a stop asked for and the main thread not in its cleanup after this long: it hung


class StopWatch:
    """A thread that watches for a stop (rclpy's signal handler shuts the context down at SIGINT or
    SIGTERM, from C, wherever the main thread is): when the main thread has not reached its cleanup
    (cancel()) within `timeout` s of it, every thread's stack goes into the log and the process
    exits (seen about once in 50 graph runs: a node that never left its executor after SIGINT)."""

    def __init__(self, ok: Callable[[], bool], timeout: float = STOP_TIMEOUT_S, poll: float = 0.25,
                 exit_fn: Callable[[int], None] | None = None) -> None:
        self._ok, self._timeout, self._poll = ok, timeout, poll
        self._exit = exit_fn or os._exit
        self._done = threading.Event()
        self.fired = False
        threading.Thread(target=self._run, name="stop watch", daemon=True).start()

    def cancel(self) -> None:
        self._done.set()

    def _run(self) -> None:
        since: float | None = None
        while not self._done.wait(self._poll):
            if self._ok():
                since = None
                continue
            since = time.monotonic() if since is None else since
            if time.monotonic() - since >= self._timeout:
                self.fired = True
                print(f"asked to stop {self._timeout:.0f} s ago and still not in its cleanup: where each thread is, "
                      "then exiting", file=sys.stderr, flush=True)
                faulthandler.dump_traceback(all_threads=True)
                self._exit(0)
                return
