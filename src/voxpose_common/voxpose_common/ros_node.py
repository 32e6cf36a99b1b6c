"""Helpers shared by the nodes: declared parameters with descriptors, counters, clean main()."""

from __future__ import annotations

import signal
import sys
import time
from collections import Counter, deque
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any

import rclpy
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from voxpose_common.dds import apply_defaults


def declare(node: Node, name: str, default: Any, description: str, read_only: bool = False) -> Any:
    """Declare a parameter with a descriptor and return its value."""
    desc = ParameterDescriptor(description=description, read_only=read_only)
    return node.declare_parameter(name, default, desc).value


class DropCounter:
    """Counts dropped inputs by reason and logs them, each reason on its own throttle (the first
    of every reason always shows): never silent, never flooding."""

    def __init__(self, node: Node, throttle_s: float = 5.0) -> None:
        self._node = node
        self._throttle = throttle_s
        self._last: dict[str, float] = {}
        self.counts: Counter[str] = Counter()

    def drop(self, reason: str, detail: str) -> None:
        self.counts[reason] += 1
        now = time.monotonic()
        if now - self._last.get(reason, -1e9) >= self._throttle:
            self._last[reason] = now
            self._node.get_logger().error(f"dropped input ({reason}, {self.counts[reason]} so far): {detail}")

    def total(self) -> int:
        return sum(self.counts.values())


class StageTimer:
    """Processing time of a node's per-frame work; `summary()` is printed at shutdown (and read
    by `voxpose bench graph`)."""

    def __init__(self, name: str, maxlen: int = 100_000) -> None:
        self.name = name
        self.samples: deque[float] = deque(maxlen=maxlen)

    @contextmanager
    def measure(self) -> Iterator[None]:
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.samples.append(time.perf_counter() - t0)

    def summary(self) -> str:
        if not self.samples:
            return f"[{self.name}] timing: 0 frames"
        ms = [1000.0 * v for v in sorted(self.samples)]
        p95 = ms[min(len(ms) - 1, int(0.95 * len(ms)))]
        return (f"[{self.name}] timing: {len(ms)} frames, median {ms[len(ms) // 2]:.2f} ms, p95 {p95:.2f} ms, "
                f"max {ms[-1]:.2f} ms")

    def print_summary(self) -> None:
        print(self.summary(), file=sys.stderr, flush=True)  # printed: the context may be shut down


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """rclpy init -> spin -> clean shutdown; exits 0 on Ctrl-C / SIGINT / external shutdown."""
    apply_defaults()
    rclpy.init(args=sys.argv if args is None else args)
    node = None
    try:
        node = factory()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)  # a second Ctrl-C must not interrupt the cleanup
        for _ in range(3):  # ... nor one that was already on its way (the recorder must close its bag)
            try:
                if node is not None:
                    node.destroy_node()
                if rclpy.ok():
                    rclpy.try_shutdown()
                break
            except KeyboardInterrupt:
                continue
    return 0
