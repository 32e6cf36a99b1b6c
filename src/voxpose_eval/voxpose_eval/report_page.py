"""The report as one self-contained HTML page: the data (voxpose_eval.report) as JSON in a script
tag, the images as data URIs, the renderer and style (report_assets/) inline; nothing is fetched,
so it opens with no network. The page counts its own errors (uncaught, console.error, a resource
that fails to load: body `data-errors`) and
says when it has drawn (`data-ready`, and the 3D view's place, `data-scene`: left, top, width,
height in CSS pixels)."""

from __future__ import annotations

import html
import json
from pathlib import Path

from voxpose_eval.report import Sources, report_data

ASSETS = Path(__file__).resolve().parent / "report_assets"

ERROR_HOOK = """
document.body.dataset.errors = "0";
function voxposeError(text) {
  document.body.dataset.errors = String(Number(document.body.dataset.errors) + 1);
  document.body.dataset.lastError = String(text);
}
window.addEventListener("error", function (e) { voxposeError(e.message || "a resource failed to load"); }, true);
const voxposeConsoleError = console.error;
console.error = function () { voxposeError(Array.from(arguments).join(" ")); voxposeConsoleError.apply(console, arguments); };
"""

BODY = """<header>
<h1>{title}</h1>
<p class="overall">Verdict: <span id="overall"></span></p>
<p class="sub">run: {pred}{input}</p>
</header>
<h2>Numbers</h2>
<table class="numbers" id="numbers"></table>
<h2>The voxels and the skeleton</h2>
<p class="sub">Drag to turn, wheel to zoom. Voxels coloured by the body part they were labelled to.</p>
<div class="row">
<canvas id="scene" width="720" height="540"></canvas>
<div class="legend" id="legend"></div>
</div>
<div class="controls"><button id="play">Play</button><input type="range" id="slider" min="0" max="0" value="0">
<span id="frame-label"></span></div>
<h2>The cameras</h2>
<p class="sub" id="camera-caption"></p>
<div class="row" id="cameras"></div>
<h2>Error per joint over time</h2>
<div id="errors"></div>
"""


def page(data: dict) -> str:
    """The HTML page of the report's data."""
    payload = json.dumps(data, separators=(",", ":"), allow_nan=False).replace("</", "<\\/")
    body = BODY.format(title=html.escape(data["title"]), pred=html.escape(data["pred"]),
                       input=html.escape(f", input {data['input']}") if data["input"] else "")
    return "\n".join([
        "<!DOCTYPE html>", '<html lang="en">', "<head>", '<meta charset="utf-8">',
        f"<title>{html.escape(data['title'])}</title>",
        f"<style>{(ASSETS / 'report.css').read_text(encoding='utf-8')}</style>", "</head>",
        '<body data-ready="0">', f"<script>{ERROR_HOOK}</script>", body,
        f'<script type="application/json" id="report-data">{payload}</script>',
        f"<script>{(ASSETS / 'report.js').read_text(encoding='utf-8')}</script>", "</body>", "</html>", ""])


def write_report(out: Path, sources: Sources, title: str = "") -> Path:
    """Write the report of a run to `out` (an .html file; its folder is made); returns it."""
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(page(report_data(sources, title)), encoding="utf-8")
    return out


def sources_of(pred: Path, bag: Path | None, rig: Path | None, reference: Path | None = None, axes: str = "xyz",
               offset: int = 0) -> Sources:
    """The report's sources from paths: the rig is `rig`, else the input bag's rig.yaml if it has one."""
    from voxpose_common.rig import load_rig

    rig_path = rig if rig is not None else (bag / "rig.yaml" if bag is not None and (bag / "rig.yaml").is_file() else None)
    return Sources(pred, bag, load_rig(rig_path) if rig_path is not None else None, reference, axes, offset)


def main_report(args) -> int:
    """`voxpose report OUT --pred P [--bag B] [--rig R] [--reference F.trc ...]`."""
    import sys

    try:
        for what, path in (("--pred", args.pred), ("--bag", args.bag), ("--rig", args.rig),
                           ("--reference", args.reference)):
            if path and not Path(path).exists():
                raise ValueError(f"{what} {path} does not exist")
        sources = sources_of(Path(args.pred), Path(args.bag) if args.bag else None, Path(args.rig) if args.rig else None,
                             Path(args.reference) if args.reference else None, args.reference_axes,
                             args.reference_offset)
        out = write_report(Path(args.out), sources)
    except Exception as exc:  # noqa: BLE001 - one line for the user
        print(f"voxpose report: error: {exc}", file=sys.stderr)
        return 2
    print(f"wrote {out} ({out.stat().st_size / 1e6:.1f} MB; open it in a browser, no network needed)")
    return 0
