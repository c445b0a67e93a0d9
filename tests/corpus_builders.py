"""Corpora for the labelling stages built from episode rows (no video needed until the frames stage)."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa

from grm.contracts import EPISODES
from grm.corpus import Corpus
from grm.manifest import StageRecord
from grm.splits import SplitFractions


def episode_row(source: str, key: str, n_frames: int, segments=None, **overrides) -> dict:
    episode_id = f"{source}:{key}"
    row = {
        "episode_id": episode_id, "source": source, "source_key": key, "format": "raw_video",
        "uri": f"/data/{source}/{key}", "task": f"{source} task", "task_variants": [f"the {source} task"],
        "views": ["top", "wrist"],
        "videos": [
            {"view": v, "camera": v, "path": f"/data/{source}/{key}/{v}.mp4", "from_timestamp": None,
             "to_timestamp": None}
            for v in ("top", "wrist")
        ],
        "n_frames": n_frames, "fps": 30.0, "outcome": "success", "domain": "real", "embodiment": "arm",
        "weight": 1.0, "status": "ok", "error": None,
        "keyframes_source": None if segments is None else f"/data/{source}/{key}/annotated_keyframes.json",
        "dataset_keyframes": segments, "split": SplitFractions().assign(episode_id),
    }  # fmt: skip
    return row | overrides


def segments(*boundaries: int) -> list[dict]:
    """Contiguous segments between consecutive boundaries, named step0, step1..."""
    return [
        {"name": f"step{i}", "start_frame": a, "end_frame": b}
        for i, (a, b) in enumerate(zip(boundaries, boundaries[1:], strict=False))
    ]


def synthetic_corpus(root: Path, rows: list[dict]) -> Corpus:
    """A corpus whose episodes.parquet holds `rows`, recorded as ingested."""
    corpus = Corpus(root)
    root.mkdir(parents=True, exist_ok=True)
    table = pa.Table.from_pylist(sorted(rows, key=lambda r: r["episode_id"]), schema=EPISODES.schema)
    sha = corpus.write(EPISODES, table)
    corpus.manifest.record("ingest", StageRecord({"synthetic": True}, {}, {EPISODES.filename: sha}, {}))
    return corpus


def labelled_raw_corpus(
    root: Path, episodes: int = 8, frames: int = 60, splits: SplitFractions | None = None
) -> Corpus:
    """A corpus of small written videos taken through every labelling stage (pairs and frames at 48 px)."""
    from grm.pipeline.frames import FramesConfig, build_frames
    from grm.pipeline.ingest.run import IngestOptions, ingest
    from grm.pipeline.ingest.source import SourceSpec
    from grm.pipeline.keyframes import build_keyframes
    from grm.pipeline.pairs.config import PairConfig
    from grm.pipeline.pairs.stage import build_pairs
    from grm.pipeline.sample import ChunkSizes, SampleConfig, build_states
    from tests.builders import build_raw

    raw = build_raw(root / "raw", {f"episode_{i:03d}": frames + 5 * i for i in range(episodes)}, progress_visible=True)
    corpus = Corpus(root / "corpus")
    views = {"cam_high": "top", "cam_left_wrist": "wrist"}
    spec = SourceSpec(name="cups", format="raw_video", root=raw, views=views, outcome="success")
    ingest(corpus, [spec], IngestOptions(splits=splits or SplitFractions(val=0.25, test=0.0)))
    build_keyframes(corpus)
    build_states(corpus, SampleConfig(ChunkSizes(4)))
    build_pairs(corpus, PairConfig(pairs_per_episode=40, view_dropout=0.2, context_dropout=0.2))
    build_frames(corpus, FramesConfig(size="48"))
    return corpus
