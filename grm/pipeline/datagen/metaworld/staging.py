"""Rendered episodes kept on disk between rendering and writing, so an interrupted run resumes."""

from __future__ import annotations

import io
import json
from dataclasses import asdict
from pathlib import Path
from typing import Any

import numpy as np

from grm.atomic import write_atomic
from grm.pipeline.datagen.metaworld.rollout import EpisodePlan, rollout


def staged_path(staging: Path, plan: EpisodePlan) -> Path:
    return staging / f"{plan.key}.npz"


def render_to_staging(plan: EpisodePlan, staging: Path) -> dict[str, Any]:
    """Worker task: render one episode into the staging folder. A crash costs only this episode."""
    try:
        recording = rollout(plan)
    except Exception as exc:  # simulator exceptions: report and skip the episode
        return {"key": plan.key, "error": f"{type(exc).__name__}: {exc}"}
    buffer = io.BytesIO()
    meta = {
        "plan": asdict(plan),
        "variant": recording.variant,
        "keyframes": recording.keyframes,
        "outcome": recording.outcome,
        "fps": recording.fps,
    }
    np.savez_compressed(
        buffer,
        meta=np.array(json.dumps(meta)),
        states=recording.states,
        actions=recording.actions,
        success=recording.success,
        progress=recording.progress,
        **{f"image_{camera}": images for camera, images in recording.images.items()},
    )
    write_atomic(staged_path(staging, plan), lambda tmp: tmp.write_bytes(buffer.getvalue()))
    return {"key": plan.key, "error": None, "frames": len(recording.states), "outcome": recording.outcome}


def load_staged(path: Path) -> tuple[dict[str, Any], dict[str, np.ndarray]]:
    """(metadata, arrays) of a staged episode; arrays hold states, actions, success, progress, image_<camera>."""
    with np.load(path) as data:
        arrays = {name: data[name] for name in data.files if name != "meta"}
        return json.loads(str(data["meta"])), arrays
