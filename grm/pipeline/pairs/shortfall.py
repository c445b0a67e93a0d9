"""The episodes whose sampled states are too few to meet their pair quota, said once after `grm pairs`."""

from __future__ import annotations

import polars as pl
import pyarrow as pa


def shortfall_warning(pair_episodes: pa.Table) -> str | None:
    """A line naming the episodes that got less than half the pairs asked of them, and the fix; None if none."""
    rows = pl.from_arrow(pair_episodes).filter(pl.col("status") == "ok")
    rows = rows.with_columns(
        taken=pl.col("hop_taken") + pl.col("zero_taken"), asked=pl.col("hop_quota") + pl.col("zero_quota")
    )
    short = rows.filter(pl.col("taken") * 2 < pl.col("asked")).sort("taken")
    if short.is_empty():
        return None
    worst = short.row(0, named=True)
    sources = sorted({eid.split(":", 1)[0] for eid in short["episode_id"]})
    return (
        f"{len(short)} of {len(rows)} paired episodes got less than half their pair quota (fewest: "
        f"{worst['episode_id']}, {worst['taken']} of {worst['asked']}): they have too few sampled states; "
        f"re-sample with a smaller chunk size (`grm sample --chunk-size {sources[0]}=C`"
        f"{', ...' if len(sources) > 1 else ''}), then re-run `grm pairs` (sources: {', '.join(sources)})"
    )
