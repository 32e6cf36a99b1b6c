"""`voxpose live`: capture nodes (one per camera: a device, a stream or a video file) in front of
the whole graph, optionally recording every output, until Ctrl-C (or the files end)."""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from voxpose_capture.source import CaptureSettings, SourceError, actual_settings, open_capture, parse_source
from voxpose_common.dds import claim_domain
from voxpose_common.rig import Rig, RigError, load_rig
from voxpose_common.text import counted
from voxpose_tools import params_file
from voxpose_tools.graph_run import (
    drain,
    finish_recording,
    recorder_spec,
    start_graph,
    wait_for_recorder,
    watch_outputs,
)
from voxpose_tools.process import OUTPUT_TOPICS, ProcessError, check_volume_faces, describe_volume, volume_of
from voxpose_tools.supervisor import (
    Graph,
    GraphWatcher,
    NodeSpec,
    Stop,
    executable,
    ignore_signals,
    raise_on_signals,
    restore_signals,
)

# video files start playing this long after the capture nodes are started (all at the same moment)
CAPTURE_START_S = 5.0


@dataclass
class LiveOptions:
    rig: Path
    sources: list[str]
    params: Path | None = None
    record: Path | None = None
    log_dir: Path | None = None
    rate: float = 1.0  # files: playback rate factor
    loop: bool = False  # files: play again at the end
    lossless: bool = False  # reliable KEEP_ALL everywhere, files skip no frame (offline, tests)
    duration: float = 0.0  # s; 0: until Ctrl-C (or every file has ended)
    width: int = 0
    height: int = 0
    fps: float = 0.0
    pixel_format: str = ""
    compressed: bool = False
    training_frames: int | None = None  # segmentation's (None: as the parameters file sets it)
    quiet: bool = False


def check_sources(rig: Rig, sources: list[str]) -> list:
    """One source per camera of the rig, each parseable; files must exist. ProcessError in one line."""
    if len(sources) != len(rig.cameras):
        raise ProcessError(f"the rig has {len(rig.cameras)} cameras ({', '.join(rig.names)}), "
                           f"{len(sources)} sources given: give one per camera, in the rig's order")
    specs = []
    for i, (cam, text) in enumerate(zip(rig.cameras, sources, strict=True)):
        try:
            spec = parse_source(text)
        except SourceError as exc:
            raise ProcessError(f"source {i} ({cam.name}): {exc}") from exc
        if spec.kind == "file" and not Path(str(spec.target)).is_file():
            raise ProcessError(f"source {i} ({cam.name}): file {spec.target} not found")
        specs.append(spec)
    return specs


def file_frames(specs: list) -> int:
    """Frames of the shortest file source (0 when a source is live)."""
    counts = []
    for spec in specs:
        if spec.live:
            return 0
        try:
            cap = open_capture(spec, CaptureSettings())
        except SourceError:
            return 0  # the capture node reports it
        counts.append(actual_settings(cap, spec).frames)
        cap.release()
    return min(counts) if counts else 0


def _quoted(text: str) -> str:
    """A parameter value that --ros-args reads as this string (YAML single quotes)."""
    return "'" + text.replace("'", "''") + "'"


def capture_specs(opts: LiveOptions, rig: Rig, sources: list, start_stamp: float) -> list[NodeSpec]:
    nodes = []
    files_end = all(not s.live for s in sources) and not opts.loop
    for cam, src in zip(rig.cameras, sources, strict=True):
        cmd = [executable("voxpose_capture", "capture_node"), "--ros-args",
               "-r", f"__ns:=/{cam.name}", "-r", f"image_raw:={cam.image_topic}",
               "-r", f"camera_info:={cam.camera_info_topic}", "-r", f"image_raw/compressed:={cam.image_topic}/compressed",
               "-p", f"source:={_quoted(str(src.target))}", "-p", f"rig_file:={opts.rig.resolve()}", "-p", f"camera:={cam.name}",
               "-p", f"rate:={float(opts.rate)}", "-p", f"loop:={str(opts.loop).lower()}",
               "-p", f"start_stamp:={start_stamp:.6f}", "-p", f"start_time:={start_stamp:.6f}",
               "-p", f"exit_when_done:={str(files_end).lower()}",
               "-p", f"lossless:={str(opts.lossless).lower()}", "-p", "wait_for_subscribers:=10.0",
               "-p", f"settle:={2.0 if opts.lossless else 0.5}", "-p", f"width:={int(opts.width)}",
               "-p", f"height:={int(opts.height)}", "-p", f"fps:={float(opts.fps)}",
               "-p", f"pixel_format:={_quoted(opts.pixel_format)}",
               "-p", f"publish_compressed:={str(opts.compressed).lower()}"]
        if opts.params is not None:
            cmd += ["--params-file", str(opts.params)]
        nodes.append(NodeSpec(f"/{cam.name}/capture", cmd))
    return nodes


def run_live(opts: LiveOptions, domain_id: int | None = None) -> dict[str, int]:
    """Run capture + graph; returns the recorded counts per topic ({} without --record) and
    prints poses per second while it runs."""
    try:
        rig = load_rig(opts.rig)
    except RigError as exc:
        raise ProcessError(str(exc)) from exc
    sources = check_sources(rig, opts.sources)
    if opts.record is not None and opts.record.exists():
        raise ProcessError(f"output {opts.record} already exists")
    if opts.params is not None and not opts.params.is_file():
        raise ProcessError(f"parameters file {opts.params} not found")
    log_dir = opts.log_dir or (opts.record.parent / f"{opts.record.name}_logs" if opts.record else Path("log/live"))
    topics = OUTPUT_TOPICS + [c.silhouette_topic for c in rig.cameras]
    topics += params_file.keypoints_topics(opts.params, rig) + params_file.tf_topics(opts.params)
    training = (params_file.training_frames(opts.params, rig) if opts.training_frames is None
                else opts.training_frames)
    extra = [recorder_spec(opts.record, topics)] if opts.record is not None else []
    if opts.record is not None:
        opts.record.parent.mkdir(parents=True, exist_ok=True)
    graph = Graph(opts.rig, opts.params, log_dir, domain_id=domain_id, lossless=opts.lossless, extra=extra)
    frames = file_frames(sources)
    if frames and not opts.quiet:
        print(f"voxpose live: note: the files play at their own rate (x{opts.rate:g}), not paced by the graph: "
              + ("with a stage slower than that their frames queue up (--lossless: none is lost, memory grows)"
                 if opts.lossless else "a stage slower than that skips frames (--lossless keeps every one)"),
              file=sys.stderr)
    watcher = GraphWatcher(domain_id)
    codes: dict[str, int] = {}
    poses: list[float] = []
    ended = False  # every file played to its end
    try:
        start_graph(graph, watcher, rig, topics, True, log_dir, recording=opts.record is not None)
        poses, _, recorded = watch_outputs(watcher, opts.record)
        # files play in step from a common start, far enough ahead for every capture node to be up
        captures = capture_specs(opts, rig, sources, start_stamp=round(time.time() + CAPTURE_START_S, 3))
        graph.start(captures)
        t0 = last_report = time.monotonic()
        reported = 0
        while True:
            watcher.spin_for(0.2)
            dead = graph.dead()
            stages = {n: c for n, c in dead.items() if not n.endswith("/capture")}
            if stages:
                raise ProcessError(f"node died during the run: {stages} (logs: {log_dir})")
            failed = {n: c for n, c in dead.items() if n.endswith("/capture") and c != 0}
            if failed:
                raise ProcessError(f"capture node failed: {failed} (logs: {log_dir})")
            now = time.monotonic()
            if not opts.quiet and now - last_report >= 5.0:
                print(f"voxpose live: {now - t0:6.1f} s, {counted(len(poses), 'pose')}, "
                      f"{(len(poses) - reported) / (now - last_report):.1f} poses/s", file=sys.stderr, flush=True)
                last_report, reported = now, len(poses)
            if all(c.name in dead for c in captures):
                ended = True
                drain(watcher, poses, max(frames - training, 0))
                break
            if opts.duration > 0 and now - t0 >= opts.duration:
                break
        if opts.record is not None:
            wait_for_recorder(watcher, recorded, len(poses))
    finally:
        saved = ignore_signals()  # a second Ctrl-C must not leave the nodes running
        try:
            codes = graph.stop()
            watcher.close()
        finally:
            restore_signals(saved)
    if ended and frames and len(poses) < frames - training:
        print(f"voxpose live: warning: {counted(len(poses), 'pose')} for the files' {counted(frames, 'frame set')}"
              + (f" (the first {training} trained the background model)" if training else "")
              + f"; see the capture, carving and tracker logs in {log_dir}", file=sys.stderr)
    if opts.record is None:
        return {"/voxpose/body_pose": len(poses)}
    return finish_recording(opts.record, poses, codes, log_dir)


def main_live(args) -> int:
    from voxpose_tools.process import requested_domain

    opts = LiveOptions(rig=Path(args.rig), sources=list(args.sources), params=Path(args.params) if args.params else None,
                       record=Path(args.record) if args.record else None, rate=args.rate, loop=args.loop,
                       lossless=args.lossless, duration=args.duration, width=args.width, height=args.height,
                       fps=args.fps, pixel_format=args.pixel_format, compressed=args.compressed)
    raise_on_signals()  # Ctrl-C, SIGTERM and SIGHUP end the run: every node is taken down
    counts: dict[str, int] = {}
    try:
        with claim_domain(requested_domain(args)) as lease:
            print(f"voxpose live: graph on ROS domain {lease.domain_id}", file=sys.stderr)
            volume = volume_of(opts.rig, opts.params) if opts.rig.is_file() else None
            if volume is not None:
                print(f"voxpose live: {describe_volume(volume)}", file=sys.stderr)
            try:
                counts = run_live(opts, domain_id=lease.domain_id)
                warning = check_volume_faces(opts.record, volume) if opts.record and volume else None
                if warning:
                    print(f"voxpose live: warning: {warning}", file=sys.stderr)
            except (Stop, KeyboardInterrupt) as exc:
                print(f"voxpose live: stopped by {exc or 'SIGINT'}; the graph is down", file=sys.stderr)
                if opts.record is not None and (opts.record / "metadata.yaml").exists():
                    from voxpose_tools.process import bag_info

                    counts = bag_info(opts.record).counts
    except (ProcessError, RigError, RuntimeError) as exc:
        print(f"voxpose live: error: {exc}", file=sys.stderr)
        return 2
    if opts.record is not None:
        print(f"recorded into {opts.record}:")
    for topic, n in sorted(counts.items()):
        print(f"  {topic:40s} {n:6d}")
    return 0
