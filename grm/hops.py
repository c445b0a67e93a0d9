"""The paper's data-construction math: adaptive sampling (eq. 1), hop labels (eq. 2), hop to progress (eq. 4-5).

Progress is Phi(s_i) = i / M over the sampled states s_0..s_M of an episode.
Equation numbers are the paper's (reference/robo-dopamine-paper.tex).
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import numpy as np

ROUNDING_MODES = ("floor", "round")  # the paper's eq. 1 | the authors' released code
MAX_STATES = 1_000_000  # hop_percent recovers a label's exact ratio from its double for M up to this


def points_per_segment(span_frames: int, chunk_size: int, n_segments: int, rounding: str = "floor") -> int:
    """m, the sampling intervals each keyframe segment gets."""
    if rounding == "floor":
        return (span_frames // chunk_size) // n_segments  # eq. 1: m = floor(floor(L / C) / N)
    if rounding == "round":
        return int(round(span_frames / chunk_size / n_segments))  # the authors' code: round(L / C / N)
    raise ValueError(f"rounding must be one of {ROUNDING_MODES}, got {rounding!r}")


def sample_state_frames(keyframes: Sequence[int], m: int) -> tuple[list[int], list[int]]:
    """Frames of the states s_0..s_M (M = N * m) and the segment each state falls in.

    Segment j = [K_j, K_{j+1}] gets m equal intervals, so every segment holds the
    same share 1/N of progress; neighbouring segments share their keyframe.
    """
    frames, segments = [int(keyframes[0])], [0]
    for j in range(len(keyframes) - 1):
        points = np.rint(np.linspace(keyframes[j], keyframes[j + 1], m + 1)[1:]).astype(int)
        frames.extend(points.tolist())
        segments.extend([j] * m)
    return frames, segments


def _check_defined(p, q, m_states: int) -> None:
    forward = np.asarray(q) >= np.asarray(p)
    if np.any(forward & (np.asarray(p) == m_states)) or np.any(~forward & (np.asarray(p) == 0)):
        raise ValueError("H is undefined from the goal going forward and from the start going back")


def hop_label(p, q, m_states: int):
    """H(s_p, s_q) with Phi = i / M, on state indices (ints or integer arrays) so exact cases come out exact."""
    p, q = np.asarray(p), np.asarray(q)
    _check_defined(p, q, m_states)
    hop = (q - p) / np.where(q >= p, m_states - p, p)  # eq. 2: (Phi_q - Phi_p) / (1 - Phi_p) | / Phi_p
    return float(hop) if hop.ndim == 0 else hop


def hop_fraction(p: int, q: int, m_states: int) -> Fraction:
    """H(s_p, s_q) as an exact rational: the same eq. 2 as `hop_label`, on integers."""
    _check_defined(p, q, m_states)
    return Fraction(q - p, m_states - p if q >= p else p)


def percent_of(hop: Fraction, scale: int = 100) -> int:
    """scale * hop rounded to an integer (100: percent, 1000: tenths of a percent), exact halves away from zero
    (in rationals, never in floats)."""
    scaled = abs(hop) * scale
    magnitude = int(scaled + Fraction(1, 2))  # floor(|x| + 1/2): halves go up in magnitude
    return magnitude if hop >= 0 else -magnitude


def state_hop_percent(p: int, q: int, m_states: int) -> int:
    """The integer percent the VLM answers with for the pair (s_p, s_q), from the state indices exactly."""
    return percent_of(hop_fraction(p, q, m_states))


def hop_percent(hop: float) -> int:
    """The integer percent of a hop label held only as a double (the `hop` column, PairSample.hop).

    A label is a ratio of state-index differences with a denominator of at most M,
    and its double lies within 2^-53 of it, while two different fractions with
    denominators up to D lie at least 1/D^2 apart: the nearest fraction with a
    denominator up to MAX_STATES is the label itself. Rounded as `percent_of`.
    """
    return percent_of(Fraction(hop).limit_denominator(MAX_STATES))


def hop_tenths(hop: float) -> int:
    """The hop label in tenths of a percent (the authors' one-decimal answers), recovered exactly as `hop_percent`."""
    return percent_of(Fraction(hop).limit_denominator(MAX_STATES), 1000)


def progress_gain(progress, hop):
    """Delta Phi of a hop from `progress` (floats or arrays)."""
    progress, hop = np.asarray(progress, dtype=float), np.asarray(hop, dtype=float)
    gain = np.where(hop >= 0, (1 - progress) * hop, progress * hop)  # eq. 4: [1 - Phi] H if H >= 0, else Phi H
    return float(gain) if gain.ndim == 0 else gain


def apply_hop(progress, hop):
    """Progress after a hop (floats or arrays): stays in [0, 1] for progress in [0, 1] and hop in [-1, 1]."""
    out = np.asarray(progress, dtype=float) + progress_gain(progress, hop)  # eq. 5: Phi + Delta Phi
    return float(out) if out.ndim == 0 else out
