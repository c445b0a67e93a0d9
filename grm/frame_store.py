"""The frame store's format: JPEG frames keyed by (episode_id, view, frame), one row group per episode.

`grm frames` writes it; anything that trains on, exports or reviews pairs reads it through FrameStore.
"""

from __future__ import annotations

import cv2
import numpy as np
import pyarrow.parquet as pq

from grm.contracts import FRAME_INDEX
from grm.corpus import Corpus


def target_size(height: int, width: int, size: str) -> tuple[int, int]:
    """`HxW` exactly, or N = the longer side at most N pixels (aspect kept, even sides, never upscaled)."""
    if "x" in size:
        h, w = (int(v) for v in size.split("x"))
        return h, w
    scale = min(1.0, int(size) / max(height, width))
    return max(2, round(height * scale / 2) * 2), max(2, round(width * scale / 2) * 2)


def check_size(size: str) -> str:
    parts = size.split("x")
    if not (len(parts) in (1, 2) and all(p.isdigit() and int(p) >= 2 for p in parts)):
        raise ValueError(f"--size takes N (longer side) or HxW in pixels, got {size!r}")
    return size


def encode_jpeg(image: np.ndarray, quality: int) -> bytes:
    ok, data = cv2.imencode(".jpg", cv2.cvtColor(image, cv2.COLOR_RGB2BGR), [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return data.tobytes()


class FrameStore:
    """Reads stored frames back: one row-group read per episode."""

    def __init__(self, corpus: Corpus):
        self.corpus = corpus
        index = corpus.read(FRAME_INDEX).to_pylist()
        self._where = {r["episode_id"]: (r["shard"], r["row_group"]) for r in index if r["shard"] is not None}
        self._files: dict[str, pq.ParquetFile] = {}

    def _shard(self, shard: str) -> pq.ParquetFile:
        if shard not in self._files:
            self._files[shard] = self.corpus.parquet_file(shard)
        return self._files[shard]

    def episode(self, episode_id: str) -> dict[tuple[str, int], bytes]:
        """{(view, frame): JPEG bytes} of every stored frame of the episode."""
        if episode_id not in self._where:
            raise KeyError(f"no stored frames for {episode_id} (not referenced by any pair, or skipped)")
        shard, group = self._where[episode_id]
        table = self._shard(shard).read_row_group(group, columns=["view", "frame", "jpeg"])
        return dict(zip(zip(table.column("view").to_pylist(), table.column("frame").to_pylist(), strict=True),
                        table.column("jpeg").to_pylist(), strict=True))  # fmt: skip


def decode_jpeg(data: bytes) -> np.ndarray:
    """RGB uint8 image of stored JPEG bytes."""
    return cv2.cvtColor(cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR), cv2.COLOR_BGR2RGB)
