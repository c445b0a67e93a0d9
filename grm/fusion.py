"""Progress from predicted hops: the three perspectives, their fusion (eq. 5-8) and the consistency check (eq. 9-11).

`incremental` holds H(s_{t-1}, s_t) for t = 1..T-1, `forward` H(s_init, s_t) and
`backward` H(s_goal, s_t) for t = 0..T-1. Progress before s_0 is 0, so the first
incremental step is a zero hop. The `*_step` functions advance one time step
(on floats, or arrays across environments) and serve both whole curves and the
online RL reward.
"""

from __future__ import annotations

import numpy as np

from grm.hops import apply_hop

PAPER_LIBERO_ALPHA = 20.0  # the paper's consistency sensitivity (alpha of eq. 10) for LIBERO


def incremental_progress(incremental: np.ndarray) -> np.ndarray:
    """Phi_I chained on itself from Phi(s_0) = 0 (eq. 5-6, the incremental perspective alone)."""
    out = np.zeros(len(incremental) + 1)
    for t, hop in enumerate(incremental, start=1):
        out[t] = apply_hop(out[t - 1], hop)
    return out


def forward_progress(forward):
    return apply_hop(0.0, forward)  # eq. 6: Phi_F = H(s_init, s_t), applied from progress 0


def backward_progress(backward):
    return apply_hop(1.0, backward)  # eq. 7: Phi_B = 1 + H(s_goal, s_t), applied from progress 1


def fused_step(previous, incremental_hop, forward_hop, backward_hop):
    """eq. 8: the mean of the incremental step from Phi*(s_{t-1}) and the two anchored perspectives."""
    step = apply_hop(previous, incremental_hop)
    return (step + forward_progress(forward_hop) + backward_progress(backward_hop)) / 3  # eq. 8


def consistency_weight(phi_f, phi_b, alpha: float, eps: float = 1e-3):
    discrepancy = np.abs(phi_b - phi_f) / ((phi_f + phi_b) / 2 + eps)  # eq. 9: normalised disagreement
    return np.exp(-alpha * discrepancy**2)  # eq. 10


def consistent_step(previous, incremental_hop, forward_hop, backward_hop, alpha: float, eps: float = 1e-3):
    """(progress, weight) after one conservative update: uncertain steps barely move it."""
    phi_f, phi_b = forward_progress(forward_hop), backward_progress(backward_hop)
    weight = consistency_weight(phi_f, phi_b, alpha, eps)
    delta = apply_hop(previous, incremental_hop) - previous  # the incremental step of eq. 5
    return previous + weight / 2 * ((phi_f + phi_b) / 2 - previous + delta), weight  # eq. 11


def _chain(step, incremental: np.ndarray, forward: np.ndarray, backward: np.ndarray, *args) -> list:
    incoming = np.concatenate([[0.0], incremental])  # no step into s_0
    out, previous = [], 0.0
    for t in range(len(forward)):
        result = step(previous, incoming[t], forward[t], backward[t], *args)
        previous = result[0] if isinstance(result, tuple) else result
        out.append(result)
    return out


def fused_progress(incremental: np.ndarray, forward: np.ndarray, backward: np.ndarray) -> np.ndarray:
    return np.array(_chain(fused_step, incremental, forward, backward))


def consistent_progress(
    incremental: np.ndarray, forward: np.ndarray, backward: np.ndarray, alpha: float, eps: float = 1e-3
) -> tuple[np.ndarray, np.ndarray]:
    """(conservatively updated progress of eq. 11, the weights w_t)."""
    steps = _chain(consistent_step, incremental, forward, backward, alpha, eps)
    return np.array([p for p, _ in steps]), np.array([w for _, w in steps])
