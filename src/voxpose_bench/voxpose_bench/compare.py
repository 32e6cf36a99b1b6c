"""`voxpose bench compare OLD.json NEW.json`: each row of two `bench graph` runs side by side, and
a flag on every figure that got slower by more than its margin.

Rows are matched by rate, input and background. The figures per row: frame sets without a pose,
the latency median and its p95 after the first 2 s, and per node the p10 of its frames' and of
its callbacks' wall time (its uncontended speed) and its CPU time a frame set. A figure is flagged when new > old + max(absolute margin, relative margin x
old). The default margins are each figure's noise on this 2-core machine, measured by running the
same main three times (docs/benchmarks.md): what no rerun of unchanged code reached, and what a
5 ms sleep in the tracker's callback exceeds.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

# figure kind -> (absolute margin, relative margin): about 1.3 times the largest rise between two
# runs of the same main (three runs, every ordered pair; docs/benchmarks.md)
MARGINS: dict[str, tuple[float, float]] = {
    "missing poses": (5.0, 0.2),
    "latency median, ms": (12.0, 0.6),
    "latency p95 after 2 s, ms": (60.0, 1.0),
    "fastest frames, ms": (2.5, 0.25),
    "CPU, ms / set": (3.5, 0.45),
}


def row_key(row: dict[str, Any]) -> str:
    return f"{row['input_hz']:.3g} Hz, {row.get('input', 'bag player')}, {row['background']} background"


def figures(row: dict[str, Any]) -> dict[tuple[str, str], float]:
    """(kind, what) -> value for one row."""
    out: dict[tuple[str, str], float] = {
        ("missing poses", "frame sets without a pose"): float(len(row.get("no_pose", []))),
        ("latency median, ms", "latency median"): float(row["latency_ms_median"]),
        ("latency p95 after 2 s, ms", "latency p95 after 2 s"): float(row["steady_latency_ms_p95"]),
    }
    for node, (p10, _med, _p95) in sorted(row.get("frame_ms", {}).items()):
        out[("fastest frames, ms", f"{node} frame time p10")] = float(p10)
    for node, bd in sorted(row.get("breakdown", {}).items()):
        for name, entry in sorted(bd.get("callbacks", {}).items()):
            if len(entry) >= 4 and entry[0] >= 20:  # (a callback of a few calls, a timer, has no steady p10)
                out[("fastest frames, ms", f"{node} {name} callback p10")] = float(entry[3])
    for node, ms in sorted(row.get("cpu_ms_per_set", {}).items()):
        out[("CPU, ms / set", f"{node} CPU")] = float(ms)
    return out


def slower(kind: str, old: float, new: float, margin_ms: float | None = None,
           margin_pct: float | None = None) -> bool:
    """new is worse than old by more than the kind's margin (or the one given)."""
    absolute, relative = MARGINS[kind]
    if margin_ms is not None and kind != "missing poses":
        absolute = margin_ms
    if margin_pct is not None and kind != "missing poses":
        relative = margin_pct / 100.0
    if old != old or new != new:  # NaN: a row without poses
        return new != new and old == old
    return new > old + max(absolute, relative * abs(old))


def compare(old_rows: list[dict], new_rows: list[dict], margin_ms: float | None = None,
            margin_pct: float | None = None) -> tuple[str, list[str]]:
    """A markdown table of every figure of the rows both runs have, and the flagged ones."""
    old = {row_key(r): figures(r) for r in old_rows}
    lines = ["| row | figure | old | new | change | |", "|---|---|---|---|---|---|"]
    flagged: list[str] = []
    for r in new_rows:
        key = row_key(r)
        if key not in old:
            lines.append(f"| {key} | (not in the old run) | | | | |")
            continue
        for (kind, what), value in figures(r).items():
            before = old[key].get((kind, what))
            if before is None:
                continue
            bad = slower(kind, before, value, margin_ms, margin_pct)
            change = value - before
            pct = f" ({100 * change / before:+.0f} %)" if before else ""
            lines.append(f"| {key} | {what} | {before:.2f} | {value:.2f} | {change:+.2f}{pct} | "
                         f"{'**slower**' if bad else ''} |")
            if bad:
                flagged.append(f"{key}: {what} {before:.2f} -> {value:.2f}")
    return "\n".join(lines), flagged


def compare_files(old: Path, new: Path, margin_ms: float | None = None,
                  margin_pct: float | None = None) -> tuple[str, list[str]]:
    """compare() on two `bench graph` JSON files; the table ends with the verdict."""
    def rows(path: Path) -> list[dict]:
        try:
            return json.loads(path.read_text())["rows"]
        except (OSError, ValueError, KeyError, TypeError) as exc:
            raise SystemExit(f"voxpose bench compare: cannot read {path} as `bench graph --json` rows: {exc}") \
                from None

    table, flagged = compare(rows(old), rows(new), margin_ms, margin_pct)
    verdict = ("\n\nSlower than the margins: " + "; ".join(flagged)) if flagged else \
        "\n\nNothing slower than the margins."
    return table + verdict, flagged
