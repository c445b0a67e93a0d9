"""Which frames an evaluation looks at: sparse (keyframes), medium (the sampled states), dense (a stride)."""

from __future__ import annotations

from typing import Any

DENSITIES = ("sparse", "medium", "dense")


def evaluation_frames(density: str, episode: dict[str, Any], keyframes: list[int], states: list[int] | None,
                      stride: int) -> list[int]:  # fmt: skip
    """Frames in time order; sparse and medium need the episode's keyframes and sampled states."""
    if density == "sparse":
        return list(keyframes)
    if density == "medium":
        if not states:
            raise ValueError(f"{episode['episode_id']}: no sampled states (run grm sample) for medium density")
        return list(states)
    if density == "dense":
        last = episode["n_frames"] - 1
        frames = list(range(0, last + 1, stride))
        return frames if frames[-1] == last else [*frames, last]
    raise ValueError(f"density must be one of {', '.join(DENSITIES)}, got {density!r}")
