"""How a corpus's usable episodes fall into train/val/test, for the hints of commands that need one split."""

from __future__ import annotations

import polars as pl

from grm.contracts import EPISODES, KEYFRAMES, PAIR_EPISODES
from grm.corpus import Corpus
from grm.vocabulary import SPLITS


def _usable(corpus: Corpus) -> pl.DataFrame:
    return pl.from_arrow(corpus.read(EPISODES)).filter(pl.col("status") == "ok").select("episode_id", "split")


def split_line(corpus: Corpus, episodes: pl.DataFrame | None = None) -> str:
    """E.g. 'usable episodes: train 18, val 0, test 2; ingested with --val-frac 0.05 --test-frac 0.05'."""
    episodes = _usable(corpus) if episodes is None else episodes
    counts = ", ".join(f"{s} {int((episodes['split'] == s).sum())}" for s in SPLITS)
    ingest = corpus.manifest.stages.get("ingest")
    fractions = (ingest.params if ingest else {}).get("splits")
    recorded = f"; ingested with --val-frac {fractions['val']} --test-frac {fractions['test']}" if fractions else ""
    return f"usable episodes: {counts}{recorded}"


def require_split(corpus: Corpus, split: str) -> None:
    """Refuse, with the other splits and the fractions, a split with no usable episode with keyframes."""
    keyframes = pl.from_arrow(corpus.read(KEYFRAMES)).filter(pl.col("status") == "ok")["episode_id"]
    episodes = _usable(corpus).filter(pl.col("episode_id").is_in(keyframes.implode()))
    if (episodes["split"] == split).any():
        return
    others = [s for s in SPLITS if (episodes["split"] == s).any()]
    hint = f"pass --split {' or '.join(others)}, or " if others else ""
    raise ValueError(
        f"{corpus.root}: no usable {split} episode with keyframes to evaluate ({split_line(corpus, episodes)}): "
        f"{hint}re-ingest with other --val-frac/--test-frac or more episodes"
    )


def empty_val_warning(corpus: Corpus) -> str | None:
    """A line saying the val split has no pairs (so val MSE is NaN) and what to do; None when it has some."""
    if not corpus.has(PAIR_EPISODES):
        return None
    pairs = pl.from_arrow(corpus.read(PAIR_EPISODES)).select(
        "episode_id", (pl.col("hop_taken") + pl.col("zero_taken")).alias("pairs")
    )
    episodes = _usable(corpus)
    val = episodes.filter(pl.col("split") == "val").join(pairs, on="episode_id")["pairs"].sum()
    if val:
        return None
    return (
        f"{corpus.root}: the val split has no pairs ({split_line(corpus, episodes)}), so val MSE is nan; "
        "re-ingest with a larger --val-frac (or more episodes) to measure it"
    )
