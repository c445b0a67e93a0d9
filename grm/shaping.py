"""The RL reward from progress: policy-invariant shaping plus the automated gold reward (eq. 13-14)."""

from __future__ import annotations

import numpy as np

DEFAULT_DELTA = 0.05  # task done when progress reaches 1 - delta


def gold_reward(next_progress, delta: float = DEFAULT_DELTA):
    return (np.asarray(next_progress) >= 1 - delta).astype(float)  # r_gold of eq. 14: 1 once Phi(s') >= 1 - delta


def shaping_term(progress, next_progress, gamma: float):
    return gamma * np.asarray(next_progress) - np.asarray(progress)  # eq. 13: F(s, s') = gamma Phi(s') - Phi(s)


def grm_reward(progress, next_progress, gamma: float, delta: float = DEFAULT_DELTA):
    return gold_reward(next_progress, delta) + shaping_term(progress, next_progress, gamma)  # eq. 14


def naive_reward(progress, next_progress):
    """The 'semantic trap': the raw progress increment, which rewards parking at high progress."""
    return np.asarray(next_progress) - np.asarray(progress)
