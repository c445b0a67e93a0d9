"""What a GRM must beat, in the same harness on the same frames: chance, and closeness to the goal picture."""

from __future__ import annotations

import numpy as np

from grm.eval.perspectives import EpisodeFrames

BASELINES = ("random", "distance-to-goal")


def random_progress(n: int, rng: np.random.Generator) -> np.ndarray:
    return rng.uniform(0, 1, n)


def distance_to_goal(ep: EpisodeFrames) -> np.ndarray:
    """1 - |frame - goal| / |init - goal| on the raw pixels of every view (clipped to [0, 1])."""
    goal = ep.goal or {v: pictures[-1] for v, pictures in ep.pictures.items()}
    distances = np.zeros(len(ep.frames))
    start = 0.0
    for view, pictures in ep.pictures.items():
        target = goal[view].astype(np.float32)
        distances += np.sqrt(((pictures.astype(np.float32) - target) ** 2).mean(axis=(1, 2, 3)))
        start += np.sqrt(((ep.init[view].astype(np.float32) - target) ** 2).mean())
    return np.clip(1 - distances / max(start, 1e-6), 0, 1)
