"""python -m voxpose_bench.cli WHAT: `./ros2_ws/voxpose bench` (docs/benchmarks.md), the
benchmarks of the stages (carving, segmentation, tracker, generalization) and of the graph (graph,
soak, hosts): a header line and the results table to stdout and --out."""

from __future__ import annotations

import argparse
import sys
import time

from voxpose_tools.cli import callers_paths

SILHOUETTE_KINDS = {"truth": "true", "computed": "computed", "jpeg": "computed (JPEG q90 input)"}


def build_parser() -> argparse.ArgumentParser:
    """`voxpose bench`'s parser: which benchmark, and each one's options."""
    b = argparse.ArgumentParser(prog="voxpose bench")
    b.add_argument("what", choices=["carving", "segmentation", "tracker", "graph", "generalization", "soak", "hosts",
                                    "compare"],
                   help="which benchmark (compare: two `graph` JSON files, OLD NEW)")
    b.add_argument("old", nargs="?", help="compare: the earlier run's JSON (bench graph --json)")
    b.add_argument("new", nargs="?", help="compare: the later run's JSON")
    b.add_argument("--json", help="graph: also write the rows as JSON here (default: beside --out)")
    b.add_argument("--margin-ms", type=float, default=None,
                   help="compare: flag a figure slower by more than this many ms and --margin-pct (default: each "
                        "figure's own, docs/benchmarks.md)")
    b.add_argument("--margin-pct", type=float, default=None, help="compare: the relative part of the margin, %%")
    b.add_argument("--out", help="markdown file to write the table to")
    b.add_argument("--figures", help="tracker, generalization: folder for the PNGs (default: beside --out)")
    b.add_argument("--half", choices=["dev", "check", "both"], default="both",
                   help="generalization: the tuning half, the held-out half (never tuned on), or both")
    b.add_argument("--sequences", type=int, default=30, help="generalization: sequences per half")
    b.add_argument("--silhouettes", choices=["truth", "computed", "both", "jpeg"], default="both",
                   help="generalization: exact silhouettes (the tracker alone) or the graph's stages offline "
                        "(both: the two; jpeg: the stages on JPEG q90 frames, with the compressed-input settings)")
    b.add_argument("--methods", default="default,fit,ekf,paper,standing",
                   help="generalization: comma-separated methods: default (the whole-body fit to the hull, the "
                        "silhouettes and the person model's keypoints), fit (the hull and the silhouettes), "
                        "fit_hull (the hull alone), ekf (the paper's tracker with its corrections), paper, standing "
                        "(no tracker)")
    b.add_argument("--only", help="generalization: comma-separated sequence names")
    b.add_argument("--ablation", action="store_true",
                   help="generalization: the whole-body fit with each of its parts switched off (tuning half, "
                        "true silhouettes unless --half / --silhouettes say otherwise)")
    b.add_argument("--workers", type=int, default=2, help="generalization: processes")
    b.add_argument("--person", action="store_true",
                   help="graph: the rows of the defaults instead (segmentation method auto: the person model's "
                        "keypoints; the fit with them) on a 640x480 x 4 recording, at 7.5, 15 and 30 Hz "
                        "(without it: the paper's pipeline, paper.yaml's methods)")
    b.add_argument("--minutes", type=float, default=30.0, help="soak: how long the graph runs")
    b.add_argument("--rate", type=float, default=15.0, help="soak: frame sets per second (the recording is 15 Hz)")
    b.add_argument("--warmup", type=float, default=5.0, help="soak: minutes left out of the growth per hour")
    b.add_argument("--sample", type=float, default=30.0, help="soak: seconds between memory samples")
    b.add_argument("--bag", default="bags/slow", help="soak: the recording to loop")
    return b


def main_bench(args) -> int:
    """Run one benchmark; print the header line and its table, and write both to --out."""
    import os
    import platform
    from pathlib import Path

    if args.what == "carving":
        from voxpose_bench.carving import accuracy, format_accuracy, format_rows, run

        table = format_rows(run()) + "\n\nIoU of carving the ground-truth silhouettes (50 mm voxels):\n\n" + \
            format_accuracy(accuracy())
    elif args.what == "segmentation":
        from voxpose_bench.segmentation import run as run_segmentation

        table = run_segmentation()
    elif args.what == "graph":
        table = bench_graph(args)
    elif args.what == "compare":
        from voxpose_bench.compare import compare_files

        if not (args.old and args.new):
            print("voxpose bench compare: give two files, OLD.json NEW.json (from bench graph --json)", file=sys.stderr)
            return 2
        table, slower = compare_files(Path(args.old), Path(args.new), args.margin_ms, args.margin_pct)
        print(table)
        return 1 if slower else 0
    elif args.what == "tracker":
        from voxpose_bench.tracker import format_rows as format_tracker
        from voxpose_bench.tracker import run as run_tracker

        figures = args.figures or (str(Path(args.out).parent / "figures") if args.out else "out/bench-tracker")
        table = format_tracker(run_tracker("bags", figures)) + f"\n\nFigures: {figures}"
    elif args.what == "generalization":
        table = bench_generalization(args)
    elif args.what == "soak":
        table = bench_soak(args)
    elif args.what == "hosts":
        from voxpose_bench.hosts_bench import run as run_hosts

        table = run_hosts()
    header = (f"voxpose bench {args.what}: {platform.processor() or platform.machine()}, {os.cpu_count()} cores, "
              f"Python {platform.python_version()}, {time.strftime('%Y-%m-%d')}")
    print(header)
    print(table)
    if args.out:
        Path(args.out).write_text(header + "\n\n" + table + "\n")
    return 0


def bench_graph(args) -> str:
    """The graph's rows, their breakdown, and the rows as JSON (--json, else beside --out)."""
    import json
    from pathlib import Path

    from voxpose_bench.graph_bench import format_rows, run, run_person
    from voxpose_bench.graph_breakdown import format_breakdown

    rows = run_person() if args.person else run()
    path = Path(args.json) if args.json else (Path(args.out).with_suffix(".json") if args.out else None)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps({"rows": rows}, indent=1))
    return (format_rows(rows) + "\n\nWhere the time goes (rows numbered as above):\n\n" + format_breakdown(rows)
            + (f"\n\nRows as JSON: {path}" if path is not None else ""))


def bench_soak(args) -> str:
    """The soak: a line a minute, then the growth table; JSON and PNG beside --out (or in out/soak)."""
    import tempfile
    from pathlib import Path

    from voxpose_bench import soak
    from voxpose_common.dds import claim_domain

    out = Path(args.out).parent if args.out else Path("out/soak")
    out.mkdir(parents=True, exist_ok=True)
    with claim_domain(None) as lease, tempfile.TemporaryDirectory() as logs:
        print(f"soak: {args.minutes:g} min at {args.rate:g} Hz on {args.bag} (ROS domain {lease.domain_id}); "
              f"a line a minute", flush=True)
        result = soak.run_soak(Path(args.bag), args.minutes, args.rate, lease.domain_id, Path(logs),
                               warmup_s=60.0 * args.warmup, sample_s=args.sample,
                               report=lambda line: print(line, flush=True))
    soak.save(result, out / "soak.json")
    png = soak.figure(result, out / "soak.png")
    return soak.format_result(result) + f"\n\nFigure: {png}; samples: {out / 'soak.json'}"


def bench_generalization(args) -> str:
    """Both halves, both kinds of silhouettes (as asked): tables, JSON and the worst sequences' PNGs."""
    import json
    from pathlib import Path

    from voxpose_bench.generalization import format_rows, run, strip_for_json, worst_figure

    figures = Path(args.figures or (Path(args.out).parent / "figures" if args.out else "out/bench-generalization"))
    figures.mkdir(parents=True, exist_ok=True)
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    halves = ["dev", "check"] if args.half == "both" else [args.half]
    kinds = ["truth", "computed"] if args.silhouettes == "both" else [args.silhouettes]
    if args.ablation:
        from voxpose_bench.generalization import ABLATION

        methods = list(ABLATION)
        halves = ["dev"] if args.half == "both" else halves
        kinds = ["truth"] if args.silhouettes == "both" else kinds
    only = args.only.split(",") if args.only else None
    parts, dump = [], {}
    for kind in kinds:
        for half in halves:
            rows = run(half, args.sequences, kind, methods, workers=args.workers, only=only)
            title = (f"### {half} half ({'tuning' if half == 'dev' else 'held out, never tuned on'}), "
                     f"{SILHOUETTE_KINDS[kind]} silhouettes, 50 mm voxels")
            parts.append(format_rows(rows, methods, title))
            for m in methods:
                worst_figure(rows, m, figures / f"worst_{half}_{kind}_{m.replace('+', '_').replace('=', '')}.png")
            dump[f"{half}_{kind}"] = strip_for_json(rows, methods)
    (figures / "generalization.json").write_text(json.dumps(dump, indent=1, default=float))
    return "\n\n".join(parts) + f"\n\nFigures and JSON: {figures}"


def main(argv: list[str] | None = None) -> int:
    """`voxpose bench WHAT [options]`; relative paths given are the caller's (as for `voxpose`)."""
    parser = build_parser()
    args = parser.parse_args(sys.argv[1:] if argv is None else argv)
    callers_paths(args, parser)
    return main_bench(args)


if __name__ == "__main__":
    raise SystemExit(main())
