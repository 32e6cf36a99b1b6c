"""`voxpose bench graph`: the whole graph live (sensor-data QoS in, as with cameras), fed by the
bag player at 15 and 30 Hz: per-stage ms per frame, poses per second, and latency from the moment
a frame set's images are published to the moment its pose arrives.

The input is a 12 s studio recording (the `slow` motion, 180 frames with the person), rendered
once into out/bench/graph-recording-v3: long enough that the one acquisition at its start does not
set the percentiles, and played as recorded (no restamping in the player).

Rows: 15 and 30 Hz with each segmentation node learning its background from the first 20 frames
(the learning, about 0.3 s per camera, delays the first second of poses), and 30 Hz with
background models learned beforehand and loaded (a deployment's usual start); the same with
carving reading the silhouettes as 1-bit PNG; then the same with four capture nodes in
front instead of the player, each playing its camera's images from an AVI file at 30 Hz
(lossless PNG, then MJPG), their backgrounds learned from the decoded frames; then the player
replaying the recording as image_transport's compressed topics (PNG, then JPEG q90 with
the segmentation's parameters for compressed input)."""

from __future__ import annotations

import os
import re
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from voxpose_bench.graph_breakdown import frame_times, load_traces, node_breakdown, published_sets, stage_latency
from voxpose_bench.segmentation import COMPRESSED_PARAMS, learned_backgrounds
from voxpose_capture.videos import bag_from_videos
from voxpose_common.bag_io import compress_images, open_reader, read_topics
from voxpose_common.breakdown import TRACE_ENV
from voxpose_common.image_conversions import compressed_to_array
from voxpose_common.rig import load_rig
from voxpose_common.stamps import stamp_to_ns
from voxpose_sim.record import RecordingSpec, record
from voxpose_tools.supervisor import Graph, GraphWatcher, NodeSpec, executable

BACKGROUND_FRAMES = 20  # the recording's empty-scene frames, which the segmentation nodes learn from
CAPTURE_START_BENCH_S = 8.0  # capture rows: the capture nodes' common start, this long after they are started
TIMING = re.compile(r"\[(?P<stage>[^\]]+)\] timing: (?P<n>\d+) frames, median (?P<med>[\d.]+) ms, p95 (?P<p95>[\d.]+) ms")


def _subscribe(watcher: GraphWatcher, topic: str, cls, qos, sink: dict) -> None:
    def cb(msg) -> None:
        sink.setdefault(stamp_to_ns(msg.header.stamp), []).append(time.monotonic())

    watcher.node.create_subscription(cls, topic, cb, qos)


def _stamps(bag: Path):
    with open_reader(bag) as r:
        conns = [c for c in r.connections if c.topic in ("/cam0/image_raw", "/cam0/image_raw/compressed")][:1]
        for _c, t, _raw in r.messages(connections=conns):
            yield t


def saved_backgrounds(bag: Path, out_dir: Path, frames: int = BACKGROUND_FRAMES, compressed: bool = False) -> Path:
    """Learn every camera's background from the bag's first frames, save the models (.npz) and
    return a parameters file that makes each segmentation node load its own (a deployment learns
    once, with `save_background_model`, and loads it at every start)."""
    rig = load_rig(bag / "rig.yaml")
    suffix = "/compressed" if compressed else ""
    topics = read_topics(bag, lambda t: t in {c.image_topic + suffix for c in rig.cameras})
    images = {c.name: topics[c.image_topic + suffix] for c in rig.cameras}
    if compressed:  # the compressed frames, decoded, with the parameters for compressed input

        models = learned_backgrounds(images, frames, COMPRESSED_PARAMS, decode=compressed_to_array)
    else:
        models = learned_backgrounds(images, frames)
    lines = []
    for cam in rig.cameras:
        path = out_dir / f"{cam.name}_background.npz"
        models[cam.name][0].save(path)
        lines += [f"/{cam.name}/segmentation:", "  ros__parameters:", f"    background_model: '{path.resolve()}'"]
        if compressed:  # the classification's part of the parameters for compressed input
            lines += ["    shadow_cd_factor: 2.0"]
    params = out_dir / "saved_backgrounds.yaml"
    params.write_text("\n".join(lines) + "\n")
    return params


def bench_videos(bag: Path, out_dir: Path, fps: float = 30.0, fourcc: str = "png ") -> list[Path]:
    """The recording's camera images as one AVI per camera at `fps`, for the capture nodes:
    `png ` is lossless (2 ms a frame to decode at 320x240), MJPG is what many cameras send
    (0.6 ms, but up to 31 grey levels off)."""
    import cv2

    writers: dict[str, cv2.VideoWriter] = {}
    with open_reader(bag) as r:
        conns = [c for c in r.connections if c.topic.endswith("/image_raw")]
        for c, _t, raw in r.messages(connections=conns):
            m = r.deserialize(raw, c.msgtype)
            img = np.frombuffer(m.data, np.uint8).reshape(m.height, m.width, 3)
            if c.topic not in writers:
                writers[c.topic] = cv2.VideoWriter(str(out_dir / (c.topic.strip("/").replace("/", "_") + ".avi")),
                                                   cv2.VideoWriter.fourcc(*fourcc), fps, (m.width, m.height))
            writers[c.topic].write(np.ascontiguousarray(img[:, :, ::-1]))
    for w in writers.values():
        w.release()

    return [out_dir / (c.image_topic.strip("/").replace("/", "_") + ".avi") for c in load_rig(bag / "rig.yaml").cameras]


def videos_bag(bag: Path, videos: list[Path], out_dir: Path) -> Path:
    """The videos' frames as a bag (what the capture nodes publish), with the recording's rig."""
    import shutil

    out = out_dir / "from-videos"
    bag_from_videos(load_rig(bag / "rig.yaml"), videos, out)
    shutil.copy(bag / "rig.yaml", out / "rig.yaml")
    return out


def run_rate(bag: Path, rate: float, domain_id: int, log_dir: Path, params: Path | None = None,
             videos: list[Path] | None = None, compressed: bool = False, silhouette_transport: str = "raw",
             saved: bool = False) -> dict:
    """One row (saved: the parameters load saved background models): the bag player at 15 Hz x
    rate, or (videos) capture nodes playing one video file per camera at the videos' own rate (15
    Hz x rate as well), in front of the graph. Each row logs into a folder of its own under
    log_dir; the nodes trace their frames there ($VOXPOSE_TRACE_DIR), which gives when each frame
    set's images were published."""
    from voxpose_common.qos import RESULT_QOS
    from voxpose_msgs.msg import BodyPose

    row_dir = Path(tempfile.mkdtemp(prefix="row-", dir=log_dir))
    trace_dir = row_dir / "trace"
    os.environ[TRACE_ENV] = str(trace_dir)  # (the graph's processes inherit it)
    try:
        graph = Graph(bag / "rig.yaml", params, row_dir, domain_id=domain_id,
                      image_transport="compressed" if compressed else "raw", silhouette_transport=silhouette_transport)
        watcher = GraphWatcher(domain_id)
        poses: dict[int, list[float]] = {}
        _subscribe(watcher, "/voxpose/body_pose", BodyPose, RESULT_QOS, poses)
        n_sets, cpu = _play(graph, watcher, bag, rate, row_dir, params, videos, compressed)
    finally:
        os.environ.pop(TRACE_ENV, None)
    traces = load_traces(trace_dir)
    images = published_sets(traces)
    return {
        "input_hz": 15.0 * rate, "background": "saved" if saved else "learned",
        "frame_sets_sent": len(images),
        "input": ("bag player" + (f" ({bag.name})" if compressed else "")
                  + (" (PNG silhouettes)" if silhouette_transport == "compressed" else "")) if videos is None
        else f"capture nodes ({videos[0].parent.name} files)",
        **_pose_timing(images, poses, rate, n_sets),
        "stages": _stage_timings(row_dir),
        **_latencies(images, poses, rate),
        **node_breakdown(row_dir, cpu, images, len(images)),
        "stage_latency": stage_latency(traces, images, poses, BACKGROUND_FRAMES),
        "frame_ms": frame_times(traces, BACKGROUND_FRAMES),
    }


def _feeders(graph: Graph, bag: Path, rate: float, params: Path | None, videos: list[Path] | None,
             compressed: bool) -> list[NodeSpec]:
    """What feeds the graph: the bag player at 15 Hz x rate, or one capture node per video file."""
    suffix = "/compressed" if compressed else ""
    topics = "[" + ",".join(f"'{c.image_topic}{suffix}'" for c in graph.rig.cameras) + "]"
    if videos is None:
        return [NodeSpec("/bag_player", [executable("voxpose_tools", "bag_player"), "--ros-args", "-p",
                                         f"bag:={bag.resolve()}", "-p", f"rate:={rate}",
                                         "-p", "wait_for_subscribers:=10.0", "-p", "settle:=2.0",
                                         "-p", "exit_when_done:=true", "-p", f"topics:={topics}"])]
    from voxpose_tools.live import LiveOptions, capture_specs, check_sources

    opts = LiveOptions(bag / "rig.yaml", [str(v) for v in videos], params=params)
    # a common start time far enough ahead that four capture processes starting at once on two
    # cores are ready for it (a file source skips the frames it is late for, as a camera would)
    return capture_specs(opts, graph.rig, check_sources(graph.rig, opts.sources),
                         start_stamp=round(time.time() + CAPTURE_START_BENCH_S, 3))


def _play(graph: Graph, watcher: GraphWatcher, bag: Path, rate: float, log_dir: Path, params: Path | None,
          videos: list[Path] | None, compressed: bool) -> tuple[int, list[tuple[float, dict[str, float]]]]:
    """Bring the graph up, feed it the recording once, take it down; the frame sets in the bag, and
    every node's CPU time sampled while it played (time.monotonic(), {node: CPU s})."""
    cpu: list[tuple[float, dict[str, float]]] = []
    try:
        graph.start()
        missing = watcher.wait_for_nodes([s.name for s in graph.specs()], 60.0, graph)
        missing += watcher.wait_for_subscribers([c.image_topic + ("/compressed" if compressed else "")
                                                 for c in graph.rig.cameras] + ["/voxpose/voxels"], 60.0, graph)
        if missing:
            raise RuntimeError(f"graph did not come up: {missing} (logs: {log_dir})")
        feeders = _feeders(graph, bag, rate, params, videos, compressed)
        n_sets = len(list(_stamps(bag)))
        duration = n_sets / (15.0 * rate)
        t0 = time.monotonic()
        graph.start(feeders)
        end = t0 + duration + 30.0  # the feeders start, wait for their subscribers, settle, play, exit
        while any(graph.procs[f.name].poll() is None for f in feeders) and time.monotonic() < end:
            watcher.spin_for(0.2)
            cpu.append((time.monotonic(), graph.cpu_by_node()))
        for f in feeders:
            graph.stop_node(f.name)
        for _ in range(5):  # the last poses
            watcher.spin_for(0.3)
            cpu.append((time.monotonic(), graph.cpu_by_node()))
    finally:
        graph.stop()
        watcher.close()
    return n_sets, cpu


def _stage_timings(log_dir: Path) -> dict[str, list[tuple[int, float, float]]]:
    """Each stage's timing lines in the node logs: (frames, median ms, p95 ms) per node."""
    stages: dict[str, list[tuple[int, float, float]]] = {}
    for log in sorted(log_dir.glob("*.log")):
        for m in TIMING.finditer(log.read_text(errors="replace")):
            stages.setdefault(m["stage"], []).append((int(m["n"]), float(m["med"]), float(m["p95"])))
    return stages


def _pose_timing(images: dict[int, list[float]], poses: dict[int, list[float]], rate: float, n_sets: int) -> dict:
    """Poses and frame sets per second over the span in which the frame sets after the background
    came (the player's start-up and settling excluded)."""
    index = {st: i for i, st in enumerate(sorted(images))}
    n_poses_after = sum(len(v) for st, v in poses.items() if index.get(st, 0) >= BACKGROUND_FRAMES)
    sent_times = sorted(t for st, v in images.items() if index[st] >= BACKGROUND_FRAMES for t in v)
    span = sent_times[-1] - sent_times[0] + 1.0 / (15.0 * rate) if sent_times else 1.0
    return {"poses": sum(len(v) for v in poses.values()), "poses_after_background": n_poses_after,
            "frame_sets_in_bag": n_sets, "poses_per_s": n_poses_after / span, "sets_per_s": len(sent_times) / span}


def _latencies(images: dict[int, list[float]], poses: dict[int, list[float]], rate: float) -> dict:
    """Latency: a pose against the last publication of its frame set's images before it, over the
    frame sets after the background frames; "steady": after the first 2 s of those."""
    lat, steady, series = [], [], []
    index = {st: i for i, st in enumerate(sorted(images))}
    steady_from = BACKGROUND_FRAMES + int(2 * 15.0 * rate)
    for stamp, arrivals in sorted(poses.items()):
        sent = images.get(stamp, [])
        for a in arrivals:
            before = [s for s in sent if s <= a]
            if before and index[stamp] >= BACKGROUND_FRAMES:
                lat.append(a - max(before))
                series.append((index[stamp], a - max(before)))
                if index[stamp] >= steady_from:
                    steady.append(a - max(before))
    return {
        "latency_ms_median": 1000 * float(np.median(lat)) if lat else float("nan"),
        "latency_ms_p95": 1000 * float(np.percentile(lat, 95)) if lat else float("nan"),
        "steady_latency_ms_p95": 1000 * float(np.percentile(steady, 95)) if steady else float("nan"),
        "latency_series": series,  # (frame set index, latency s)
        # the frame sets (index in the order sent) that got no pose, the background frames excepted
        "no_pose": [i for i, st in enumerate(sorted(images)) if i >= BACKGROUND_FRAMES and st not in poses],
    }


def bench_recording(out: Path = Path("out/bench")) -> Path:
    """The benchmark's input recording, rendered once (about 20 s) and reused."""
    spec = RecordingSpec("graph-recording-v3", motion="slow", frames=180, seed=11, noise_sigma=1.5, noise_pool=4)
    bag = out / spec.name
    if not (bag / "rig.yaml").exists():
        print(f"rendering {bag} ...", flush=True)
        out.mkdir(parents=True, exist_ok=True)
        record(spec, out, progress=False, recompress=False)  # small chunks: the player never stalls
    return bag


# the paper's pipeline, as ros2_ws/config/paper.yaml sets it: what the main rows measure
PAPER_PARAMS = """/**/segmentation:
  ros__parameters:
    method: horprasert
/tracker:
  ros__parameters:
    method: ekf
"""


def paper_params(out_dir: Path, more: Path | None = None) -> Path:
    """A parameters file of the paper's pipeline, with `more` (saved background models) after it."""
    path = out_dir / "paper.yaml"
    path.write_text(PAPER_PARAMS + (more.read_text() if more is not None else ""))
    return path


def run_person(domain_id: int = 91, out: Path = Path("out/bench")) -> list[dict]:
    """Rows of the defaults (segmentation `method: auto`: the background learned from the empty
    frames, the person model's keypoints; the fit to the hull, the silhouettes and the keypoints)
    on a 640x480 x 4 studio recording (180 frames with the person) at 7.5, 15 and 30 Hz."""
    spec = RecordingSpec("graph-recording-640", motion="slow", frames=180, width=640, height=480, seed=11,
                         noise_sigma=1.5, noise_pool=4)
    bag = out / spec.name
    if not (bag / "rig.yaml").exists():
        print(f"rendering {bag} ...", flush=True)
        out.mkdir(parents=True, exist_ok=True)
        record(spec, out, progress=False, recompress=False)
    rows = []
    for rate in (0.5, 1.0, 2.0):
        with tempfile.TemporaryDirectory() as d:
            print(f"graph at {15 * rate:.1f} Hz, 640x480, the defaults ...", flush=True)
            row = run_rate(bag, rate, domain_id, Path(d))
            row["input"] = f"640x480 x 4, the defaults, {row.get('input', '')}".strip(", ")
            rows.append(row)
    return rows


def run(bag: Path | None = None, domain_id: int = 91) -> list[dict]:
    bag = bag or bench_recording()
    rows = []
    for rate, saved, capture in ((1.0, False, ""), (2.0, False, ""), (2.0, True, ""), (2.0, True, "png "),
                                 (2.0, True, "MJPG"), (2.0, True, "bag:png"), (2.0, True, "bag:jpeg")):
        with tempfile.TemporaryDirectory() as d:
            print(f"graph at {15 * rate:.0f} Hz{', saved background models' if saved else ''}"
                  f"{f', capture nodes playing {capture.strip()} files in front' if capture else ''} ...", flush=True)
            videos = None
            if capture.startswith("bag:"):  # the player replays image_raw/compressed

                codec = capture[4:]
                cbag = Path(d) / f"{codec} compressed"
                compress_images(bag, cbag, codec, 90)
                shutil.copy(bag / "rig.yaml", cbag / "rig.yaml")
                params = saved_backgrounds(cbag, Path(d), compressed=True) if saved else None
                rows.append(run_rate(cbag, rate, domain_id, Path(d), paper_params(Path(d), params), compressed=True,
                                     saved=saved))
                continue
            if capture:
                (Path(d) / capture.strip()).mkdir()
                videos = bench_videos(bag, Path(d) / capture.strip(), 15.0 * rate, capture)
            # capture nodes deliver the videos' (JPEG-decoded) frames: their background is learned from those
            seen = videos_bag(bag, videos, Path(d)) if videos is not None else bag
            params = paper_params(Path(d), saved_backgrounds(seen, Path(d)) if saved else None)
            rows.append(run_rate(bag, rate, domain_id, Path(d), params, videos, saved=saved))
            if saved and not capture:  # the same with the silhouettes as 1-bit PNG
                rows.append(run_rate(bag, rate, domain_id, Path(d), params, silhouette_transport="compressed",
                                     saved=True))
    return rows


def format_rows(rows: list[dict]) -> str:
    """The rows as a markdown table (frame sets published of the bag's; poses of the published sets
    after the first 20, which segmentation learns from)."""
    out = ["| input | fed by | background | frame sets published (of the bag's) | poses (of the published sets after "
           "the first 20) | poses / s | latency median (p95; p95 after the first 2 s), ms | "
           "per-stage ms / frame, median (p95) |", "|---|---|---|---|---|---|---|---|"]
    for r in rows:
        st = []
        for stage, vals in sorted(r["stages"].items()):
            n = sum(v[0] for v in vals)
            med = np.average([v[1] for v in vals], weights=[max(v[0], 1) for v in vals])
            p95 = max(v[2] for v in vals)
            st.append(f"{stage} {med:.1f} ({p95:.1f})" + (f" x{len(vals)}" if len(vals) > 1 else "") + f" [{n}]")
        kept = 100.0 * r["poses_after_background"] / max(r["frame_sets_sent"] - BACKGROUND_FRAMES, 1)
        out.append(f"| {r['input_hz']:.3g} Hz x 4 cameras | {r.get('input', 'bag player')} | {r['background']} | "
                   f"{r['frame_sets_sent']} ({r['frame_sets_in_bag']}) | {r['poses_after_background']} ({kept:.0f} %) | "
                   f"{r['poses_per_s']:.1f} | "
                   f"{r['latency_ms_median']:.0f} ({r['latency_ms_p95']:.0f}; {r['steady_latency_ms_p95']:.0f}) | "
                   f"{'; '.join(st)} |")
    return "\n".join(out)
