"""Progress from predicted hops: three perspectives (eq. 4-7), their fusion (eq. 8), the consistency check (eq. 9-11).

Equation numbers are the paper's (reference/robo-dopamine-paper.tex).
`incremental` holds H(s_{t-1}, s_t) for t = 1..T-1, `forward` H(s_init, s_t) and
`backward` H(s_goal, s_t) for t = 0..T-1. The `*_step` functions advance one time
step (on floats, or arrays across environments) and serve both whole curves and
the online RL reward, so both follow the same three rules:

- Phi*(s_0) = 0 (the paper, after eq. 5): a curve that chains steps starts at 0
  and only fuses from s_1 on; nothing is fused or checked at s_0.
- A hop that is NaN (the model gave no usable answer) never moves progress: the
  step keeps Phi*(s_{t-1}), with consistency weight 0 (`hold_unanswered`).
- Without a goal picture (`goal=False`) there is no backward perspective: the
  fusion is the mean of the two that exist, and the consistency check, which
  compares the two anchors, is off (w = 1, the anchored mean is Phi_F).
"""

from __future__ import annotations

import numpy as np

from grm.hops import apply_hop, progress_gain

PAPER_LIBERO_ALPHA = 20.0  # the paper's consistency sensitivity (alpha of eq. 10) for LIBERO
START_PROGRESS = 0.0  # Phi*(s_0), by definition
START_WEIGHT = 1.0  # w_0: s_0 is not updated, so nothing is checked there


def _scalar(x):
    x = np.asarray(x, dtype=float)
    return float(x) if x.ndim == 0 else x


def answered(*hops):
    """True where every hop holds a usable answer (none is NaN)."""
    return ~np.any(np.isnan(np.asarray(np.broadcast_arrays(*hops), dtype=float)), axis=0)


def hold_unanswered(previous, updated, *hops):
    """The one rule for unparsable answers: where a hop is NaN, progress stays at `previous`."""
    return _scalar(np.where(answered(*hops), updated, previous))


def forward_progress(forward):
    # eq. 6: Phi_F = H(s_init, s_t), read as the hop-to-progress rule (eq. 4-5) applied from progress 0, so a
    # negative forward hop (the picture looks behind the start) gives 0 and not H < 0: Phi_F = max(H, 0)
    return apply_hop(0.0, forward)


def backward_progress(backward):
    # eq. 7: Phi_B = 1 + H(s_goal, s_t), read as the hop-to-progress rule (eq. 4-5) applied from progress 1, so a
    # positive backward hop (the picture looks past the goal) gives 1 and not 1 + H > 1: Phi_B = 1 + min(H, 0)
    return apply_hop(1.0, backward)


def incremental_step(previous, incremental_hop):
    """Phi_I(s_t) = Phi*(s_{t-1}) + Delta Phi (eq. 5), held where the hop is unanswered."""
    return hold_unanswered(previous, apply_hop(previous, incremental_hop), incremental_hop)


def backward_or_placeholder(backward_hop, goal):
    """The backward hop where there is a goal; where there is none, a placeholder 0 that no result reads."""
    return np.where(goal, backward_hop, 0.0)


def fused_step(previous, incremental_hop, forward_hop, backward_hop, goal=True):
    """eq. 8: the mean of the incremental step from Phi*(s_{t-1}) and the anchored perspectives (two without a goal)."""
    backward_hop = backward_or_placeholder(backward_hop, goal)
    step = apply_hop(previous, incremental_hop)
    phi_f, phi_b = forward_progress(forward_hop), backward_progress(backward_hop)
    fused = np.where(goal, (step + phi_f + phi_b) / 3, (step + phi_f) / 2)  # eq. 8
    return hold_unanswered(previous, fused, incremental_hop, forward_hop, backward_hop)


def normalised_discrepancy(phi_f, phi_b, eps: float = 1e-3):
    return np.abs(phi_b - phi_f) / ((phi_f + phi_b) / 2 + eps)  # eq. 9: |Phi_B - Phi_F| / (Phi_bar + eps)


def consistency_weight(phi_f, phi_b, alpha: float, eps: float = 1e-3):
    return np.exp(-alpha * normalised_discrepancy(phi_f, phi_b, eps) ** 2)  # eq. 10: w = exp(-alpha D^2)


def conservative_update(previous, weight, anchored_mean, gain):
    return previous + weight / 2 * (anchored_mean - previous + gain)  # eq. 11


def consistent_step(previous, incremental_hop, forward_hop, backward_hop, alpha: float, eps: float = 1e-3,
                    goal=True):  # fmt: skip
    """(progress, weight) after one conservative update: uncertain steps barely move it; unanswered ones hold it."""
    backward_hop = backward_or_placeholder(backward_hop, goal)
    phi_f, phi_b = forward_progress(forward_hop), backward_progress(backward_hop)
    weight = np.where(goal, consistency_weight(phi_f, phi_b, alpha, eps), 1.0)
    anchored_mean = np.where(goal, (phi_f + phi_b) / 2, phi_f)
    progress = conservative_update(previous, weight, anchored_mean, progress_gain(previous, incremental_hop))
    hops = (incremental_hop, forward_hop, backward_hop)
    return hold_unanswered(previous, progress, *hops), _scalar(np.where(answered(*hops), weight, 0.0))


def incremental_progress(incremental: np.ndarray) -> np.ndarray:
    """Phi_I chained on itself from Phi*(s_0) = 0 (eq. 4-5, the incremental perspective alone)."""
    out = np.full(len(incremental) + 1, START_PROGRESS)
    for t, hop in enumerate(incremental, start=1):
        out[t] = incremental_step(out[t - 1], hop)
    return out


def held_curve(progress: np.ndarray) -> np.ndarray:
    """An anchored perspective's curve with each unanswered point holding the one before (0 before the first)."""
    out, previous = np.asarray(progress, dtype=float).copy(), START_PROGRESS
    for t, value in enumerate(out):
        out[t] = previous = hold_unanswered(previous, value, value)
    return out


def _chain(step, incremental, forward, backward, *args, goal: bool) -> list:
    out, previous = [], START_PROGRESS
    for t in range(1, len(forward)):  # Phi*(s_0) = 0: the first step is s_0 -> s_1
        result = step(previous, incremental[t - 1], forward[t], backward[t], *args, goal=goal)
        previous = result[0] if isinstance(result, tuple) else result
        out.append(result)
    return out


def fused_progress(incremental: np.ndarray, forward: np.ndarray, backward: np.ndarray, goal: bool = True) -> np.ndarray:
    return np.array([START_PROGRESS, *_chain(fused_step, incremental, forward, backward, goal=goal)])


def consistent_progress(
    incremental: np.ndarray, forward: np.ndarray, backward: np.ndarray, alpha: float, eps: float = 1e-3,
    goal: bool = True,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """(conservatively updated progress of eq. 11, the weights w_t), from Phi*(s_0) = 0 with w_0 = 1."""
    steps = _chain(consistent_step, incremental, forward, backward, alpha, eps, goal=goal)
    return (np.array([START_PROGRESS, *(p for p, _ in steps)]),
            np.array([START_WEIGHT, *(w for _, w in steps)]))  # fmt: skip
