"""Task-completion judgment from a progress curve (eq. 15, the SARM protocol): SE, PSE or FE."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

JUDGMENTS = ("SE", "PSE", "FE")  # successful, partially successful, failed episode
OUTCOME_OF = {"SE": "success", "PSE": "partial", "FE": "failure"}


@dataclass(frozen=True)
class JudgmentThresholds:
    final: float = 0.8  # P_final above this...
    last_third: float = 0.6  # ...and the mean over the last third above this: SE
    partial: float = 0.4  # xi: else a mean over all steps at least this: PSE


def judge(progress: np.ndarray, thresholds: JudgmentThresholds = JudgmentThresholds()) -> str:
    p = np.asarray(progress, dtype=float)
    last_third = p[2 * len(p) // 3 :]
    if p[-1] > thresholds.final and last_third.mean() > thresholds.last_third:  # eq. 15, SE
        return "SE"
    if p.mean() >= thresholds.partial:  # eq. 15, PSE
        return "PSE"
    return "FE"
