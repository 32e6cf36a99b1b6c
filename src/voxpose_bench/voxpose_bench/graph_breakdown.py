"""Where the graph's time goes, for `voxpose bench graph`: each node's CPU time (every thread of
its process, from /proc), its callbacks and the sections of its per-frame work (the nodes'
`[<name>] breakdown:` log lines, voxpose_common.breakdown), and each frame set's way through the
graph from the nodes' traces: how long it waited before each stage and how long the stage took.

A node's CPU time outside its callbacks is what rclpy and DDS spend for it: receiving and
deserializing messages, the executor, DDS's own threads.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from voxpose_common.breakdown import load_trace, parse_line

Trace = dict[int, tuple[float, float]]  # stamp ns -> (start, end), time.monotonic() s
FEEDERS = ("bag_player", "capture")  # the trace names of what publishes the images
# a frame set's way through the graph: (stage, the traces it is made of)
STAGES = (("segmentation", "segmentation"), ("carving", "carving"), ("tracker", "tracker"))


def load_traces(folder: Path) -> dict[str, Trace]:
    """Every node's saved trace in the folder, by trace name (`segmentation_cam0`, `tracker`)."""
    return {p.stem: load_trace(p) for p in sorted(Path(folder).glob("*.npz"))}


def published_sets(traces: dict[str, Trace]) -> dict[int, list[float]]:
    """Stamp -> [when the last of the frame set's images was published], from the feeders'
    traces (the bag player's, or every capture node's)."""
    return {stamp: [span[1]] for stamp, span in feeder_spans(traces).items()}


def feeder_spans(traces: dict[str, Trace]) -> Trace:
    """Stamp -> (the first, the last of the frame set's images published), over every feeder."""
    out: Trace = {}
    for name, trace in traces.items():
        if name.startswith(FEEDERS):
            for stamp, (start, end) in trace.items():
                old = out.get(stamp, (start, end))
                out[stamp] = (min(old[0], start), max(old[1], end))
    return out


def window_cpu(samples: list[tuple[float, dict[str, float]]], t0: float, t1: float) -> dict[str, float]:
    """Each node's CPU seconds between the samples nearest t0 and t1 (a node missing from one of
    them: not counted)."""
    if not samples:
        return {}
    times = np.array([t for t, _ in samples])
    a = samples[int(np.argmin(np.abs(times - t0)))][1]
    b = samples[int(np.argmin(np.abs(times - t1)))][1]
    return {n: b[n] - a[n] for n in b if n in a}


def node_breakdown(log_dir: Path, cpu: list[tuple[float, dict[str, float]]], images: dict[int, list[float]],
                   n_sets: int) -> dict[str, Any]:
    """Per node over the frame sets published: CPU ms a set and its share of the two cores (from
    the first set's publication to half a second after the last), the callbacks' and the
    sections' ms a set (the node's breakdown line)."""
    logs: dict[str, dict[str, Any]] = {}
    for log in sorted(Path(log_dir).glob("*.log")):
        logs.update(parse_line(log.read_text(errors="replace")))
    sent = sorted(t for v in images.values() for t in v)
    out: dict[str, Any] = {"cpu_ms_per_set": {}, "cpu_share": {}, "breakdown": logs}
    if not sent or n_sets <= 0:
        return out
    t0, t1 = sent[0], sent[-1] + 0.5
    for node, seconds in window_cpu(cpu, t0, t1).items():
        out["cpu_ms_per_set"][node] = 1000.0 * seconds / n_sets
        out["cpu_share"][node] = seconds / (2.0 * (t1 - t0))
    return out


def stage_latency(traces: dict[str, Trace], images: dict[int, list[float]], poses: dict[int, list[float]],
                  skip: int = 0) -> dict[str, list[float]]:
    """Per part of a frame set's way, [median, p95] ms over the sets after the first `skip`: the
    wait before each stage (from the previous stage's end; for segmentation from the publication
    of the set's first image), each stage (its first start to its last end: the segmentation of
    every camera), and the tracker's end to the pose's arrival at the benchmark (negative: the
    pose left before the tracker's markers and TF)."""
    parts: dict[str, list[float]] = {}
    first = feeder_spans(traces)
    for stamp in sorted(images)[skip:]:
        prev = first.get(stamp, (images[stamp][0],))[0]
        ok = True
        steps: list[tuple[str, float]] = []
        for stage, prefix in STAGES:
            spans = [t[stamp] for name, t in traces.items() if name.startswith(prefix) and stamp in t]
            if not spans:
                ok = False
                break
            start, end = min(s for s, _ in spans), max(e for _, e in spans)
            steps += [(f"wait before {stage}", start - prev), (stage, end - start)]
            prev = end
        if not ok or stamp not in poses:
            continue
        steps.append(("to the benchmark", poses[stamp][0] - prev))
        for name, seconds in steps:
            parts.setdefault(name, []).append(1000.0 * seconds)
    return {k: [float(np.median(v)), float(np.percentile(v, 95))] for k, v in parts.items()}


def frame_times(traces: dict[str, Trace], skip: int = 0) -> dict[str, list[float]]:
    """Per traced stage node, [p10, median, p95] of its frames' time (start to end), ms, over the
    frames after its first `skip`: the p10 is its uncontended speed, which other load hardly moves."""
    out = {}
    for name, trace in traces.items():
        if name.startswith(FEEDERS):
            continue
        ms = [1000.0 * (e - s) for _, (s, e) in sorted(trace.items())[skip:]]
        if ms:
            out[name] = [float(np.percentile(ms, q)) for q in (10, 50, 95)]
    return out


def _per_set(entries: dict[str, list[float]], n_sets: int) -> str:
    """name CPU (wall) ms a frame set, the largest first."""
    return ", ".join(f"{k} {v[2] / n_sets:.2f} ({v[1] / n_sets:.2f})"
                     for k, v in sorted(entries.items(), key=lambda kv: -kv[1][2]) if v[1] / n_sets >= 0.005)


def callback_ms(summary: dict[str, Any], n_sets: int, column: int = 2) -> float:
    """A node's callbacks, CPU (column 2) or wall (1) ms a frame set."""
    return sum(v[column] for v in summary.get("callbacks", {}).values()) / max(n_sets, 1)


def format_breakdown(rows: list[dict]) -> str:
    """Per row and node: CPU, callbacks, what is outside them, and the sections (CPU and wall ms a
    frame set); then the frame sets' way through the graph."""
    out = ["| row | node | CPU ms / set (share of 2 cores) | in callbacks: CPU (wall) ms / set | outside callbacks "
           "(rclpy, DDS), ms / set | sections: CPU (wall) ms / set |", "|---|---|---|---|---|---|"]
    for i, r in enumerate(rows, 1):
        n = max(r.get("frame_sets_sent", 0), 1)
        logs = r.get("breakdown", {})
        for node, ms in sorted(r.get("cpu_ms_per_set", {}).items()):
            bd = logs.get(_log_name(node), {})
            cb = callback_ms(bd, n)
            out.append(f"| {i} | {node} | {ms:.2f} ({100 * r['cpu_share'][node]:.1f} %) | "
                       f"{cb:.2f} ({callback_ms(bd, n, 1):.2f}): {_per_set(bd.get('callbacks', {}), n)} | "
                       f"{max(ms - cb, 0.0):.2f} | {_per_set(bd.get('sections', {}), n)} |")
    out += ["", "| row | " + " | ".join(_WAY) + " |", "|---|" + "---|" * len(_WAY)]
    for i, r in enumerate(rows, 1):
        way = r.get("stage_latency", {})
        out.append(f"| {i} | " + " | ".join(f"{way[k][0]:.1f} ({way[k][1]:.1f})" if k in way else "-" for k in _WAY)
                   + " |")
    return "\n".join(out)


_WAY = ("wait before segmentation", "segmentation", "wait before carving", "carving", "wait before tracker",
        "tracker", "to the benchmark")


def _log_name(node: str) -> str:
    """A node's breakdown name from its fully qualified name (/cam0/segmentation -> segmentation cam0)."""
    parts = node.strip("/").split("/")
    if len(parts) == 2:
        return f"{parts[1]} {parts[0]}"
    return parts[0]
