"""Per-frame progress of whole episodes sent by clients: every perspective, fused, consistency-checked, judged."""

from __future__ import annotations

from email.parser import BytesParser
from email.policy import HTTP

import numpy as np
from pydantic import BaseModel, Field

from grm.eval.perspectives import EpisodeFrames, perspective_samples, progress_curves, split_hops
from grm.fusion import PAPER_LIBERO_ALPHA
from grm.judgment import judge_episode
from grm.serve.batcher import Batcher
from grm.serve.codec import BadInput, check_views, decode_picture, decode_pictures, fitted, load_npy


class EpisodeIn(BaseModel):
    task: str = Field(min_length=1)
    frames: dict[str, list[str]]  # view -> base64 JPEG/PNG/.npy pictures, in time order
    goal: dict[str, str] | None = None  # s_goal; default: the last frame
    start: dict[str, str] | None = None  # s_init; default: the first frame
    no_goal: bool = False  # a context-dropout model asked without a goal


class ProgressIn(BaseModel):
    episodes: list[EpisodeIn] = Field(min_length=1)
    alpha: float = PAPER_LIBERO_ALPHA


def _json(values: np.ndarray) -> list[float | None]:
    return [None if np.isnan(v) else float(v) for v in np.asarray(values, dtype=float)]


def episode_frames(task: str, stacks: dict[str, np.ndarray], start, goal, no_goal: bool, field: str) -> EpisodeFrames:
    """An EpisodeFrames from (T, S, S, 3) stacks per view (already fitted) and optional start/goal pictures."""
    lengths = {v: len(s) for v, s in stacks.items()}
    if len(set(lengths.values())) != 1 or min(lengths.values()) < 1:
        raise BadInput(f"{field}.frames", f"every view needs the same number (>= 1) of frames, got {lengths}")
    views = list(stacks)
    init = start or {v: stacks[v][0] for v in views}
    goal = None if no_goal else goal or {v: stacks[v][-1] for v in views}
    episode = {"episode_id": field, "task": task, "views": views}
    return EpisodeFrames(episode, list(range(lengths[views[0]])), stacks, init, goal)


def decode_episode(ep: EpisodeIn, field: str, image_size: int | None, max_views: int) -> EpisodeFrames:
    check_views(list(ep.frames), max_views, f"{field}.frames")
    views = list(ep.frames)
    stacks = {}
    for v, encoded in ep.frames.items():
        pictures = [decode_picture(p, f"{field}.frames.{v}[{t}]") for t, p in enumerate(encoded)]
        stacks[v] = [fitted({v: p}, None, image_size, f"{field}.frames.{v}[{t}]")[v] for t, p in enumerate(pictures)]
    stacks = {v: np.stack(s) if s else np.zeros((0, 1, 1, 3), np.uint8) for v, s in stacks.items()}
    pictures = {k: decode_pictures(p, views, image_size, max_views, f"{field}.{k}") if p else None
                for k, p in (("start", ep.start), ("goal", ep.goal))}  # fmt: skip
    return episode_frames(ep.task, stacks, pictures["start"], pictures["goal"], ep.no_goal, field)


def count_frames(episodes: list[EpisodeFrames], limit: int) -> None:
    frames = sum(len(ep.frames) for ep in episodes)
    if frames > limit:
        raise BadInput("episodes", f"{frames} frames in one request, the limit is {limit}: split the request")


async def episode_progress(batcher: Batcher, episodes: list[EpisodeFrames], alpha: float) -> list[dict]:
    samples = [s for ep in episodes for s in perspective_samples(ep)]
    out = []
    for ep, hops in zip(episodes, split_hops(episodes, await batcher.submit(samples)), strict=True):
        curves = progress_curves(ep.frames, hops, alpha)
        fused = curves.progress["fused+consistency"]
        judgment = judge_episode(fused, curves.unparsable["fused+consistency"], curves.answers["fused+consistency"])
        out.append({
            "frames": len(ep.frames), "progress": {k: _json(v) for k, v in curves.progress.items()},
            "weights": _json(curves.weights), "judgment": judgment, "unparsable": curves.unparsable,
            "hops": {"incremental": _json(hops.incremental), "forward": _json(hops.forward),
                     "backward": _json(hops.backward)},
        })  # fmt: skip
    return out


def multipart_arrays(content_type: str, body: bytes) -> tuple[dict[str, str], dict[str, np.ndarray]]:
    """(text fields, .npy file fields) of a multipart/form-data body, read with the standard library."""
    if not content_type.startswith("multipart/form-data"):
        raise BadInput("content-type", "send multipart/form-data with .npy file parts")
    message = BytesParser(policy=HTTP).parsebytes(b"Content-Type: " + content_type.encode() + b"\r\n\r\n" + body)
    texts, arrays = {}, {}
    for part in message.iter_parts() if message.is_multipart() else []:
        name = part.get_param("name", header="content-disposition")
        if not name:
            continue
        data = part.get_payload(decode=True) or b""
        if part.get_filename():
            arrays[name] = load_npy(data, name)
        else:
            texts[name] = data.decode("utf-8", "replace")
    return texts, arrays
