"""An episode as a source reader describes it, before its videos are checked."""

from __future__ import annotations

from dataclasses import dataclass, field

from grm.pipeline.ingest.source import SourceSpec
from grm.video import Source


@dataclass(frozen=True)
class CameraVideo:
    view: str  # canonical
    camera: str  # the source's key (LeRobot feature name or video file stem)
    segment: Source  # a video window, or the image rows of a LeRobot `image` feature


@dataclass
class EpisodeCandidate:
    key: str  # the episode's key inside its source (episode index, directory name)
    uri: str
    cameras: list[CameraVideo] = field(default_factory=list)
    fps: float | None = None  # None: read it from the videos
    expected_frames: int | None = None  # what the metadata says, checked against the videos
    expected_from: str = ""  # where expected_frames comes from, for error messages
    task: str | None = None
    task_variants: list[str] = field(default_factory=list)
    outcome: str = "unknown"
    keyframes: list[dict] | None = None  # [{name, start_frame, end_frame}]
    keyframes_source: str | None = None
    problem: str | None = None  # found while reading metadata: the episode is quarantined


def resolve_task(spec: SourceSpec, texts: list[str]) -> tuple[str | None, list[str]]:
    """Canonical task and paraphrases from the texts a dataset gives, after the source's overrides.

    The first non-empty text is canonical unless the source sets `task`; the rest,
    plus the source's paraphrases for that task, become variants (deduplicated).
    """
    cleaned = [t.strip() for t in texts if t and t.strip()]
    task = spec.task or (cleaned[0] if cleaned else None)
    if task is None:
        return None, []
    variants: list[str] = []
    for text in [*cleaned, *spec.task_variants.get(task, [])]:
        if text != task and text not in variants:
            variants.append(text)
    return task, variants
