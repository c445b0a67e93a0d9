"""Write the stats report: stats.md, stats.json and the plots, into one directory."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from grm.atomic import write_atomic
from grm.corpus import Corpus
from grm.manifest import code_versions
from grm.output_dir import replace_output, up_to_date
from grm.pipeline.stats.numbers import compute_stats
from grm.pipeline.stats.plots import gap_histogram, grid_heatmap, hop_histogram
from grm.stages import upstream_fingerprints

PLOTS = {
    "hop_histogram.png": "hop labels overall and per source",
    "gap_histogram.png": "temporal gaps",
    "hop_gap_heatmap.png": "pairs per hop x gap stratum",
    "shortfall_heatmap.png": "quota the candidates could not meet, per stratum",
}


def _table(rows: list[dict[str, Any]], columns: list[str]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + " --- |" * len(columns)]
    lines += ["| " + " | ".join(str(r[c]) for c in columns) + " |" for r in rows]
    return "\n".join(lines)


def markdown(stats: dict[str, Any]) -> str:
    q, b = stats["quota"], stats["hop_bin_counts"]
    parts = [
        "# Pair statistics",
        "",
        f"- {stats['pairs']:,} pairs ({stats['rows']:,} rows with view permutations), "
        f"{stats['zero_hop']:,} zero-hop anchors ({stats['zero_share']:.1%})",
        f"- hop quota {q['hop_quota']:,}, met {q['hop_taken']:,}; "
        f"anchor quota {q['zero_quota']:,}, met {q['zero_taken']:,}",
        f"- pairs per hop stratum ({stats['hop_bins']} strata, {stats['gap_bins']} gap strata in each): "
        f"min {b['min']:,}, median {b['median']:,.0f}, max {b['max']:,}; {b['empty']} empty "
        "(a hop no pair of these episodes can have: see the shortfall map)",
        f"- rows with dropped views {stats['rows_with_dropped_views']:,}; with a hidden init/goal "
        f"{stats['rows_with_hidden_context']:,}; episodes on stand-in keyframes {stats['flagged_keyframes']}",
        "",
        *[f"![{text}]({name})" for name, text in PLOTS.items()],
    ]
    for key, rows in stats["pairs_by"].items():
        parts += ["", f"## Pairs by {key}", "", _table(rows, [key, "pairs"])]
    parts += ["", "## Episodes left out", ""]
    left_out = [{"stage": "ingest", **r} for r in stats["quarantined"]] + stats["skipped"]
    parts.append(_table(left_out, ["stage", "episode_id", "error"]) if left_out else "None.")
    return "\n".join(parts) + "\n"


def write_stats(corpus: Corpus, out: Path | None = None) -> Path:
    """Write the report (default CORPUS/reports/stats/) and return its directory."""
    inputs = upstream_fingerprints(corpus, "stats") | code_versions("matplotlib")  # refuses stale tables
    out = out or corpus.root / "reports" / "stats"
    if up_to_date(out, "stats", inputs) is None:
        stats = compute_stats(corpus)
        replace_output(out, "stats", lambda folder: _write_stats_files(stats, folder), inputs)
    return out


def _write_stats_files(stats: dict[str, Any], out: Path) -> None:
    hop_histogram(stats, out / "hop_histogram.png")
    gap_histogram(stats, out / "gap_histogram.png")
    grid_heatmap(stats["hop_gap_grid"], "Pairs per hop x gap stratum", out / "hop_gap_heatmap.png", "viridis")
    grid_heatmap(stats["shortfall_grid"], "Unmet quota per stratum", out / "shortfall_heatmap.png", "magma")
    write_atomic(out / "stats.json", lambda tmp: tmp.write_text(json.dumps(stats, indent=2) + "\n"))
    write_atomic(out / "stats.md", lambda tmp: tmp.write_text(markdown(stats)))
