"""Task-completion judgment from a progress curve (the appendix's eq. 58, `eq:judgment_logic`, SARM): SE, PSE or FE.

With P_1..P_T the progress at the T judged steps (time order, 1-based as in the paper):

    SE   if P_T > 0.8 and (3 / T) * sum_{t = ceil(2T/3)}^{T} P_t > 0.6
    PSE  else if (1 / T) * sum_{t = 1}^{T} P_t >= xi (0.4)
    FE   otherwise

The SE window is the paper's literally: every integer t from 2T/3 (rounded up when
T is not a multiple of 3) through T, inclusive, times 3 / T. For T a multiple of 3
that is T/3 + 1 terms, so it is not a plain mean (a constant curve c scores
c (1 + 3/T)); for T = 7 it is t = 5..7, for T = 8 t = 6..8.
An episode whose curve could not be built from the model's answers is
`UNDETERMINED`, never one of the three labels.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grm.cli_options import option

JUDGMENTS = ("SE", "PSE", "FE")  # successful, partially successful, failed episode
UNDETERMINED = "undetermined"  # too many unparsable answers (or a NaN curve): no verdict
LABELS = (*JUDGMENTS, UNDETERMINED)
OUTCOME_OF = {"SE": "success", "PSE": "partial", "FE": "failure", UNDETERMINED: None}
DEFAULT_MAX_UNPARSABLE = 0.1  # an episode with a larger share of unparsable answers is undetermined


@dataclass(frozen=True)
class JudgmentThresholds:
    final: float = option(0.8, help="SE needs the final progress above this...")
    last_third: float = option(0.6, help="...and the last-third score of eq. 58 above this.")
    partial: float = option(0.4, help="Otherwise PSE when the mean over all steps is at least this (xi).")


def last_third_score(progress: np.ndarray) -> float:
    """(3 / T) * sum_{t = ceil(2T/3)}^{T} P_t, t 1-based (eq. 58's SE condition)."""
    p = np.asarray(progress, dtype=float)
    first = -(-2 * len(p) // 3)  # ceil(2T / 3), in integers
    return 3 * float(p[first - 1 :].sum()) / len(p)


def judge(progress: np.ndarray, thresholds: JudgmentThresholds = JudgmentThresholds()) -> str:
    p = np.asarray(progress, dtype=float)
    if len(p) == 0 or np.isnan(p).any():
        return UNDETERMINED
    if p[-1] > thresholds.final and last_third_score(p) > thresholds.last_third:  # eq. 58, SE
        return "SE"
    if p.mean() >= thresholds.partial:  # eq. 58, PSE
        return "PSE"
    return "FE"


def too_unparsable(unparsable: int, answers: int, max_share: float = DEFAULT_MAX_UNPARSABLE) -> bool:
    """More than `max_share` of the answers a curve reads could not be parsed: no verdict (and no VOC)."""
    return answers > 0 and unparsable / answers > max_share


def judge_episode(progress: np.ndarray, unparsable: int, answers: int,
                  thresholds: JudgmentThresholds = JudgmentThresholds(),
                  max_unparsable: float = DEFAULT_MAX_UNPARSABLE) -> str:  # fmt: skip
    """`judge`, unless more than `max_unparsable` of the episode's `answers` could not be parsed: UNDETERMINED."""
    if too_unparsable(unparsable, answers, max_unparsable):
        return UNDETERMINED
    return judge(progress, thresholds)
