"""`voxpose process`: replay a bag through the DDS node graph and record every output topic."""

from __future__ import annotations

import os
import sys
import time
from collections import Counter
from dataclasses import dataclass
from functools import partial
from pathlib import Path

from voxpose_carving.volume import touches_faces
from voxpose_common.bag_io import open_reader
from voxpose_common.camera_models import make_camera
from voxpose_common.dds import claim_domain
from voxpose_common.rig import Rig, RigError, load_rig
from voxpose_common.stamps import stamp_to_ns
from voxpose_common.volume import capture_volume
from voxpose_common.voxel_conversions import msg_to_grid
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

OUTPUT_TOPICS = ["/voxpose/voxels", "/voxpose/voxels/points", "/voxpose/body_pose", "/voxpose/body_markers",
                 "/voxpose/labelled_voxels"]


# the recorder is done when its counts have not changed for RECORDER_SETTLE_S after it wrote every
# pose seen; it has fallen behind for good after RECORDER_STALL_S without any progress
RECORDER_SETTLE_S = 1.0
RECORDER_STALL_S = 30.0
# the graph's nodes must be up and connected within GRAPH_UP_S; after playback, the last poses must
# come within DRAIN_IDLE_S of each other, all of them within DRAIN_MAX_S
GRAPH_UP_S = 60.0
DRAIN_IDLE_S = 10.0
DRAIN_MAX_S = 120.0


class ProcessError(RuntimeError):
    """A reason, in one line, why the job cannot run."""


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


def player_spec(bag: Path, topics: list[str], rate: float, lossless: bool) -> NodeSpec:
    """The bag player for the graph's input topics; it exits when the bag is played."""
    return NodeSpec("/bag_player", [executable("voxpose_tools", "bag_player"), "--ros-args",
                                    "-p", f"bag:={bag.resolve()}", "-p", f"rate:={float(rate)}",
                                    "-p", "exit_when_done:=true", "-p", "wait_for_subscribers:=10.0",
                                    # the stages' own links (carving -> tracker, ...) match in
                                    # their own time, and volatile data sent before is lost: seen
                                    # once on a loaded machine
                                    "-p", f"settle:={2.0 if lossless else 0.0}",
                                    "-p", f"reliable:={str(lossless).lower()}",
                                    "-p", "topics:=[" + ",".join(f"'{t}'" for t in topics) + "]"])


def play(graph: Graph, watcher: GraphWatcher, player: NodeSpec, expected_s: float, quiet: bool,
         log_dir: Path) -> None:
    """Start the player and spin until it exits, with a progress bar; a stage that dies ends the
    run (ProcessError)."""
    graph.start([player])
    progress = Progress()
    t0 = time.monotonic()
    while graph.procs[player.name].poll() is None:
        dead = {n: c for n, c in graph.dead().items() if n != player.name}
        if dead:
            raise ProcessError(f"node died during the run: {dead} (logs: {log_dir})")
        if not quiet and expected_s > 0:
            el = time.monotonic() - t0
            progress(min(el / expected_s, 0.99), f"{el:5.1f} s of about {expected_s:.1f} s")
        watcher.spin_for(0.2)
    if not quiet:
        progress(1.0, "playback done")
        if progress.tty:
            sys.stderr.write("\n")


def run_process(bag: Path, rig_path: Path, out: Path, params: Path | None = None, rate: float = 1.0,
                log_dir: Path | None = None, domain_id: int | None = None, quiet: bool = False,
                lossless: bool = True, training_frames: int = 20) -> dict[str, int]:
    """Run the graph on the bag: check inputs, start the graph, play, drain; returns the message
    counts recorded per output topic.

    lossless: the player and every stage use reliable QoS, so a busy machine slows the job down
    instead of dropping frame sets (what offline processing wants; live cameras use sensor QoS).
    training_frames: segmentation's training length (as in the parameters), to know how many
    frame sets to wait for before stopping the graph.
    """
    info, rig, source = check_inputs(bag, rig_path, out, params)
    segmentation = source != "silhouettes"
    out.parent.mkdir(parents=True, exist_ok=True)
    log_dir = log_dir or out.parent / f"{out.name}_logs"
    topics = OUTPUT_TOPICS + ([c.silhouette_topic for c in rig.cameras] if segmentation else [])
    graph = Graph(rig_path, params, log_dir, domain_id=domain_id, segmentation=segmentation, lossless=lossless,
                  extra=[recorder_spec(out, topics)], image_transport="compressed" if source == "compressed" else "raw")
    watcher = GraphWatcher(domain_id)
    inputs = [{"raw": c.image_topic, "compressed": f"{c.image_topic}/compressed",
               "silhouettes": c.silhouette_topic}[source] for c in rig.cameras]
    try:
        start_graph(graph, watcher, rig, topics, segmentation, log_dir)
        poses, recorded = watch_outputs(watcher, out)
        play(graph, watcher, player_spec(bag, inputs, rate, lossless), info.duration_s / rate if rate > 0 else 0.0,
             quiet, log_dir)
        # drain: every frame set the graph can produce (the frames after segmentation's training)
        inputs_n = min(info.counts.get(t, 0) for t in inputs)
        expected = max(inputs_n - (training_frames if segmentation else 0), 0)
        drain(watcher, poses, expected)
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
    return finish_recording(out, poses, expected, codes, log_dir, training_frames if segmentation else 0)


def recorder_spec(out: Path, topics: list[str]) -> NodeSpec:
    topic_list = "[" + ",".join(f"'{t}'" for t in topics) + "]"
    return NodeSpec("/bag_recorder", [executable("voxpose_tools", "bag_recorder"), "--ros-args",
                                      "-p", f"output:={out.resolve()}", "-p", f"topics:={topic_list}"])


def watch_outputs(watcher: GraphWatcher, out: Path | None) -> tuple[list[float], list]:
    """Start counting poses (their arrival times) and following the recorder's status of `out`."""
    from diagnostic_msgs.msg import DiagnosticArray

    from voxpose_msgs.msg import BodyPose
    from voxpose_tools.bag_recorder import recorded_counts

    poses = watcher.count_messages("/voxpose/body_pose", BodyPose)
    recorded = ([None] if out is None else
                watcher.latest("/diagnostics", DiagnosticArray, partial(recorded_counts, output=str(out.resolve()))))
    return poses, recorded


def finish_recording(out: Path, poses: list[float], expected: int, codes: dict[str, int], log_dir: Path,
                     training: int) -> dict[str, int]:
    """The recording's counts per topic, once the graph is down; ProcessError when it holds fewer
    poses than were published (a warning when fewer poses than frame sets)."""
    if not (out / "metadata.yaml").exists():
        raise ProcessError(f"the recorder wrote no bag (exit codes {codes}, logs: {log_dir})")
    counts = bag_info(out).counts
    if len(poses) < expected:
        print(f"voxpose: warning: the graph published {len(poses)} poses for {expected} frame sets "
              f"(after {training} training frames); see the carving and tracker logs in {log_dir}", file=sys.stderr)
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
        raise ProcessError(f"graph did not come up: missing {missing}, exited {graph.dead()} (logs: {log_dir})")
    rec = 1 if recording else 0
    need = {t: rec for t in topics if t != "/voxpose/voxels/points"}
    need["/voxpose/voxels"] = 1 + rec  # tracker (+ recorder)
    for c in rig.cameras:
        need[c.silhouette_topic] = 1 + (rec if segmentation else 0)  # carving (+ recorder)
    need = {t: n for t, n in need.items() if n > 0}
    missing = watcher.wait_for_subscribers(need, GRAPH_UP_S, graph)
    if missing:
        raise ProcessError(f"graph not connected: no (or too few) subscribers on {missing} (logs: {log_dir})")


def drain(watcher: GraphWatcher, poses: list[float], expected: int) -> None:
    """Spin until `expected` poses have arrived, DRAIN_IDLE_S passed without one, or DRAIN_MAX_S."""
    t_end = time.monotonic()
    while len(poses) < expected and time.monotonic() - t_end < DRAIN_MAX_S and \
            time.monotonic() - max(t_end, poses[-1] if poses else t_end) < DRAIN_IDLE_S:
        watcher.spin_for(0.1)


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


def requested_domain(args) -> int | None:
    """--domain-id, else an explicit ROS_DOMAIN_ID, else None (claim a free domain for the run)."""
    if getattr(args, "domain_id", None) is not None:
        return int(args.domain_id)
    return int(os.environ["ROS_DOMAIN_ID"]) if os.environ.get("ROS_DOMAIN_ID") else None


def check_recording(bag: Path, out: Path) -> None:
    """The recording holds only what was played: one pose per input frame set at most, each with
    a stamp of the input (another graph on the same domain would add its own)."""
    def stamps(path: Path, keep) -> dict[str, list[int]]:
        out_: dict[str, list[int]] = {}
        with open_reader(path) as r:
            conns = [c for c in r.connections if keep(c.topic)]
            for c, _, raw in r.messages(connections=conns):
                out_.setdefault(c.topic, []).append(stamp_to_ns(r.deserialize(raw, c.msgtype).header.stamp))
        return out_

    try:
        played = stamps(bag, lambda t: t.endswith(("/image_raw", "/silhouette")))
        recorded = stamps(out, lambda t: t == "/voxpose/body_pose" or t.endswith("/silhouette"))
    except Exception as exc:  # noqa: BLE001 - an unreadable recording is the error to report
        raise ProcessError(f"cannot read back the recording {out}: {exc}") from exc
    known = set().union(*played.values()) if played else set()
    sets = max((len(v) for v in played.values()), default=0)
    for topic, got in sorted(recorded.items()):
        foreign = [t for t in got if t not in known]
        if foreign or len(got) > sets:
            raise ProcessError(f"the recording holds {len(got)} messages on {topic} for {sets} frame sets played, "
                               f"{len(foreign)} with stamps the input does not have: another graph shares this ROS "
                               f"domain (run without ROS_DOMAIN_ID or --domain-id to get a graph of its own)")


def volume_of(rig_path: Path, params: Path | None) -> tuple:
    """(min, max, where it comes from) of the volume carving will carve, as the carving node decides it."""
    rig = load_rig(rig_path)
    room_min = room_max = [0.0, 0.0, 0.0]
    if params is not None and params.is_file():  # a missing or bad file is reported by the run itself
        import yaml

        try:
            sections = (yaml.safe_load(params.read_text()) or {}).values()
        except (yaml.YAMLError, AttributeError):
            sections = []
        for section in sections:
            p = (section or {}).get("ros__parameters", {}) if isinstance(section, dict) else {}
            room_min, room_max = p.get("room_min", room_min), p.get("room_max", room_max)
    try:
        return capture_volume(rig, [make_camera(c) for c in rig.cameras], room_min, room_max)
    except ValueError as exc:
        raise ProcessError(str(exc)) from exc


def describe_volume(volume: tuple) -> str:
    import numpy as np

    lo, hi, source = volume
    return f"volume of interest {np.round(lo, 2).tolist()} to {np.round(hi, 2).tolist()} m ({source})"


def check_volume_faces(out: Path, volume: tuple) -> str | None:
    """A warning when the recorded voxels touch the volume's sides or top (a limb cut off), with
    the frame count; None when they never do."""
    touched, frames, faces = 0, 0, set()
    with open_reader(out) as r:
        conns = [c for c in r.connections if c.topic == "/voxpose/voxels"]
        for c, _, raw in r.messages(connections=conns):
            grid = msg_to_grid(r.deserialize(raw, c.msgtype))
            frames += 1
            hit = touches_faces(grid.centres(), volume[0], volume[1], grid.voxel_size)
            if hit:
                touched += 1
                faces.update(hit)
    if not touched:
        return None
    return (f"the person's voxels touch the volume's faces ({', '.join(sorted(faces))}) in {touched} of {frames} "
            f"frames: a limb may be cut off; give the rig a larger `volume`")


def main_process(args) -> int:
    raise_on_signals()  # SIGTERM and SIGHUP too take the graph down (run_process's finally)
    try:
        with claim_domain(requested_domain(args)) as lease:
            print(f"voxpose process: graph on ROS domain {lease.domain_id}", file=sys.stderr)
            volume = volume_of(Path(args.rig), Path(args.params) if args.params else None) \
                if Path(args.rig).is_file() else None
            if volume is not None:
                print(f"voxpose process: {describe_volume(volume)}", file=sys.stderr)
            counts = run_process(Path(args.bag), Path(args.rig), Path(args.out),
                                 Path(args.params) if args.params else None, rate=args.rate,
                                 domain_id=lease.domain_id)
            check_recording(Path(args.bag), Path(args.out))
            warning = check_volume_faces(Path(args.out), volume) if volume is not None else None
            if warning:
                print(f"voxpose process: warning: {warning}", file=sys.stderr)
    except (ProcessError, RigError, RuntimeError) as exc:
        print(f"voxpose process: error: {exc}", file=sys.stderr)
        return 2
    except (Stop, KeyboardInterrupt) as exc:
        print(f"voxpose process: stopped by {exc or 'SIGINT'}; the graph is down", file=sys.stderr)
        return 130
    print(f"recorded into {args.out}:")
    for topic, n in sorted(counts.items()):
        print(f"  {topic:40s} {n:6d}")
    return 0
