"""VOC: how well predicted progress orders the frames of a trajectory in time (Spearman rank correlation)."""

from __future__ import annotations

import numpy as np


def _ranks(x: np.ndarray) -> np.ndarray:
    """Ranks starting at 1, ties sharing their average rank."""
    order = np.argsort(x, kind="stable")
    ranks = np.empty(len(x))
    ranks[order] = np.arange(1, len(x) + 1)
    for value in np.unique(x):
        tied = x == value
        if tied.sum() > 1:
            ranks[tied] = ranks[tied].mean()
    return ranks


def voc(progress: np.ndarray, times: np.ndarray | None = None) -> float | None:
    """Spearman correlation of progress with time; None where it is undefined (constant, NaN, < 2 frames)."""
    progress = np.asarray(progress, dtype=float)
    times = np.arange(len(progress)) if times is None else np.asarray(times, dtype=float)
    if len(progress) < 2 or np.isnan(progress).any():
        return None
    a, b = _ranks(progress), _ranks(times)
    if a.std() == 0 or b.std() == 0:
        return None
    return float(np.corrcoef(a, b)[0, 1])
