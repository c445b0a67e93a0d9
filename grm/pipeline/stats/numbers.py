"""The numbers of the stats report, computed from the corpus tables."""

from __future__ import annotations

from typing import Any

import numpy as np
import polars as pl

from grm.contracts import EPISODES, KEYFRAMES, PAIR_EPISODES, PAIRS, STATES
from grm.corpus import Corpus

PAIR_COLUMNS = ["episode_id", "source", "split", "task", "is_zero_hop", "hop", "hop_bin", "gap_bin", "gap",
                "permutation", "view_mask", "init_visible", "goal_visible"]  # fmt: skip


def _counts(frame: pl.DataFrame, by: str) -> list[dict[str, Any]]:
    return frame.group_by(by).agg(pl.len().alias("pairs")).sort(["pairs", by], descending=[True, False]).to_dicts()


def _skipped(table, stage: str) -> list[dict[str, str]]:
    df = pl.from_arrow(table)
    return [{"stage": stage, **r} for r in df.filter(pl.col("status") != "ok").select("episode_id", "error").to_dicts()]


def compute_stats(corpus: Corpus) -> dict[str, Any]:
    params = corpus.manifest.stages["pairs"].params
    n_hop, n_gap = params["hop_bins"], params["gap_bins"]
    episodes = pl.from_arrow(corpus.read(EPISODES))
    reports = pl.from_arrow(corpus.read(PAIR_EPISODES))
    rows = pl.from_arrow(corpus.read_shards(PAIRS, PAIR_COLUMNS)).join(
        episodes.select("episode_id", "domain"), on="episode_id"
    )
    base = rows.filter(pl.col("permutation") == 0)  # one row per pair, before view permutations
    hop_pairs = base.filter(~pl.col("is_zero_hop"))
    grid = np.zeros((n_hop, n_gap), dtype=np.int64)
    for r in hop_pairs.group_by("hop_bin", "gap_bin").agg(pl.len()).iter_rows():
        grid[r[0], r[1]] = r[2]
    shortfall = np.zeros(n_hop * n_gap, dtype=np.int64)
    for cells in reports.filter(pl.col("status") == "ok")["cell_shortfall"].to_list():
        shortfall += np.asarray(cells, dtype=np.int64)
    hop_hist = grid.sum(axis=1)
    per_source = {
        source: np.bincount(group["hop_bin"].to_numpy(), minlength=n_hop).tolist()
        for (source,), group in hop_pairs.group_by("source")
    }
    return {
        "hop_bins": n_hop,
        "gap_bins": n_gap,
        "pairs": len(base),
        "rows": len(rows),
        "zero_hop": int(base["is_zero_hop"].sum()),
        "zero_share": float(base["is_zero_hop"].mean()) if len(base) else 0.0,
        "rows_with_dropped_views": int(rows["view_mask"].list.all().not_().sum()),
        "rows_with_hidden_context": int((~rows["init_visible"] | ~rows["goal_visible"]).sum()),
        "hop_histogram": hop_hist.tolist(),
        "hop_histogram_by_source": dict(sorted(per_source.items())),
        "hop_bin_counts": {
            "min": int(hop_hist.min()),
            "median": float(np.median(hop_hist)),
            "max": int(hop_hist.max()),
            "empty": int((hop_hist == 0).sum()),
        },  # fmt: skip
        "gap_histogram": np.bincount(hop_pairs["gap"].to_numpy(), minlength=1).tolist(),
        "hop_gap_grid": grid.tolist(),
        "shortfall_grid": shortfall.reshape(n_hop, n_gap).tolist(),
        "quota": {
            "hop_quota": int(reports["hop_quota"].sum()),
            "hop_taken": int(reports["hop_taken"].sum()),
            "zero_quota": int(reports["zero_quota"].sum()),
            "zero_taken": int(reports["zero_taken"].sum()),
        },
        "pairs_by": {key: _counts(base, key) for key in ("source", "task", "domain", "split")},
        "quarantined": episodes.filter(pl.col("status") == "quarantined").select("episode_id", "error").to_dicts(),
        "skipped": [
            *_skipped(corpus.read(KEYFRAMES), "keyframes"),
            *_skipped(corpus.read(STATES), "sample"),
            *_skipped(corpus.read(PAIR_EPISODES), "pairs"),
        ],
        "flagged_keyframes": int(pl.from_arrow(corpus.read(KEYFRAMES))["flagged"].sum()),
    }
