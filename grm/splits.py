"""Train/val/test assignment from a stable hash of the episode id (never from row order)."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass


@dataclass(frozen=True)
class SplitFractions:
    val: float = 0.05
    test: float = 0.05

    def __post_init__(self):
        if not (0 <= self.val < 1 and 0 <= self.test < 1 and self.val + self.test < 1):
            raise ValueError(f"split fractions val={self.val} test={self.test} must be >= 0 and sum to < 1")

    def assign(self, episode_id: str) -> str:
        """The split of one episode: the same id always lands in the same split."""
        u = int.from_bytes(hashlib.sha256(episode_id.encode()).digest()[:8], "big") / 2**64
        if u < self.test:
            return "test"
        if u < self.test + self.val:
            return "val"
        return "train"
