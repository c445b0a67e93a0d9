"""Uniform quotas over hop x gap strata, filled without replacement; zero-hop anchors."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grm.pipeline.pairs.candidates import Candidates


def allocate_quotas(total: int, n_cells: int, rng: np.random.Generator) -> np.ndarray:
    """Equal quotas per cell; the remainder goes one each to randomly chosen cells."""
    quotas = np.full(n_cells, total // n_cells, dtype=np.int64)
    quotas[rng.choice(n_cells, total % n_cells, replace=False)] += 1
    return quotas


@dataclass(frozen=True)
class Stratified:
    chosen: np.ndarray  # indices into the candidates, sorted
    quotas: np.ndarray  # per cell (hop_bin * n_gap + gap_bin)
    shortfall: np.ndarray  # per cell: quota its candidates could not meet (never moved to another hop bin)


def cell_quotas(counts: np.ndarray, total: int, n_hop: int, n_gap: int, rng: np.random.Generator) -> np.ndarray:
    """Hop bins get equal quotas; inside a hop bin, the gap bins that hold any candidate share it equally.

    A gap bin with no candidate at all cannot exist in this episode (a small
    hop over a long gap, say), so it gets no quota; a hop bin with no candidate
    keeps its quota, which becomes shortfall. The hop histogram is never reshaped.
    """
    grid = counts.reshape(n_hop, n_gap)
    quotas = np.zeros((n_hop, n_gap), dtype=np.int64)
    for b, quota in enumerate(allocate_quotas(total, n_hop, rng)):
        gaps = np.flatnonzero(grid[b]) if grid[b].any() else np.arange(n_gap)
        quotas[b, gaps] = allocate_quotas(int(quota), len(gaps), rng)
    return quotas.ravel()


def stratified_sample(
    candidates: Candidates, total: int, n_hop: int, n_gap: int, rng: np.random.Generator
) -> Stratified:
    n_cells = n_hop * n_gap
    counts = np.bincount(candidates.cell, minlength=n_cells)
    quotas = cell_quotas(counts, total, n_hop, n_gap, rng)
    order = np.argsort(candidates.cell, kind="stable")
    bounds = np.searchsorted(candidates.cell[order], np.arange(n_cells + 1))
    chosen, taken = [], np.zeros(n_cells, dtype=np.int64)
    for cell in np.flatnonzero(quotas):
        members = order[bounds[cell] : bounds[cell + 1]]
        take = min(int(quotas[cell]), len(members))
        if take:
            chosen.append(rng.choice(members, take, replace=False))
            taken[cell] = take
    indices = np.sort(np.concatenate(chosen)) if chosen else np.zeros(0, dtype=np.int64)
    return Stratified(indices, quotas, quotas - taken)


@dataclass(frozen=True)
class Anchors:
    state: np.ndarray  # BEFORE state p
    after_frame: np.ndarray  # a raw frame near s_p's
    after_phi: np.ndarray  # its progress, interpolated between states


def zero_hop_candidates(frames: np.ndarray, window: float, epsilon: float) -> Anchors:
    """Every (s_p, frame) with the frame within +-window of s_p's local window and |dPhi| <= epsilon.

    The local window of s_p spans its neighbouring states; the frame stays inside
    the sampled span [K_0, K_N].
    """
    m = len(frames) - 1
    phi = np.arange(m + 1) / m
    states, afters = [], []
    for p in range(m + 1):
        local = frames[min(p + 1, m)] - frames[max(p - 1, 0)]
        reach = max(1, int(window * local))
        offsets = np.concatenate([np.arange(-reach, 0), np.arange(1, reach + 1)])
        after = frames[p] + offsets
        after = after[(after >= frames[0]) & (after <= frames[-1])]
        states.append(np.full(len(after), p))
        afters.append(after)
    state, after = np.concatenate(states), np.concatenate(afters)
    after_phi = np.interp(after, frames, phi)
    keep = np.abs(after_phi - phi[state]) <= epsilon
    return Anchors(state[keep], after[keep], after_phi[keep])
