"""Reads the frame store back: {(view, frame): JPEG bytes} of an episode with one row-group read."""

from __future__ import annotations

import pyarrow as pa
import pyarrow.parquet as pq

from grm.contracts import FRAME_INDEX
from grm.corpus import Corpus
from grm.frame_store.format import CorruptFrameError, jpeg_problem


class FrameStore:
    """Reads stored frames back: one row-group read per episode."""

    def __init__(self, corpus: Corpus):
        self.corpus = corpus
        index = corpus.read(FRAME_INDEX).to_pylist()
        self._where = {r["episode_id"]: (r["shard"], r["row_group"]) for r in index if r["shard"] is not None}
        self._files: dict[str, pq.ParquetFile] = {}

    @property
    def episodes(self) -> list[str]:
        """The episodes with stored frames (not those `grm frames` skipped)."""
        return sorted(self._where)

    def _shard(self, shard: str) -> pq.ParquetFile:
        if shard not in self._files:
            self._files[shard] = self.corpus.parquet_file(shard)
        return self._files[shard]

    def episode(self, episode_id: str) -> dict[tuple[str, int], bytes]:
        """{(view, frame): JPEG bytes} of every stored frame of the episode."""
        if episode_id not in self._where:
            raise KeyError(f"no stored frames for {episode_id} (not referenced by any pair, or skipped)")
        shard, group = self._where[episode_id]
        path = self.corpus.location(shard)
        fix = f"delete {path} and re-run `grm frames` to store its frames again"
        try:
            table = self._shard(shard).read_row_group(group, columns=["view", "frame", "jpeg"])
        except (OSError, pa.ArrowException) as exc:
            raise CorruptFrameError(f"{path}: {episode_id}'s frames are unreadable ({exc}); {fix}") from exc
        frames = dict(zip(zip(table.column("view").to_pylist(), table.column("frame").to_pylist(), strict=True),
                          table.column("jpeg").to_pylist(), strict=True))  # fmt: skip
        for (view, frame), data in frames.items():
            if (problem := jpeg_problem(data)) is not None:
                raise CorruptFrameError(f"{path}: frame {frame} of {episode_id} ({view}) is damaged ({problem}); {fix}")
        return frames
