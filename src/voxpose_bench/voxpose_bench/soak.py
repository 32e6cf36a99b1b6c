"""`voxpose bench soak`: the live graph on a looping recording for N minutes, as a studio or a
robot runs it all day.

The supervisor's graph (sensor-data QoS in, as with cameras) is fed by the bag player looping a
recording (`loop`, `restamp_loops`: every pass's stamps follow the last). Every `sample_s` the
resident memory (VmRSS) of every node process is read from /proc; a watcher node of this process
measures each pose's latency (the last camera's image published -> its pose arriving) and the
poses per second. Every minute a line per node is printed; at the end, each node's RSS growth per
hour (least squares over the samples after the warm-up) and the latency p95 of the last minute
against the second's, with a PNG of RSS and latency over time.

The watcher keeps only the current interval's latencies and the image stamps of the last
STAMP_WINDOW_S seconds, so that a soak of any length measures in bounded memory itself.
"""

from __future__ import annotations

import json
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from voxpose_common.stamps import stamp_to_ns
from voxpose_tools.supervisor import Graph, GraphWatcher, NodeSpec, executable

STAMP_WINDOW_S = 10.0  # image stamps older than this (by arrival) can no longer get a latency
GRAPH_UP_S = 60.0


def rss_kb(pid: int) -> int | None:
    """Resident set size of a process (VmRSS, kB), None when it has gone."""
    try:
        for line in Path(f"/proc/{pid}/status").read_text().splitlines():
            if line.startswith("VmRSS:"):
                return int(line.split()[1])
    except (OSError, ValueError, IndexError):
        return None
    return None


@dataclass
class Interval:
    """What one sampling interval saw."""

    t_s: float  # end of the interval, s since the player started
    rss_kb: dict[str, int]  # node -> VmRSS at the end of the interval
    poses: int
    latency_ms_median: float
    latency_ms_p95: float


@dataclass
class SoakResult:
    minutes: float
    rate_hz: float
    warmup_s: float
    cameras: int
    intervals: list[Interval] = field(default_factory=list)
    minute_stats: list[tuple[int, float, float]] = field(default_factory=list)  # poses, latency median, p95 (ms)
    dead: dict[str, int] = field(default_factory=dict)

    def growth_kb_per_hour(self, node: str) -> float:
        """Least-squares slope of the node's RSS over the samples after the warm-up (kB / h)."""
        pts = [(iv.t_s, iv.rss_kb[node]) for iv in self.intervals if iv.t_s >= self.warmup_s and node in iv.rss_kb]
        if len(pts) < 3:
            return float("nan")
        t, r = np.array(pts, float).T
        return float(np.polyfit(t, r, 1)[0] * 3600.0)

    def step_kb_per_hour(self, node: str) -> float:
        """A growth per hour that a short run can bound without flaking: the median step of the
        RSS's lower envelope after the warm-up (each sample replaced by the lowest RSS from it to
        the end, so an allocation that comes and goes, the tracker's 0.75 MB, is no step), per
        hour. A steady leak raises nearly every step, a one-off rise (an allocator arena, a DDS
        pool growing once) only one."""
        pts = [(iv.t_s, iv.rss_kb[node]) for iv in self.intervals if iv.t_s >= self.warmup_s and node in iv.rss_kb]
        if len(pts) < 3:
            return float("nan")
        t, r = np.array(pts, float).T
        envelope = np.minimum.accumulate(r[::-1])[::-1]
        return float(np.median(np.diff(envelope) / np.diff(t)) * 3600.0)

    def minute_p95(self, minute: int) -> float:
        """Latency p95 over every pose of the given minute (1-based)."""
        return self.minute_stats[minute - 1][2] if 0 < minute <= len(self.minute_stats) else float("nan")

    def nodes(self) -> list[str]:
        return sorted({n for iv in self.intervals for n in iv.rss_kb})


def _latency_stats(lat: list[float]) -> tuple[float, float]:
    if not lat:
        return float("nan"), float("nan")
    return 1000.0 * float(np.median(lat)), 1000.0 * float(np.percentile(lat, 95))


class LatencyMeter:
    """Latency of poses against their image's publication, over a bounded window of stamps."""

    def __init__(self, window_s: float = STAMP_WINDOW_S) -> None:
        self.window_s = window_s
        self.sent: dict[int, float] = {}  # image stamp -> arrival (monotonic s)
        self.latencies: list[float] = []  # this interval's
        self.minute: list[float] = []  # this minute's
        self.poses = 0
        self.minute_poses = 0

    def image(self, stamp_ns: int, now: float) -> None:
        self.sent[stamp_ns] = now
        if len(self.sent) > 4 * 30 * self.window_s:  # prune now and then, not at every image
            self.sent = {s: t for s, t in self.sent.items() if now - t <= self.window_s}

    def pose(self, stamp_ns: int, now: float) -> None:
        self.poses += 1
        self.minute_poses += 1
        t = self.sent.get(stamp_ns)
        if t is not None and t <= now:
            self.latencies.append(now - t)
            self.minute.append(now - t)

    def take(self) -> tuple[int, list[float]]:
        """This interval's poses and latencies; starts the next interval."""
        out = (self.poses, self.latencies)
        self.poses, self.latencies = 0, []
        return out

    def take_minute(self) -> tuple[int, float, float]:
        """This minute's poses, latency median and p95 (ms); starts the next minute."""
        out = (self.minute_poses, *_latency_stats(self.minute))
        self.minute_poses, self.minute = 0, []
        return out


def player_spec(bag: Path, rate_hz: float, topics: list[str], source_hz: float = 15.0) -> NodeSpec:
    listed = "[" + ",".join(f"'{t}'" for t in topics) + "]"
    return NodeSpec("/bag_player", [executable("voxpose_tools", "bag_player"), "--ros-args",
                                    "-p", f"bag:={bag.resolve()}", "-p", f"rate:={rate_hz / source_hz}",
                                    "-p", "loop:=true", "-p", "restamp_loops:=true",
                                    "-p", "wait_for_subscribers:=10.0", "-p", "settle:=2.0",
                                    "-p", f"topics:={listed}"])


def run_soak(bag: Path, minutes: float, rate_hz: float, domain_id: int, log_dir: Path,
             warmup_s: float = 300.0, sample_s: float = 30.0, params: Path | None = None,
             report: Callable[[str], None] = print) -> SoakResult:
    """Run the graph for `minutes` on the looping recording; one Interval every sample_s."""
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Image

    from voxpose_common.qos import RESULT_QOS
    from voxpose_msgs.msg import BodyPose

    graph = Graph(bag / "rig.yaml", params, log_dir, domain_id=domain_id)
    watcher = GraphWatcher(domain_id)
    meter = LatencyMeter()
    def on_image(m: Any) -> None:
        meter.image(stamp_to_ns(m.header.stamp), time.monotonic())

    def on_pose(m: Any) -> None:
        meter.pose(stamp_to_ns(m.header.stamp), time.monotonic())

    watcher.node.create_subscription(Image, graph.rig.cameras[-1].image_topic, on_image, qos_profile_sensor_data)
    watcher.node.create_subscription(BodyPose, "/voxpose/body_pose", on_pose, RESULT_QOS)
    result = SoakResult(minutes, rate_hz, warmup_s, len(graph.rig.cameras))
    try:
        graph.start()
        missing = watcher.wait_for_nodes([s.name for s in graph.specs()], GRAPH_UP_S, graph)
        missing += watcher.wait_for_subscribers([c.image_topic for c in graph.rig.cameras], GRAPH_UP_S, graph)
        if missing:
            raise RuntimeError(f"graph did not come up: {missing} (logs: {log_dir})")
        player = player_spec(bag, rate_hz, [c.image_topic for c in graph.rig.cameras])
        graph.start([player])
        watcher.spin_for(2.5)  # the player's settling: the soak's clock starts with its first images
        meter.take()
        meter.take_minute()
        t0 = time.monotonic()
        end, next_sample, next_minute = t0 + 60.0 * minutes, t0 + sample_s, t0 + 60.0
        while time.monotonic() < end:
            watcher.spin_for(min(0.5, max(0.0, next_sample - time.monotonic())))
            if graph.dead():
                result.dead = graph.dead()
                raise RuntimeError(f"nodes died during the soak: {result.dead} (logs: {log_dir})")
            now = time.monotonic()
            if now >= next_sample:
                next_sample += sample_s
                poses, lat = meter.take()
                med, p95 = _latency_stats(lat)
                rss = {n: r for n, p in graph.procs.items() if n != player.name and (r := rss_kb(p.pid)) is not None}
                result.intervals.append(Interval(now - t0, rss, poses, med, p95))
            if now >= next_minute:
                next_minute += 60.0
                result.minute_stats.append(meter.take_minute())
                report(minute_line(result))
    finally:
        graph.stop()
        watcher.close()
    return result


def minute_line(result: SoakResult) -> str:
    """What the last minute showed: each node's RSS, latency median / p95, poses per second."""
    poses, med, p95 = result.minute_stats[-1]
    rss = ", ".join(f"{n.strip('/')} {kb / 1024:.1f}" for n, kb in sorted(result.intervals[-1].rss_kb.items()))
    return (f"soak {len(result.minute_stats):3d} min: {poses / 60.0:.1f} poses/s, latency median {med:.0f} ms, "
            f"p95 {p95:.0f} ms; RSS MB: {rss}")


def format_result(result: SoakResult) -> str:
    """The table of the end: RSS at the end of the warm-up and at the end, growth per hour."""
    out = [f"{result.minutes:.0f} min at {result.rate_hz:.0f} Hz x {result.cameras} cameras"
           f"; growth: least squares over the samples after the first {result.warmup_s / 60:.0f} min", "",
           "| node | RSS after warm-up, MB | RSS at the end, MB | growth, MB / h (least squares) | "
           "median step, MB / h |", "|---|---|---|---|---|"]
    after = [iv for iv in result.intervals if iv.t_s >= result.warmup_s]
    for n in result.nodes():
        a = after[0].rss_kb.get(n, 0) / 1024 if after else float("nan")
        e = result.intervals[-1].rss_kb.get(n, 0) / 1024 if result.intervals else float("nan")
        out.append(f"| {n} | {a:.1f} | {e:.1f} | {result.growth_kb_per_hour(n) / 1024:+.2f} | "
                   f"{result.step_kb_per_hour(n) / 1024:+.2f} |")
    minutes = len(result.minute_stats)
    second, last = result.minute_p95(2), result.minute_p95(minutes)
    total = sum(iv.poses for iv in result.intervals)
    span = result.intervals[-1].t_s if result.intervals else 1.0
    out += ["", f"poses: {total} ({total / span:.1f} / s); latency p95: minute 2 {second:.0f} ms, minute {minutes} "
                f"{last:.0f} ms ({100 * (last / second - 1):+.0f} %)"]
    if minutes >= 10:  # single minutes on a shared machine vary; five against five as well
        first5 = float(np.median([m[2] for m in result.minute_stats[1:6]]))
        last5 = float(np.median([m[2] for m in result.minute_stats[-5:]]))
        out.append(f"latency p95, median of minutes 2-6: {first5:.0f} ms, of the last 5: {last5:.0f} ms "
                   f"({100 * (last5 / first5 - 1):+.0f} %)")
    return "\n".join(out)


def figure(result: SoakResult, path: Path) -> Path:
    """RSS of every node and the latency median / p95 over time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 7), sharex=True)
    t = np.array([iv.t_s for iv in result.intervals]) / 60.0
    for n in result.nodes():
        ax1.plot(t, [iv.rss_kb.get(n, np.nan) / 1024 for iv in result.intervals], label=n.strip("/"))
    ax1.axvline(result.warmup_s / 60.0, color="0.6", ls="--", lw=1)
    ax1.set_ylabel("RSS, MB")
    ax1.legend(fontsize=8, ncol=3)
    ax1.set_title(f"voxpose soak: {result.rate_hz:.0f} Hz, {result.minutes:.0f} min (dashed: end of warm-up)")
    ax2.plot(t, [iv.latency_ms_median for iv in result.intervals], label="median")
    ax2.plot(t, [iv.latency_ms_p95 for iv in result.intervals], label="p95")
    ax2.set_ylabel("latency, ms")
    ax2.set_xlabel("minutes")
    ax2.legend(fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def save(result: SoakResult, path: Path) -> None:
    path.write_text(json.dumps(asdict(result), indent=1))
