"""The Robo-Dopamine authors' file formats: task paraphrases and annotated keyframes.

    task_instruction.json      ["canonical task", "paraphrase", ...]  (or one string)
    annotated_keyframes.json   [{"anotation": "...", "start_frame_id": 8, "end_frame_id": 147}, ...]

(`anotation` is spelled as in their files; `annotation` is accepted too.)
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path


class MetadataError(ValueError):
    """A metadata file exists but cannot be used."""


def read_task_texts(path: Path) -> list[str]:
    """A task file holds a list of paraphrases (the first is canonical) or a single string."""
    try:
        value = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MetadataError(f"{path}: unreadable task file ({exc})") from exc
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, list) or not all(isinstance(t, str) for t in value):
        raise MetadataError(f"{path}: expected a list of task strings, got {type(value).__name__}")
    return value


def read_keyframes(path: Path) -> list[dict]:
    """Sub-task segments as written by the authors' annotation tool (key spelled `anotation`)."""
    try:
        value = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MetadataError(f"{path}: unreadable keyframes ({exc})") from exc
    if not isinstance(value, list):
        raise MetadataError(f"{path}: expected a list of segments, got {type(value).__name__}")
    segments = []
    for i, item in enumerate(value):
        name = item.get("anotation", item.get("annotation")) if isinstance(item, dict) else None
        start = item.get("start_frame_id") if isinstance(item, dict) else None
        end = item.get("end_frame_id") if isinstance(item, dict) else None
        if not isinstance(name, str) or type(start) is not int or type(end) is not int:
            raise MetadataError(
                f"{path}: segment {i} needs a string 'anotation' and integer "
                f"'start_frame_id'/'end_frame_id', got {item!r}"
            )
        segments.append({"name": name, "start_frame": start, "end_frame": end})
    return segments


def keyframe_segments_json(keyframes: Sequence[int], names: Sequence[str]) -> list[dict]:
    """Keyframes K_0..K_N and names in the annotated_keyframes.json layout (each segment ends where the next starts)."""
    return [
        {"anotation": name, "start_frame_id": a, "end_frame_id": b}
        for name, a, b in zip(names, keyframes, keyframes[1:], strict=False)
    ]
