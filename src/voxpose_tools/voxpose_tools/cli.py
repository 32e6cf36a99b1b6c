"""python -m voxpose_tools.cli COMMAND: the Python side of ./ros2_ws/voxpose."""

from __future__ import annotations

import argparse
import sys

from voxpose_common.text import counted

Subparsers = argparse._SubParsersAction  # what add_subparsers returns


def build_parser() -> argparse.ArgumentParser:
    """The `voxpose` command's parser (`bench` has its own: voxpose_bench.cli)."""
    ap = argparse.ArgumentParser(prog="voxpose")
    sub = ap.add_subparsers(dest="command", required=True)
    for add in (add_process, add_live, add_bag, add_rig, add_demo, add_eval, add_report, add_sim):
        add(sub)
    return ap


def add_process(sub: Subparsers) -> None:
    p = sub.add_parser("process", help="replay a bag through the DDS node graph, record every output")
    p.add_argument("--bag", required=True, help="input rosbag2 folder")
    p.add_argument("--rig", required=True, help="rig calibration file (README: Rig file)")
    p.add_argument("--out", required=True, help="output rosbag2 folder (must not exist)")
    p.add_argument("--params", help="parameters YAML for the nodes")
    p.add_argument("--rate", type=float, default=1.0, help="playback rate factor (default 1.0: real time; the graph "
                                                            "holds playback back when it is slower)")
    p.add_argument("--stall-timeout", type=float, default=10.0,
                   help="seconds without a pose, the stages not computing, after which the graph is taken to have "
                        "stalled and the run ends, naming the frame sets without a pose (default 10; 3 times the "
                        "longest gap between two poses when that is longer)")
    p.add_argument("--keep-partial", action="store_true",
                   help="keep what was recorded when the run fails (default: nothing is left at --out)")
    p.add_argument("--domain-id", type=int, help="join this ROS domain (default: ROS_DOMAIN_ID if set, else a free "
                                                 "domain claimed for the run, so that runs never mix)")
    p.add_argument("--report", nargs="?", const=True, default=None, metavar="FILE.html",
                   help="also write the run's report, a self-contained HTML page (default file: <out>_report.html "
                        "beside --out; see `voxpose report`)")


def add_live(sub: Subparsers) -> None:
    lv = sub.add_parser("live", help="capture nodes (devices, streams or video files) + the whole graph, until Ctrl-C",
                        description="One capture node per camera of the rig, in the rig's order, in front of the "
                                    "whole graph; poses on /voxpose/body_pose (README: Live cameras).")
    lv.add_argument("--rig", required=True, help="rig calibration file (README: Rig file)")
    lv.add_argument("--sources", nargs="+", required=True,
                    help="one per camera: a V4L2 device (0, /dev/video2), a stream URL (rtsp://..., http://...) "
                         "or a video file")
    lv.add_argument("--params", help="parameters YAML for the nodes")
    lv.add_argument("--record", help="also record every output into this rosbag2 folder (must not exist)")
    lv.add_argument("--rate", type=float, default=1.0, help="video files: playback rate factor")
    lv.add_argument("--loop", action="store_true", help="video files: play again at the end")
    lv.add_argument("--lossless", action="store_true",
                    help="reliable QoS everywhere and no skipped frame: every frame of the files is processed "
                         "(as `process` does); live cameras should not use it")
    lv.add_argument("--duration", type=float, default=0.0, help="stop after this many seconds (0: Ctrl-C or the "
                                                                   "files' end)")
    lv.add_argument("--width", type=int, default=0, help="devices: width to ask for (0: the device's)")
    lv.add_argument("--height", type=int, default=0, help="devices: height to ask for")
    lv.add_argument("--fps", type=float, default=0.0, help="devices: frame rate to ask for")
    lv.add_argument("--pixel-format", default="", help="devices: FOURCC to ask for, e.g. MJPG or YUYV")
    lv.add_argument("--compressed", action="store_true", help="capture nodes also publish image_raw/compressed (JPEG)")
    lv.add_argument("--domain-id", type=int, help="join this ROS domain (default: ROS_DOMAIN_ID if set, else a free "
                                                  "domain claimed for the run, printed)")


def add_bag(sub: Subparsers) -> None:
    bg = sub.add_parser("bag", help="make bags: from-videos (synchronised video files -> a rosbag2 for process); "
                                    "compress (camera images -> image_raw/compressed, JPEG or PNG)")
    bgs = bg.add_subparsers(dest="what", required=True)
    fv = bgs.add_parser("from-videos", help="one video file per camera -> a rosbag2 with image_raw and camera_info")
    fv.add_argument("videos", nargs="+", help="one video file per camera, in the rig's order")
    fv.add_argument("--rig", required=True, help="rig calibration file (README: Rig file)")
    fv.add_argument("--out", required=True, help="rosbag2 folder to write (mcap; must not exist)")
    fv.add_argument("--rate", type=float, default=0.0, help="frames per second of the stamps (0: the videos' own)")
    fv.add_argument("--start", type=float, default=0.0, help="seconds into the videos to start at")
    fv.add_argument("--frames", type=int, default=0, help="frame sets to write (0: to the shortest video's end)")
    fv.add_argument("--offsets", default="", help="comma-separated stamp offset per camera, s (rigs started by hand)")
    cp = bgs.add_parser("compress", help="a bag's camera images as image_raw/compressed (as image_transport records)")
    cp.add_argument("--bag", required=True, help="the bag to read")
    cp.add_argument("--out", required=True, help="rosbag2 folder to write (mcap; must not exist)")
    cp.add_argument("--codec", choices=["jpeg", "png"], default="jpeg", help="codec")
    cp.add_argument("--quality", type=int, default=90, help="JPEG quality, 1-100")


def add_rig(sub: Subparsers) -> None:
    rg = sub.add_parser("rig", help="rig files: import (OpenCV, ROS camera_info, Pose2Sim/anipose TOML, Kalibr "
                                    "camchain -> the rig file)")
    rg.add_argument("what", choices=["import"])
    rg.add_argument("files", nargs="+", help="calibration files (opencv and camera_info: one per camera)")
    rg.add_argument("--format", required=True, choices=["opencv", "camera_info", "toml", "kalibr"])
    rg.add_argument("--extrinsics", help="camera_info: YAML mapping each camera name to R and T (or rvec and tvec)")
    rg.add_argument("--up", default="z", help="the calibration's world axis that points up (x, y, z, -x, -y, -z); "
                                               "it becomes +z (REP 103)")
    rg.add_argument("--frame-id", default="world", help="the rig's frame_id")
    rg.add_argument("--out", required=True, help="rig file to write")


def add_demo(sub: Subparsers) -> None:
    d = sub.add_parser("demo", help="the main job on the bundled default recording, with a report")
    d.add_argument("--bag", help="recording to use (default: bags/slow)")
    d.add_argument("--out", help="report folder (default: out/demo-<time>)")
    d.add_argument("--rate", type=float, default=1.0, help="playback rate factor")
    d.add_argument("--domain-id", type=int, help="join this ROS domain (default: as for process)")


def add_eval(sub: Subparsers) -> None:
    e = sub.add_parser("eval", help="accuracy of a prediction bag against a studio recording's ground truth, or a "
                                    "real recording's reference joints (a TRC file)")
    e.add_argument("--pred", required=True, help="output bag of voxpose process")
    e.add_argument("--truth", help="the studio recording it was computed from (its ground truth)")
    e.add_argument("--reference", help="a TRC file (Pose2Sim, OpenSim) of the recording's joints: the 12 limb "
                                       "joints are scored, per joint; TRC row i is the input's frame i")
    e.add_argument("--reference-axes", default="xyz",
                   help="the TRC axes that are the world's x, y and z, e.g. zxy: world = (trc_z, trc_x, trc_y); "
                        "a minus flips one (x-zy)")
    e.add_argument("--reference-offset", type=int, default=0,
                   help="the TRC row of the input's first frame (a bag cut with `bag from-videos --start`)")
    e.add_argument("--bag", help="with --reference: the input bag the poses were computed from (its first image "
                                 "is frame 0; default: the earliest stamp in --pred)")
    e.add_argument("--json", help="where to write the metrics (default: beside --pred)")


def add_report(sub: Subparsers) -> None:
    r = sub.add_parser("report", help="a run's report: one self-contained HTML page (numbers and targets, a 3D "
                                      "player of the voxels and the skeleton, the camera images, the error per joint)")
    r.add_argument("out", help="the HTML file to write")
    r.add_argument("--pred", required=True, help="output bag of voxpose process (or demo's outputs/)")
    r.add_argument("--bag", help="the input bag it was computed from: camera images, and its ground truth if it "
                                 "is a studio recording")
    r.add_argument("--rig", help="rig file (default: the input bag's rig.yaml)")
    r.add_argument("--reference", help="a TRC file of the recording's joints, as for `voxpose eval --reference`")
    r.add_argument("--reference-axes", default="xyz", help="the TRC axes that are the world's x, y and z")
    r.add_argument("--reference-offset", type=int, default=0, help="the TRC row of the input's first frame")


def add_sim(sub: Subparsers) -> None:
    s = sub.add_parser("sim", help="render a synthetic recording with ground truth")
    s.add_argument("--committed", action="store_true", help="(re)generate every committed recording in --out")
    s.add_argument("--name", default="recording", help="recording (bag folder) name")
    s.add_argument("--motion", default="slow",
                   help="slow, walk, arms, turn, squat, hard, or bvh:<clip>@<start s> (e.g. bvh:131_02.bvh@4.0)")
    s.add_argument("--frames", type=int, default=60, help="frames with the person")
    s.add_argument("--empty-frames", type=int, default=20, help="frames of the empty room first")
    s.add_argument("--rate", type=float, default=15.0, help="frame rate, Hz")
    s.add_argument("--cameras", type=int, default=4)
    s.add_argument("--width", type=int, default=320)
    s.add_argument("--height", type=int, default=240)
    s.add_argument("--subject-height", type=float, default=1.75, help="body height, m")
    s.add_argument("--seed", type=int, default=0, help="noise / drops / jitter seed")
    s.add_argument("--subject-seed", type=int, default=0, help="body girth and clothing colours")
    s.add_argument("--noise", type=float, default=2.0, help="sensor noise sigma (grey levels)")
    s.add_argument("--noise-pool", type=int, default=8, help="noise fields per camera to draw from (0: fresh per frame)")
    s.add_argument("--drop", type=float, default=0.0, help="probability that a camera drops a frame")
    s.add_argument("--jitter-ms", type=float, default=0.0, help="per-camera stamp jitter, +- ms")
    s.add_argument("--out", default="bags", help="folder to write into")


def main_sim(args) -> int:
    from pathlib import Path

    from voxpose_sim.record import RecordingSpec, record
    from voxpose_sim.recordings import COMMITTED

    out = Path(args.out)
    specs = list(COMMITTED.values()) if args.committed else [RecordingSpec(
        args.name, args.motion, args.frames, args.empty_frames, args.rate, args.cameras, args.width, args.height,
        args.subject_height, args.seed, noise_sigma=args.noise, noise_pool=args.noise_pool,
        drop_probability=args.drop, jitter_ms=args.jitter_ms, subject_seed=args.subject_seed)]
    for spec in specs:
        if (out / spec.name).exists():
            import shutil

            shutil.rmtree(out / spec.name)
        print(f"wrote {record(spec, out)}")
    return 0


PATH_OPTIONS = ("bag", "rig", "out", "params", "pred", "truth", "json", "figures", "record", "extrinsics", "reference",
                "report")


def subcommand(parser: argparse.ArgumentParser, name: str) -> argparse.ArgumentParser:
    """The parser of one sub-command of `parser`."""
    return parser._subparsers._group_actions[0].choices[name]  # type: ignore[union-attr,index]  # noqa: SLF001 - argparse has no public way


def callers_paths(args, parser: argparse.ArgumentParser) -> None:
    """Relative paths the caller gave are relative to the caller's directory (the `voxpose`
    wrapper runs from the repository root and says where it was called from); defaults (those of
    `parser`, the sub-command's parser) stay relative to the repository."""
    import os
    from pathlib import Path

    cwd = os.environ.get("VOXPOSE_CALLER_CWD")
    if not cwd:
        return
    for name in PATH_OPTIONS:
        value = getattr(args, name, None)
        if isinstance(value, str) and value and value != parser.get_default(name) and not Path(value).is_absolute():
            setattr(args, name, str(Path(cwd) / value))


def callers_files(values: list[str]) -> list[str]:
    """Relative file paths among sources (not devices or URLs) made the caller's."""
    import os
    from pathlib import Path

    cwd = os.environ.get("VOXPOSE_CALLER_CWD")
    out = []
    for v in values:
        is_file = not (v.isdigit() or v.startswith("/dev/") or "://" in v)
        out.append(str(Path(cwd) / v) if cwd and is_file and not Path(v).is_absolute() else v)
    return out


def main_bag(args) -> int:
    from pathlib import Path

    from voxpose_capture.source import SourceError
    from voxpose_capture.videos import bag_from_videos
    from voxpose_common.rig import RigError, load_rig

    if Path(args.out).exists():
        print(f"voxpose bag: error: output {args.out} already exists", file=sys.stderr)
        return 2
    if args.what == "compress":
        from voxpose_common.bag_io import compress_images

        if not Path(args.bag).exists():
            print(f"voxpose bag: error: bag {args.bag} does not exist", file=sys.stderr)
            return 2
        n = compress_images(args.bag, args.out, args.codec, args.quality)
        if (Path(args.bag) / "rig.yaml").exists():
            import shutil

            shutil.copy(Path(args.bag) / "rig.yaml", Path(args.out) / "rig.yaml")
        print(f"compressed {counted(n, 'image')} ({args.codec}) into {args.out}")
        return 0
    try:
        rig = load_rig(args.rig)
        offsets = [float(v) for v in args.offsets.split(",")] if args.offsets else None
        if offsets is not None and len(offsets) != len(rig.cameras):
            raise SourceError(f"--offsets has {len(offsets)} values for {len(rig.cameras)} cameras")
        n = bag_from_videos(rig, [Path(v) for v in args.videos], Path(args.out), rate=args.rate, offsets_s=offsets,
                            start_s=args.start, frames=args.frames, progress=True,
                            warn=lambda text: print(f"voxpose bag: warning: {text}", file=sys.stderr))
    except (SourceError, RigError, ValueError) as exc:
        print(f"voxpose bag: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {counted(n, 'frame set')} of {len(rig.cameras)} cameras into {args.out}")
    return 0


def main_rig(args) -> int:
    from pathlib import Path

    from voxpose_common.calibration_import import import_rig
    from voxpose_common.rig import RigError, save_rig

    try:
        rig = import_rig(args.format, [Path(f) for f in args.files], Path(args.extrinsics) if args.extrinsics else None,
                         up=args.up, frame_id=args.frame_id)
    except RigError as exc:
        print(f"voxpose rig: error: {exc}", file=sys.stderr)
        return 2
    save_rig(rig, args.out)
    print(f"wrote {args.out}: {len(rig.cameras)} cameras ({', '.join(rig.names)})")
    for c in rig.cameras:
        x, y, z = c.centre
        print(f"  {c.name}: {c.width}x{c.height}, centre ({x:.3f}, {y:.3f}, {z:.3f}) m")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    callers_paths(args, subcommand(parser, args.command))
    if args.command == "process":
        from voxpose_tools.process import main_process

        return main_process(args)
    if args.command == "eval":
        from voxpose_eval.evaluate import main_eval

        return main_eval(args)
    if args.command == "sim":
        return main_sim(args)
    if args.command == "live":
        from voxpose_tools.live import main_live

        args.sources = callers_files(args.sources)
        return main_live(args)
    if args.command == "bag":
        if args.what == "from-videos":
            args.videos = callers_files(args.videos)
        return main_bag(args)
    if args.command == "rig":
        args.files = callers_files(args.files)
        return main_rig(args)
    if args.command == "report":
        from voxpose_eval.report_page import main_report

        return main_report(args)
    if args.command == "demo":
        from voxpose_tools.demo import main_demo

        return main_demo(args)
    return 2


if __name__ == "__main__":
    raise SystemExit(main())
