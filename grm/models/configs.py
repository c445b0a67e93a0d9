"""The compact GRM's architecture: light to import (the command line builds its options from it)."""

from __future__ import annotations

from dataclasses import dataclass

from grm.cli_options import option


@dataclass(frozen=True)
class CompactConfig:
    image_size: int = option(64, min=8, help="Pictures are resized to this square, pixels.")
    max_views: int = 4
    width: int = option(128, min=8, help="Token width of the transformer.")
    layers: int = option(3, min=1, help="Transformer layers.")
    heads: int = 4
    dropout: float = 0.1
    task_buckets: int = 4096  # hashed words of the task text
    classify_bins: int = option(0, min=0, help="> 0 adds a classification head over this many hop bins.")
    classify_weight: float = 0.5
