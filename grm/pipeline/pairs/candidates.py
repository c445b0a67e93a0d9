"""The exact set of candidate pairs of an episode, with their hop labels and strata."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grm.hops import hop_label


@dataclass(frozen=True)
class Candidates:
    p: np.ndarray  # BEFORE state index
    q: np.ndarray  # AFTER state index
    hop: np.ndarray  # eq. 2
    cell: np.ndarray  # hop_bin * n_gap + gap_bin

    def __len__(self) -> int:
        return len(self.p)


def hop_bin(hop: np.ndarray, n_bins: int) -> np.ndarray:
    """Uniform bins over [-1, 1]; +1 falls in the last bin."""
    return np.minimum(np.floor((hop + 1.0) / 2.0 * n_bins).astype(np.int64), n_bins - 1)


def gap_bin(gap: np.ndarray, m_states: int, n_bins: int) -> np.ndarray:
    """Uniform bins over the gaps 1..M."""
    return np.minimum(((gap - 1) * n_bins) // m_states, n_bins - 1)


def enumerate_candidates(m_states: int, n_hop: int, n_gap: int) -> Candidates:
    """Every (p, q) with p != q whose hop is defined (p < M going forward, p > 0 going back)."""
    p, q = np.meshgrid(np.arange(m_states + 1), np.arange(m_states + 1), indexing="ij")
    p, q = p.ravel(), q.ravel()
    keep = (p != q) & (((q > p) & (p < m_states)) | ((q < p) & (p > 0)))
    p, q = p[keep], q[keep]
    hop = hop_label(p, q, m_states)
    cell = hop_bin(hop, n_hop) * n_gap + gap_bin(np.abs(q - p), m_states, n_gap)
    return Candidates(p, q, hop, cell)
