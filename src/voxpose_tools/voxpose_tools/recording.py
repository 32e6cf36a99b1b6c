"""What a run recorded, checked against what was played: the frame sets that got a pose and,
in one line, those that did not and why; a recording that holds another graph's outputs; the
voxels touching the volume's faces. Reads bags (rosbags), no rclpy."""

from __future__ import annotations

import ast
import contextlib
import json
import re
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from voxpose_carving.volume import touches_faces
from voxpose_common.bag_io import open_reader
from voxpose_common.stamps import cdr_header_stamp_ns
from voxpose_common.text import counted
from voxpose_common.voxel_conversions import msg_to_grid

POSE_TOPIC = "/voxpose/body_pose"


class ProcessError(RuntimeError):
    """A reason, in one line, why the job cannot run, or why its recording is not what it ran."""


def header_stamps(path: Path, keep) -> dict[str, list[int]]:
    """topic -> the header stamps of its messages, for the topics keep(topic) accepts (read from
    the serialized messages: nothing is deserialized)."""
    out: dict[str, list[int]] = {}
    with open_reader(path) as r:
        conns = [c for c in r.connections if keep(c.topic)]
        for c, _, raw in r.messages(connections=conns):
            stamp = cdr_header_stamp_ns(raw)
            if stamp is not None:
                out.setdefault(c.topic, []).append(stamp)
    return out


def play_report(path: Path) -> dict | None:
    """The bag player's report (its `report` parameter), or None when it wrote none."""
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


@dataclass
class Outcome:
    """What became of each frame set played (0-based, in the bag's order)."""

    sets: int
    poses: int
    training: list[int] = field(default_factory=list)  # segmentation learned from these: no pose, by design
    dropped: list[int] = field(default_factory=list)  # no pose, later sets got one: dropped in the graph
    unfinished: list[int] = field(default_factory=list)  # no pose, none after them either: the run stopped waiting

    @property
    def missing(self) -> list[int]:
        return self.dropped + self.unfinished


def frame_set_outcome(sets: list[list[int]], pose_stamps: list[int], training: int) -> Outcome:
    """sets: [first, last] header stamp (ns) of each frame set played; a set got a pose when a pose
    is stamped within its span (the graph stamps a pose with its set's newest stamp). The first
    `training` sets are segmentation's training frames."""
    stamps = sorted(set(pose_stamps))
    newest = stamps[-1] if stamps else None
    out = Outcome(len(sets), 0)
    import bisect

    for i, (lo, hi) in enumerate(sets):
        k = bisect.bisect_left(stamps, lo)
        if k < len(stamps) and stamps[k] <= hi:
            out.poses += 1
        elif i < training:
            out.training.append(i)
        elif newest is None or lo > newest:
            out.unfinished.append(i)
        else:
            out.dropped.append(i)
    return out


def ranges(indices: list[int]) -> str:
    """'3, 7-9, 12' for [3, 7, 8, 9, 12]."""
    parts: list[str] = []
    start = prev = None
    for i in [*indices, None]:
        if i is not None and prev is not None and i == prev + 1:
            prev = i
            continue
        if start is not None:
            parts.append(str(start) if start == prev else f"{start}-{prev}")
        start = prev = i
    return ", ".join(parts)


_FINAL = re.compile(r"^\[(?P<node>[^\]]+)\] final: .*dropped input (?P<drops>\{[^}]*\})")
_LINE = re.compile(r"\[(?P<node>[\w.]+)\]: dropped input \((?P<reason>\w+), (?P<n>\d+) so far\)")


def drop_summary(log_dir: Path) -> str:
    """'carving stale_stamp 2, tracker bad_grid 1': the inputs the graph's nodes dropped, by node
    and reason, from their logs (the final counts a node prints, else its logged ones)."""
    found: dict[str, Counter[str]] = {}
    for log in sorted(log_dir.glob("*.log")) if log_dir.is_dir() else []:
        if log.name.startswith("bag_"):
            continue
        final: dict[str, Counter[str]] = {}
        logged: dict[str, Counter[str]] = {}
        for line in log.read_text(errors="replace").splitlines():
            m = _FINAL.search(line)
            if m:
                with contextlib.suppress(ValueError, SyntaxError):
                    final[m["node"]] = Counter({str(k): int(v) for k, v in ast.literal_eval(m["drops"]).items()})
                continue
            m = _LINE.search(line)
            if m:
                c = logged.setdefault(m["node"].replace(".", " "), Counter())
                c[m["reason"]] = max(c[m["reason"]], int(m["n"]))
        for node, counts in (final or logged).items():
            found[node] = found.get(node, Counter()) + counts
    return ", ".join(f"{node} {reason} {n}" for node, counts in sorted(found.items())
                     for reason, n in sorted(counts.items()) if n)


def describe_outcome(o: Outcome, unfinished_why: str, log_dir: Path) -> tuple[str, str | None]:
    """(the counts, in one line; the frame sets without a pose and why, in one line, or None)."""
    counts = f"{counted(o.poses, 'pose')} for {counted(o.sets, 'frame set')}"
    if o.training:
        counts += f" (frame sets {ranges(o.training)} trained the background model)"
    if not o.missing:
        return counts, None
    why = []
    if o.dropped:
        drops = drop_summary(log_dir)
        why.append(f"{ranges(o.dropped)} (dropped in the graph: {drops or 'no drop logged'})")
    if o.unfinished:
        why.append(f"{ranges(o.unfinished)} ({unfinished_why}; --stall-timeout)")
    return counts, (f"{len(o.missing)} of {o.sets} frame sets got no pose: {'; '.join(why)} (logs: {log_dir})")


def check_foreign(played: dict[str, list[int]] | list[list[int]], out: Path) -> None:
    """The recording holds only what was played: one pose per input frame set at most, each with
    a stamp of the input (another graph on the same domain would add its own). played: the input's
    header stamps by topic, or the player's frame sets ([first, last] stamps)."""
    if isinstance(played, dict):
        known = set().union(*played.values()) if played else set()
        sets = max((len(v) for v in played.values()), default=0)

        def ours(t: int) -> bool:
            return t in known
    else:
        spans = sorted(played)
        sets = len(spans)
        import bisect

        firsts = [s[0] for s in spans]

        def ours(t: int) -> bool:
            k = bisect.bisect_right(firsts, t) - 1
            return k >= 0 and spans[k][0] <= t <= spans[k][1]
    try:
        recorded = header_stamps(out, lambda t: t == POSE_TOPIC or t.endswith("/silhouette"))
    except Exception as exc:  # noqa: BLE001 - an unreadable recording is the error to report
        raise ProcessError(f"cannot read back the recording {out}: {exc}") from exc
    for topic, got in sorted(recorded.items()):
        foreign = [t for t in got if not ours(t)]
        if foreign or len(got) > sets:
            raise ProcessError(f"the recording holds {counted(len(got), 'message')} on {topic} for {counted(sets, 'frame set')} played, "
                                 f"{len(foreign)} with stamps the input does not have: another graph shares this ROS "
                                 f"domain (run without ROS_DOMAIN_ID or --domain-id to get a graph of its own)")


def check_recording(bag: Path, out: Path) -> None:
    """check_foreign against the input bag's own stamps (ProcessError naming the input when
    it cannot be read)."""
    try:
        played = header_stamps(bag, lambda t: t.endswith(("/image_raw", "/silhouette")))
    except Exception as exc:  # noqa: BLE001 - the input is what could not be read
        raise ProcessError(f"cannot read the input bag {bag}: {exc}") from exc
    check_foreign(played, out)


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
