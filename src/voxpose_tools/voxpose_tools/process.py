"""`voxpose process`: replay a bag through the DDS node graph and record every output topic.

Offline runs are lossless: every stage uses reliable QoS, and the player is paced by the graph (it
plays a frame set only once the graph has given the pose of the set PACE_WINDOW before:
voxpose_tools.pacing), so a slow stage makes the run slower, never shorter. The run ends when the
last frame set has its pose, or when the graph has stalled (graph_run.drain: no pose, and its
stages idle, for the stall timeout or 3 times the longest gap between poses); the frame sets
without a pose are then named, with why, in one line.
"""

from __future__ import annotations

import os
import shutil
import sys
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from voxpose_common.bag_io import open_reader
from voxpose_common.camera_models import make_camera
from voxpose_common.dds import claim_domain
from voxpose_common.rig import Rig, RigError, load_rig
from voxpose_common.text import counted
from voxpose_common.volume import capture_volume
from voxpose_tools import params_file
from voxpose_tools.graph_run import (
    STALL_S,
    drain,
    finish_recording,
    last_errors,
    recorder_spec,
    start_graph,
    wait_for_recorder,
    watch_outputs,
)
from voxpose_tools.recording import (
    ProcessError,
    check_foreign,
    check_recording,
    check_volume_faces,
    describe_outcome,
    frame_set_outcome,
    play_report,
)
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

# re-exported: the names other modules and the tests take from here
__all__ = ["OUTPUT_TOPICS", "STALL_S", "ProcessError", "check_recording", "check_volume_faces", "run_process"]

OUTPUT_TOPICS = ["/voxpose/voxels", "/voxpose/voxels/points", "/voxpose/body_pose", "/voxpose/body_markers",
                 "/voxpose/labelled_voxels"]


PACE_WINDOW = 4  # the player plays this many frame sets ahead of the graph's poses (lossless runs)
# the player takes the graph to have stalled (and plays on without waiting) after PACE_PATIENCE
# times the stall timeout without a pose: the first pose may come late (acquisition, training)
PACE_PATIENCE = 3.0


@dataclass
class BagInfo:
    topics: dict[str, str]
    counts: dict[str, int]
    duration_s: float


def bag_info(path: Path) -> BagInfo:
    if not path.exists():
        raise ProcessError(f"bag {path} does not exist")
    try:
        with open_reader(path) as r:
            topics = {c.topic: c.msgtype for c in r.connections}
            counts: Counter[str] = Counter()
            for c in r.connections:
                counts[c.topic] += c.msgcount
            return BagInfo(topics, dict(counts), (r.end_time - r.start_time) / 1e9)
    except Exception as exc:  # noqa: BLE001 - any reader failure is one line for the user
        raise ProcessError(f"cannot read bag {path}: {exc}") from exc


def check_topics(rig: Rig, info: BagInfo) -> str:
    """What the graph starts from: "raw" (image topics), "compressed" (`<image topic>/compressed`,
    sensor_msgs/CompressedImage, as image_transport records them) or "silhouettes" (the bag holds
    silhouettes only: no segmentation)."""
    images = [c.image_topic for c in rig.cameras]
    compressed = [f"{t}/compressed" for t in images]
    sils = [c.silhouette_topic for c in rig.cameras]
    have = set(info.topics)
    if all(t in have for t in images):
        return "raw"
    if all(t in have for t in compressed):
        return "compressed"
    if all(t in have for t in sils) and not any(t in have for t in images + compressed):
        return "silhouettes"
    missing = [t for t in images if t not in have]
    raise ProcessError(f"bag topics do not match the rig: missing {', '.join(missing)} (and no complete compressed "
                       f"or silhouette set)")


class Progress:
    """A progress bar on stderr: redrawn in place on a terminal, every 25 % otherwise."""

    def __init__(self, width: int = 30) -> None:
        self.width = width
        self.tty = sys.stderr.isatty()
        self.last = -1

    def __call__(self, frac: float, label: str) -> None:
        frac = max(0.0, min(1.0, frac))
        step = int(frac * 4)
        if not self.tty and step == self.last:
            return
        self.last = step
        n = int(round(frac * self.width))
        end = "" if self.tty else "\n"
        sys.stderr.write(f"\r[{'#' * n}{'.' * (self.width - n)}] {frac * 100:5.1f}% {label}   {end}")
        sys.stderr.flush()


def check_inputs(bag: Path, rig_path: Path, out: Path, params: Path | None) -> tuple[BagInfo, Rig, str]:
    """The bag, the rig and what the bag holds for it ("raw", "compressed" or "silhouettes"),
    the output not there yet and the parameters file there; ProcessError otherwise."""
    info = bag_info(bag)
    try:
        rig = load_rig(rig_path)
    except RigError as exc:
        raise ProcessError(str(exc)) from exc
    source = check_topics(rig, info)
    if out.exists():
        raise ProcessError(f"output {out} already exists")
    if params is not None and not params.is_file():
        raise ProcessError(f"parameters file {params} not found")
    return info, rig, source


def player_spec(bag: Path, topics: list[str], rate: float, lossless: bool, report: Path | None = None,
                pace_free: int | None = None, stall_s: float = STALL_S) -> NodeSpec:
    """The bag player for the graph's input topics; it exits when the bag is played. pace_free
    (lossless runs): pace the player by the graph's poses, the first pace_free frame sets free."""
    cmd = [executable("voxpose_tools", "bag_player"), "--ros-args",
           "-p", f"bag:={bag.resolve()}", "-p", f"rate:={float(rate)}",
           "-p", "exit_when_done:=true", "-p", "wait_for_subscribers:=10.0",
           # the stages' own links (carving -> tracker, ...) match in their own time, and volatile
           # data sent before is lost: seen once on a loaded machine
           "-p", f"settle:={2.0 if lossless else 0.0}",
           "-p", f"reliable:={str(lossless).lower()}",
           "-p", "topics:=[" + ",".join(f"'{t}'" for t in topics) + "]"]
    if report is not None:
        cmd += ["-p", f"report:={report.resolve()}"]
    if pace_free is not None:
        cmd += ["-p", "pace_topic:=/voxpose/body_pose", "-p", f"pace_window:={PACE_WINDOW}",
                "-p", f"pace_free:={int(pace_free)}", "-p", f"pace_timeout:={PACE_PATIENCE * float(stall_s)}"]
    return NodeSpec("/bag_player", cmd)


def play(graph: Graph, watcher: GraphWatcher, player: NodeSpec, progress_of: Callable[[], tuple[float, str]],
         quiet: bool, log_dir: Path, bag: Path, report: Path | None = None, total_sets: int = 0) -> None:
    """Start the player and spin until it exits, with a progress bar (progress_of: the fraction
    done and a label); a stage that dies, or a bag the player cannot read to its end, ends the run
    (ProcessError naming the input)."""
    graph.start([player])
    progress = Progress()
    while graph.procs[player.name].poll() is None:
        dead = {n: c for n, c in graph.dead().items() if n != player.name}
        if dead:
            raise ProcessError(f"node died during the run: {dead}{last_errors(log_dir, dead)} (logs: {log_dir})")
        if not quiet:
            progress(*progress_of())
        watcher.spin_for(0.2)
    code = graph.procs[player.name].returncode
    if code != 0:
        played = (play_report(report) if report is not None else None) or {}
        why = played.get("error") or f"the player exited with code {code}"
        sets = f", {len(played['frame_sets'])} of {total_sets} frame sets reached" if "frame_sets" in played else ""
        raise ProcessError(f"the input bag {bag} could not be played to its end: {why}{sets} (logs: {log_dir})")
    if not quiet:
        progress(1.0, "playback done")
        if progress.tty:
            sys.stderr.write("\n")


@dataclass
class RunPlan:
    """What a run will do: its recorded topics, the input topics played, the frame sets that
    train segmentation, and where the player reports."""

    topics: list[str]
    inputs: list[str]
    training: int
    sets: int
    report: Path


def plan_run(rig: Rig, info: BagInfo, source: str, params: Path | None, log_dir: Path,
             training_frames: int | None) -> RunPlan:
    segmentation = source != "silhouettes"
    topics = OUTPUT_TOPICS + ([c.silhouette_topic for c in rig.cameras] if segmentation else [])
    if segmentation:
        topics += params_file.keypoints_topics(params, rig)
    topics += params_file.tf_topics(params)
    inputs = [{"raw": c.image_topic, "compressed": f"{c.image_topic}/compressed",
               "silhouettes": c.silhouette_topic}[source] for c in rig.cameras]
    training = 0 if not segmentation else (params_file.training_frames(params, rig) if training_frames is None
                                           else training_frames)
    sets = max((info.counts.get(t, 0) for t in inputs), default=0)
    return RunPlan(topics, inputs, training, sets, log_dir / "bag_player.json")


def run_process(bag: Path, rig_path: Path, out: Path, params: Path | None = None, rate: float = 1.0,
                log_dir: Path | None = None, domain_id: int | None = None, quiet: bool = False,
                lossless: bool = True, training_frames: int | None = None, stall_s: float = STALL_S,
                keep_partial: bool = False) -> dict[str, int]:
    """Run the graph on the bag: check inputs, start the graph, play, drain; returns the message
    counts recorded per output topic, and says in one line (stderr) which frame sets got no pose.

    lossless: the player and every stage use reliable QoS and the player is paced by the graph,
    so a busy machine or a slow stage slows the job down instead of dropping frame sets (what
    offline processing wants; live cameras use sensor QoS). training_frames: segmentation's
    training length (default: as the parameters file sets it). stall_s: the least time without a
    pose after which the graph is taken to have stalled. keep_partial: leave what was recorded
    when the run fails (else nothing is left at `out`).
    """
    info, rig, source = check_inputs(bag, rig_path, out, params)
    log_dir = log_dir or out.parent / f"{out.name}_logs"
    try:
        return _run(bag, rig_path, out, params, rate, log_dir, domain_id, quiet, lossless,
                    plan_run(rig, info, source, params, log_dir, training_frames), stall_s, info, rig, source)
    except BaseException as exc:
        if keep_partial or not out.exists():
            raise
        shutil.rmtree(out, ignore_errors=True)
        if isinstance(exc, ProcessError):
            raise ProcessError(f"{exc}; nothing recorded is left in {out} (--keep-partial keeps it)") from exc
        raise


def _run(bag: Path, rig_path: Path, out: Path, params: Path | None, rate: float, log_dir: Path,
         domain_id: int | None, quiet: bool, lossless: bool, plan: RunPlan, stall_s: float, info: BagInfo,
         rig: Rig, source: str) -> dict[str, int]:
    segmentation = source != "silhouettes"
    out.parent.mkdir(parents=True, exist_ok=True)
    graph = Graph(rig_path, params, log_dir, domain_id=domain_id, segmentation=segmentation, lossless=lossless,
                  extra=[recorder_spec(out, plan.topics)],
                  image_transport="compressed" if source == "compressed" else "raw")
    watcher = GraphWatcher(domain_id)
    plan.report.unlink(missing_ok=True)
    expected = max(plan.sets - plan.training, 0)
    try:
        start_graph(graph, watcher, rig, plan.topics, segmentation, log_dir)
        poses, stamps, recorded = watch_outputs(watcher, out)
        t0 = time.monotonic()

        def progress_of() -> tuple[float, str]:
            return len(poses) / max(expected, 1), f"{len(poses)} of {counted(expected, 'pose')}, {time.monotonic() - t0:.0f} s"

        player = player_spec(bag, plan.inputs, rate, lossless, plan.report,
                             pace_free=plan.training if lossless else None, stall_s=stall_s)
        play(graph, watcher, player, progress_of, quiet, log_dir, bag, plan.report, plan.sets)
        sets = (play_report(plan.report) or {}).get("frame_sets") or []
        last = sets[-1][0] if sets else None
        why = drain(watcher, poses, expected, stall_s=stall_s, started=t0, cpu=graph.cpu_seconds,
                    done=None if last is None else (lambda: bool(stamps) and max(stamps) >= last))
        # the recorder writes every output and lags the watcher on a busy machine (seen: 18 of 40
        # poses written when the graph was stopped after a fixed wait): wait, with every node still
        # running (a stopped publisher takes its unacknowledged messages with it), until its status
        # says it wrote every pose the watcher saw and its counts have stopped changing
        wait_for_recorder(watcher, recorded, len(poses))
    finally:
        saved = ignore_signals()  # a second Ctrl-C must not leave the nodes running
        try:
            codes = graph.stop()
            watcher.close()
        finally:
            restore_signals(saved)
    counts = finish_recording(out, poses, codes, log_dir)
    if sets:
        check_foreign(sets, out)
        summary, warning = describe_outcome(frame_set_outcome(sets, list(stamps), plan.training),
                                            why or "the graph gave none", log_dir)
    else:
        summary, warning = f"{counted(len(poses), 'pose')} for {counted(plan.sets, 'frame set')}", None
    if not quiet:
        print(f"voxpose process: {summary}", file=sys.stderr)
    if warning:
        print(f"voxpose process: warning: {warning}", file=sys.stderr)
    return counts


def requested_domain(args) -> int | None:
    """--domain-id, else an explicit ROS_DOMAIN_ID, else None (claim a free domain for the run)."""
    if getattr(args, "domain_id", None) is not None:
        return int(args.domain_id)
    return int(os.environ["ROS_DOMAIN_ID"]) if os.environ.get("ROS_DOMAIN_ID") else None


def volume_of(rig_path: Path, params: Path | None) -> tuple:
    """(min, max, where it comes from) of the volume carving will carve, as the carving node decides it."""
    rig = load_rig(rig_path)
    room_min, room_max = params_file.room_bounds(params)  # a missing or bad file is reported by the run itself
    try:
        return capture_volume(rig, [make_camera(c) for c in rig.cameras], room_min, room_max)
    except ValueError as exc:
        raise ProcessError(str(exc)) from exc


def describe_volume(volume: tuple) -> str:
    import numpy as np

    lo, hi, source = volume
    return f"volume of interest {np.round(lo, 2).tolist()} to {np.round(hi, 2).tolist()} m ({source})"


def main_process(args) -> int:
    raise_on_signals()  # SIGTERM and SIGHUP too take the graph down (run_process's finally)
    keep = bool(getattr(args, "keep_partial", False))
    try:
        with claim_domain(requested_domain(args)) as lease:
            print(f"voxpose process: graph on ROS domain {lease.domain_id}", file=sys.stderr)
            volume = volume_of(Path(args.rig), Path(args.params) if args.params else None) \
                if Path(args.rig).is_file() else None
            if volume is not None:
                print(f"voxpose process: {describe_volume(volume)}", file=sys.stderr)
            counts = run_process(Path(args.bag), Path(args.rig), Path(args.out),
                                 Path(args.params) if args.params else None, rate=args.rate,
                                 domain_id=lease.domain_id, keep_partial=keep,
                                 stall_s=getattr(args, "stall_timeout", STALL_S))
            warning = check_volume_faces(Path(args.out), volume) if volume is not None else None
            if warning:
                print(f"voxpose process: warning: {warning}", file=sys.stderr)
    except (ProcessError, RigError, RuntimeError) as exc:
        print(f"voxpose process: error: {exc}", file=sys.stderr)
        return 2
    except (Stop, KeyboardInterrupt) as exc:
        left = "" if keep or not Path(args.out).exists() else ""
        print(f"voxpose process: stopped by {exc or 'SIGINT'}; the graph is down{left}", file=sys.stderr)
        return 130
    print(f"recorded into {args.out}:")
    for topic, n in sorted(counts.items()):
        print(f"  {topic:40s} {n:6d}")
    if getattr(args, "report", None):
        from voxpose_eval.report_page import sources_of, write_report

        out = Path(args.out)
        report = out.with_name(out.name + "_report.html") if args.report is True else Path(args.report)
        write_report(report, sources_of(out, Path(args.bag), Path(args.rig)))
        print(f"report: {report}")
    return 0
