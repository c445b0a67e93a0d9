"""Batched multi-perspective progress of whole episodes: every hop of every episode in as few model calls as possible.

For T evaluation frames an episode needs 3T - 1 hops: incremental H(s_{t-1}, s_t),
forward H(s_init, s_t) and backward H(s_goal, s_t) (2T - 1 without a goal picture:
no backward). They are predicted together, for many episodes at once, then turned
into curves with grm/fusion.py; an unparsable answer (NaN) holds progress there and
is counted per method.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from grm.frame_store import target_size
from grm.fusion import (
    PAPER_LIBERO_ALPHA,
    backward_progress,
    consistent_progress,
    forward_progress,
    fused_progress,
    held_curve,
    incremental_progress,
)
from grm.models.hop_model import HopModel
from grm.models.samples import PairSample, Pictures, hop_sample
from grm.video import FrameReader, probe_video

PERSPECTIVES = ("incremental", "forward", "backward", "fused", "fused+consistency")


@dataclass
class EpisodeFrames:
    """The pictures an evaluation looks at: the episode's frames at `frames`, its init and its goal."""

    episode: dict[str, Any]
    frames: list[int]  # evaluation frames, in time order
    pictures: dict[str, np.ndarray]  # view -> (T, H, W, 3)
    init: Pictures  # s_init
    goal: Pictures | None  # s_goal; None: no goal (context-dropout models)

    def at(self, frames: list[int]) -> EpisodeFrames:
        """The same episode looked at `frames` only (in that order), from pictures already read."""
        index = {f: i for i, f in enumerate(self.frames)}
        rows = [index[f] for f in frames]
        return EpisodeFrames(self.episode, list(frames), {v: p[rows] for v, p in self.pictures.items()}, self.init,
                             self.goal)  # fmt: skip


def picture_size(episode: dict[str, Any], image_size: int | None) -> tuple[int, int]:
    if image_size is not None:
        return image_size, image_size
    probe = probe_video(episode["videos"][0]["path"])
    return target_size(probe.height, probe.width, "256")


def load_episode_frames(
    episode: dict[str, Any], frames: list[int], image_size: int | None, init_frame: int = 0,
    goal_frame: int | None = None, goal_pictures: dict[str, np.ndarray] | None = None, no_goal: bool = False,
) -> EpisodeFrames:  # fmt: skip
    """Read the frames once per view; the goal is the episode's last frame unless given (a frame or pictures)."""
    goal_frame = episode["n_frames"] - 1 if goal_frame is None else goal_frame
    wanted = sorted({*frames, init_frame, goal_frame})
    read = FrameReader(episode).read(wanted, picture_size(episode, image_size))
    index = {f: i for i, f in enumerate(wanted)}
    views = episode["views"]
    goal = None if no_goal else goal_pictures or {v: read[v][index[goal_frame]] for v in views}
    return EpisodeFrames(
        episode=episode,
        frames=list(frames),
        pictures={v: read[v][[index[f] for f in frames]] for v in views},
        init={v: read[v][index[init_frame]] for v in views},
        goal=goal,
    )


def perspective_samples(ep: EpisodeFrames) -> list[PairSample]:
    """Incremental (t-1 -> t), forward (init -> t) and, with a goal, backward (goal -> t) samples, in that order."""
    at = [{v: ep.pictures[v][t] for v in ep.pictures} for t in range(len(ep.frames))]
    task, views = ep.episode["task"], ep.episode["views"]
    samples = [hop_sample(task, views, ep.init, ep.goal, at[t - 1], at[t]) for t in range(1, len(at))]
    samples += [hop_sample(task, views, ep.init, ep.goal, ep.init, at[t]) for t in range(len(at))]
    if ep.goal is not None:  # without a goal there is no backward perspective to ask for
        samples += [hop_sample(task, views, ep.init, ep.goal, ep.goal, at[t]) for t in range(len(at))]
    return samples


@dataclass
class Hops:
    incremental: np.ndarray  # (T - 1,)
    forward: np.ndarray  # (T,)
    backward: np.ndarray  # (T,); all NaN without a goal (never asked)
    goal: bool = True  # False: no goal picture, so no backward perspective


def predict_hops(model: HopModel, episodes: list[EpisodeFrames], batch_size: int | None = None) -> list[Hops]:
    """All hops of every episode (3T - 1, or 2T - 1 without a goal) through one batched prediction."""
    samples = [s for ep in episodes for s in perspective_samples(ep)]
    return split_hops(episodes, model.predict(samples, batch_size=batch_size))


def split_hops(episodes: list[EpisodeFrames], predicted: np.ndarray) -> list[Hops]:
    """Each episode's Hops from the predictions of its `perspective_samples`, the episodes' samples in order."""
    out, start = [], 0
    for ep in episodes:
        t, goal = len(ep.frames), ep.goal is not None
        chunk = predicted[start : start + (3 if goal else 2) * t - 1]
        start += len(chunk)
        backward = chunk[2 * t - 1 :] if goal else np.full(t, np.nan)
        out.append(Hops(chunk[: t - 1], chunk[t - 1 : 2 * t - 1], backward, goal))
    return out


@dataclass
class Curves:
    frames: list[int]
    hops: Hops
    progress: dict[str, np.ndarray]  # perspective -> (T,)
    weights: np.ndarray  # consistency weight w_t
    unparsable: dict[str, int] = field(default_factory=dict)  # method -> hops it reads that held no usable answer
    answers: dict[str, int] = field(default_factory=dict)  # method -> hops it reads


def _count_unparsable(hops: Hops) -> tuple[dict[str, int], dict[str, int]]:
    """Per perspective: how many of the hops it reads were unparsable (NaN), and how many it reads."""
    read = {"incremental": [hops.incremental], "forward": [hops.forward],
            "backward": [hops.backward] if hops.goal else []}  # fmt: skip
    asked = [hops.incremental, hops.forward, *([hops.backward] if hops.goal else [])]
    read |= {"fused": asked, "fused+consistency": asked}
    unparsable = {m: int(sum(np.isnan(h).sum() for h in arrays)) for m, arrays in read.items()}
    return unparsable, {m: int(sum(len(h) for h in arrays)) for m, arrays in read.items()}


def progress_curves(frames: list[int], hops: Hops, alpha: float = PAPER_LIBERO_ALPHA, eps: float = 1e-3,
                    no_goal: bool = False) -> Curves:  # fmt: skip
    """Every perspective's curve. Without a goal (`no_goal`, or hops predicted without one) the backward
    perspective does not exist (its curve is NaN) and the fusions use incremental + forward (grm/fusion.py)."""
    goal = hops.goal and not no_goal
    consistent, weights = consistent_progress(hops.incremental, hops.forward, hops.backward, alpha, eps, goal=goal)
    progress = {
        "incremental": incremental_progress(hops.incremental),
        "forward": held_curve(forward_progress(hops.forward)),
        "backward": held_curve(backward_progress(hops.backward)) if goal else np.full(len(frames), np.nan),
        "fused": fused_progress(hops.incremental, hops.forward, hops.backward, goal=goal),
        "fused+consistency": consistent,
    }
    unparsable, answers = _count_unparsable(Hops(hops.incremental, hops.forward, hops.backward, goal))
    return Curves(list(frames), hops, progress, weights, unparsable, answers)
