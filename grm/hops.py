"""The paper's data-construction math: adaptive sampling (eq. 1), hop labels (eq. 2), hop to progress (eq. 3-4).

Progress is Phi(s_i) = i / M over the sampled states s_0..s_M of an episode.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

ROUNDING_MODES = ("floor", "round")  # the paper's eq. 1 | the authors' released code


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


def hop_label(p, q, m_states: int):
    """H(s_p, s_q) with Phi = i / M, on state indices (ints or integer arrays) so exact cases come out exact."""
    p, q = np.asarray(p), np.asarray(q)
    forward = q >= p
    if np.any(forward & (p == m_states)) or np.any(~forward & (p == 0)):
        raise ValueError("H is undefined from the goal going forward and from the start going back")
    # eq. 2: (Phi_q - Phi_p) / (1 - Phi_p) if q >= p, else (Phi_q - Phi_p) / Phi_p
    hop = (q - p) / np.where(forward, m_states - p, p)
    return float(hop) if hop.ndim == 0 else hop


def hop_percent(hop: float) -> int:
    """The integer percent the VLM answers with (half away from zero)."""
    return int(math.copysign(math.floor(abs(hop) * 100 + 0.5), hop))


def apply_hop(progress, hop):
    """Progress after a hop (floats or arrays): stays in [0, 1] for progress in [0, 1] and hop in [-1, 1]."""
    progress, hop = np.asarray(progress, dtype=float), np.asarray(hop, dtype=float)
    out = np.where(hop >= 0, progress + (1 - progress) * hop, progress + progress * hop)  # eq. 3-4: P + (1-P)H | P + PH
    return float(out) if out.ndim == 0 else out
