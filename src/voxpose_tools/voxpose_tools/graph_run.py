"""A running graph, as `process` and `live` drive it: start it and wait until it is connected,
follow its poses and the recorder's status, drain it (wait until every frame set is accounted for,
or until it stalls), and read back what the recorder wrote."""

from __future__ import annotations

import time
from collections.abc import Callable
from functools import partial
from pathlib import Path

from voxpose_common.bag_io import open_reader
from voxpose_common.rig import Rig
from voxpose_tools.pacing import stall_limit
from voxpose_tools.recording import ProcessError
from voxpose_tools.supervisor import Graph, GraphWatcher, NodeSpec, executable

# the recorder is done when its counts have not changed for RECORDER_SETTLE_S after it wrote every
# pose seen; it has fallen behind for good after RECORDER_STALL_S without any progress
RECORDER_SETTLE_S = 1.0
RECORDER_STALL_S = 30.0
# the graph's nodes must be up and connected within GRAPH_UP_S
GRAPH_UP_S = 60.0
# the graph has stalled when no pose came for STALL_S, or 3 times the longest gap between two poses
# if that is longer (pacing.stall_limit), and its stages have not been computing (more than
# BUSY_CORES of a core) meanwhile; computing or not, when no pose came for BUSY_CAP times that
STALL_S = 10.0
BUSY_CORES = 0.2
BUSY_CAP = 20.0


def recorded_topic_counts(out: Path) -> dict[str, int]:
    """Messages per topic in a recording (from its index: no message is read)."""
    with open_reader(out) as r:
        counts: dict[str, int] = {}
        for c in r.connections:
            counts[c.topic] = counts.get(c.topic, 0) + c.msgcount
        return counts


def last_errors(log_dir: Path, nodes: dict[str, int]) -> str:
    """': <the last error line of each node's log>' for nodes that died, or ''."""
    lines = []
    for name in nodes:
        log = log_dir / (name.strip("/").replace("/", "_") + ".log")
        try:
            errors = [ln.strip() for ln in log.read_text(errors="replace").splitlines()
                      if ln.startswith("error:") or "[ERROR]" in ln or "Error" in ln]
        except OSError:
            continue
        if errors:
            lines.append(f"{name}: {errors[-1]}")
    return (": " + "; ".join(lines)) if lines else ""


def recorder_spec(out: Path, topics: list[str]) -> NodeSpec:
    topic_list = "[" + ",".join(f"'{t}'" for t in topics) + "]"
    return NodeSpec("/bag_recorder", [executable("voxpose_tools", "bag_recorder"), "--ros-args",
                                      "-p", f"output:={out.resolve()}", "-p", f"topics:={topic_list}"])


def watch_outputs(watcher: GraphWatcher, out: Path | None) -> tuple[list[float], list[int], list]:
    """Start counting poses (their arrival times and header stamps) and following the recorder's
    status of `out`."""
    from diagnostic_msgs.msg import DiagnosticArray

    from voxpose_msgs.msg import BodyPose
    from voxpose_tools.bag_recorder import recorded_counts

    stamps: list[int] = []
    poses = watcher.count_messages("/voxpose/body_pose", BodyPose, stamps)
    recorded = ([None] if out is None else
                watcher.latest("/diagnostics", DiagnosticArray, partial(recorded_counts, output=str(out.resolve()))))
    return poses, stamps, recorded


def finish_recording(out: Path, poses: list[float], codes: dict[str, int], log_dir: Path) -> dict[str, int]:
    """The recording's counts per topic, once the graph is down; ProcessError when it holds fewer
    poses than were published."""
    if not (out / "metadata.yaml").exists():
        raise ProcessError(f"the recorder wrote no bag (exit codes {codes}, logs: {log_dir})")
    counts = recorded_topic_counts(out)
    stored = counts.get("/voxpose/body_pose", 0)
    if stored < len(poses):
        raise ProcessError(f"the recording holds {stored} of the {len(poses)} poses the graph published "
                           f"(the recorder fell behind; logs: {log_dir})")
    return counts


def start_graph(graph: Graph, watcher: GraphWatcher, rig: Rig, topics: list[str], segmentation: bool,
                log_dir: Path, recording: bool = True) -> None:
    """Start the graph's nodes and wait until each is up and every stage's input and the
    recorder (recording `topics`) is connected: a frame published before carving subscribes would
    be lost (volatile durability). ProcessError when that does not happen in GRAPH_UP_S."""
    graph.start()
    missing = watcher.wait_for_nodes([s.name for s in graph.specs()], GRAPH_UP_S, graph)
    if missing or graph.dead():
        raise ProcessError(f"graph did not come up: missing {missing}, exited {graph.dead()}"
                           f"{last_errors(log_dir, graph.dead())} (logs: {log_dir})")
    rec = 1 if recording else 0
    need = {t: rec for t in topics if t != "/voxpose/voxels/points"}
    need["/voxpose/voxels"] = 1 + rec  # tracker (+ recorder)
    for c in rig.cameras:
        need[c.silhouette_topic] = 1 + (rec if segmentation else 0)  # carving (+ recorder)
    need = {t: n for t, n in need.items() if n > 0}
    missing = watcher.wait_for_subscribers(need, GRAPH_UP_S, graph)
    if missing:
        raise ProcessError(f"graph not connected: no (or too few) subscribers on {missing} (logs: {log_dir})")


def longest_gap(arrivals: list[float], start: float | None = None) -> float:
    """The longest time between two consecutive arrivals (and from `start` to the first), s."""
    times = ([start] if start is not None else []) + list(arrivals)
    return max((b - a for a, b in zip(times, times[1:], strict=False)), default=0.0)


def drain(watcher: GraphWatcher, poses: list[float], expected: int, stall_s: float = STALL_S,
          done: Callable[[], bool] | None = None, started: float | None = None,
          cpu: Callable[[], float] | None = None) -> str | None:
    """Spin until every frame set is accounted for (done(), or without it `expected` poses), or
    the graph has stalled: no pose for stall_limit(stall_s, the longest gap between two poses, or
    from `started` (playback's start) to the first), and its stages not computing meanwhile (cpu():
    their CPU seconds so far), nor for BUSY_CAP times that in any case. A slow stage is waited
    for as long as it computes or its poses keep coming. None when everything came, else why the
    wait ended (for the line that names the frame sets without a pose)."""
    t_start = time.monotonic()
    last_busy, prev = t_start, (t_start, cpu() if cpu is not None else 0.0)
    while not (done() if done is not None else len(poses) >= expected):
        now = time.monotonic()
        limit = stall_limit(stall_s, longest_gap(poses, started))
        if cpu is not None and now - prev[0] >= min(1.0, 0.5 * limit):  # sampled twice a limit at least
            used = cpu()
            if (used - prev[1]) / (now - prev[0]) > BUSY_CORES:
                last_busy = now
            prev = (now, used)
        last_pose = max(t_start, poses[-1]) if poses else t_start
        if now - last_pose >= BUSY_CAP * limit:
            return (f"no pose came for {now - last_pose:.3g} s after the graph's last one, its stages still computing "
                    f"(a stage stuck, or slower than that)")
        if now - max(last_pose, last_busy) >= limit:
            return (f"no pose came for {now - last_pose:.3g} s after the graph's last one, its stages idle for "
                    f"{limit:.3g} s: it stalled")
        watcher.spin_for(0.1)
    return None


def wait_for_recorder(watcher: GraphWatcher, recorded: list, poses: int) -> None:
    """Spin until the recorder's status (recorded[0]: its counts by topic) holds at least `poses`
    poses and has not changed for RECORDER_SETTLE_S; give up after RECORDER_STALL_S without
    progress (what is missing is then reported from the bag itself)."""
    last: dict[str, int] | None = None
    changed = time.monotonic()
    while True:
        watcher.spin_for(0.1)
        now = time.monotonic()
        if recorded[0] != last:
            last, changed = recorded[0], now
        if last is not None and last.get("/voxpose/body_pose", 0) >= poses and now - changed >= RECORDER_SETTLE_S:
            return
        if now - changed >= RECORDER_STALL_S:
            return
