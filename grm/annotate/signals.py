"""What keyframe proposals look at: gripper opening, end-effector position and the video itself, per frame."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import polars as pl

from grm.columns import ColumnRef
from grm.corpus import Corpus
from grm.video import FrameReader

VISUAL_SIZE = 24  # frames are compared as 24 x 24 grey images, every view side by side


@dataclass
class EpisodeSignals:
    episode_id: str
    n_frames: int
    fps: float
    visual: np.ndarray  # (n_frames, n_views * 24 * 24) in [0, 1]
    gripper: np.ndarray | None = None  # (n_frames,)
    ee_position: np.ndarray | None = None  # (n_frames, k)


def signal_columns(corpus: Corpus) -> dict[str, dict[str, str | None]]:
    """Per source, the gripper and end-effector columns its ingest named (from the manifest)."""
    record = corpus.manifest.stages.get("ingest")
    sources = record.params.get("sources", {}) if record else {}
    return {
        name: {key: params["source"].get(key) for key in ("gripper_key", "ee_position_key")}
        for name, params in sources.items()
    }


def read_lerobot_columns(episode: dict[str, Any], refs: list[ColumnRef]) -> list[np.ndarray]:
    """The referenced columns of one LeRobot episode, in frame order, from its data parquet files."""
    index = int(episode["source_key"].removeprefix("episode_"))
    files = sorted(str(p) for p in (Path(episode["uri"]) / "data").glob("*/*.parquet"))
    names = sorted({r.name for r in refs})
    frame = (
        pl.scan_parquet(files)
        .filter(pl.col("episode_index") == index)
        .select("frame_index", *names)
        .sort("frame_index")
        .collect()
    )
    if len(frame) != episode["n_frames"]:
        raise ValueError(f"{episode['episode_id']}: {len(frame)} data rows for {episode['n_frames']} frames")
    return [r.select(np.stack(frame[r.name].to_list()) if frame[r.name].dtype.is_nested() else frame[r.name].to_numpy())
            for r in refs]  # fmt: skip


def visual_features(episode: dict[str, Any]) -> np.ndarray:
    """Every frame of every view as a small grey image, flattened side by side."""
    reader = FrameReader(episode)
    frames = reader.read(range(episode["n_frames"]), (VISUAL_SIZE, VISUAL_SIZE))
    grey = [images.mean(axis=3).reshape(len(images), -1) / 255.0 for images in frames.values()]
    return np.concatenate(grey, axis=1).astype(np.float32)


def episode_signals(episode: dict[str, Any], columns: dict[str, str | None]) -> EpisodeSignals:
    signals = EpisodeSignals(episode["episode_id"], episode["n_frames"], episode["fps"], visual_features(episode))
    refs = {k: ColumnRef.parse(v) for k, v in columns.items() if v}
    if refs and episode["format"] == "lerobot":
        values = dict(zip(refs, read_lerobot_columns(episode, list(refs.values())), strict=True))
        if "gripper_key" in values:
            signals.gripper = values["gripper_key"][:, 0]
        if "ee_position_key" in values:
            signals.ee_position = values["ee_position_key"]
    return signals
