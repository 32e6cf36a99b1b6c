"""StopWatch: a stop that the main thread does not answer within the timeout ends the process
(here: a recorded call); one it answers does not."""

import threading
import time

from voxpose_common.dds import tune_malloc
from voxpose_common.node_runtime import StopWatch


def test_a_stop_not_answered_within_the_timeout_exits() -> None:
    ok = threading.Event()
    ok.set()
    exited: list[int] = []
    watch = StopWatch(ok.is_set, timeout=0.3, poll=0.02, exit_fn=exited.append)
    time.sleep(0.2)
    assert not exited  # running, no stop asked for
    ok.clear()  # SIGINT: rclpy's handler shut the context down
    t0 = time.monotonic()
    while not exited and time.monotonic() - t0 < 3.0:
        time.sleep(0.02)
    assert exited == [0] and watch.fired and 0.25 <= time.monotonic() - t0 < 2.0


def test_a_stop_answered_in_time_does_not_exit() -> None:
    exited: list[int] = []
    watch = StopWatch(lambda: False, timeout=0.5, poll=0.02, exit_fn=exited.append)
    time.sleep(0.1)
    watch.cancel()  # the main thread reached its cleanup
    time.sleep(0.7)
    assert not exited and not watch.fired


def test_tune_malloc_applies_on_glibc() -> None:
    assert tune_malloc() is True  # Debian's glibc: both mallopt calls succeed
