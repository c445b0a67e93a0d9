"""Check a candidate episode's videos (or image rows) and turn it into an episode record (usable or quarantined)."""

from __future__ import annotations

from typing import Any

import pyarrow as pa

from grm.contracts import EPISODE_RECORDS
from grm.pipeline.ingest.candidate import CameraVideo, EpisodeCandidate
from grm.pipeline.ingest.source import SourceSpec
from grm.video import VideoDecodeError, VideoSegment, count_decodable, probe_video
from grm.video.decode import count_packets

# decode every frame | read every packet, decode none | trust container headers and metadata
VERIFY_MODES = ("full", "packets", "header")


class EpisodeProblem(Exception):
    """Why an episode cannot be used."""


def _frame_count(camera: CameraVideo, mode: str) -> int:
    segment = camera.segment
    if mode == "full":
        return count_decodable(segment)
    if mode == "packets" and isinstance(segment, VideoSegment):
        return count_packets(segment)
    if segment.from_timestamp is not None:
        return round((segment.to_timestamp - segment.from_timestamp) * segment.fps)
    return probe_video(segment.path).frames


def _check_videos(candidate: EpisodeCandidate, mode: str) -> tuple[int, float]:
    if not candidate.cameras:
        raise EpisodeProblem("episode is empty: no camera videos")
    counts: dict[str, int] = {}
    for camera in candidate.cameras:
        label = f"view {camera.view} ({camera.camera})"
        try:
            counts[label] = _frame_count(camera, mode)
        except VideoDecodeError as exc:
            raise EpisodeProblem(f"{label}: {exc}") from exc
    if all(n == 0 for n in counts.values()):
        raise EpisodeProblem("episode is empty: 0 frames in every camera")
    if len(set(counts.values())) > 1:
        listing = ", ".join(f"{label} {n}" for label, n in counts.items())
        raise EpisodeProblem(f"cameras disagree on length (frames: {listing})")
    n_frames = next(iter(counts.values()))
    expected = candidate.expected_frames
    if expected is not None and n_frames != expected:
        raise EpisodeProblem(
            f"videos hold {n_frames} frames but {candidate.expected_from} says {expected} ({', '.join(counts)})"
        )
    fps = candidate.fps
    if fps is None:
        first = candidate.cameras[0]
        try:
            fps = probe_video(first.segment.path).fps
        except VideoDecodeError as exc:
            raise EpisodeProblem(f"view {first.view} ({first.camera}): {exc}") from exc
        if not fps:
            raise EpisodeProblem(f"view {first.view} ({first.camera}): video declares no frame rate")
    return n_frames, fps


def verify_episode(spec: SourceSpec, candidate: EpisodeCandidate, mode: str) -> dict[str, Any]:
    """The episode record: its videos checked in `mode`, quarantined with the reason on any problem."""
    problem = candidate.problem
    if problem is None and not candidate.task:
        problem = "no task text (the dataset gives none and the source sets no `task`)"
    n_frames, fps = candidate.expected_frames or 0, candidate.fps or 0.0
    if problem is None:
        try:
            n_frames, fps = _check_videos(candidate, mode)
        except EpisodeProblem as exc:
            problem = str(exc)
        except Exception as exc:  # an unforeseen failure must cost this episode only
            problem = f"unexpected {type(exc).__name__} while checking videos: {exc}"
    return {
        "episode_id": f"{spec.name}:{candidate.key}",
        "source": spec.name,
        "source_key": candidate.key,
        "format": spec.format,
        "uri": candidate.uri,
        "task": candidate.task,
        "task_variants": candidate.task_variants,
        "views": [c.view for c in candidate.cameras],
        "videos": [
            {
                "view": c.view,
                "camera": c.camera,
                "path": c.segment.path,
                "from_timestamp": c.segment.from_timestamp,
                "to_timestamp": c.segment.to_timestamp,
            }
            for c in candidate.cameras
        ],
        "n_frames": n_frames,
        "fps": float(fps),
        "outcome": candidate.outcome,
        "domain": spec.domain,
        "embodiment": spec.embodiment,
        "weight": spec.weight,
        "status": "ok" if problem is None else "quarantined",
        "error": problem,
        "keyframes_source": candidate.keyframes_source,
        "dataset_keyframes": candidate.keyframes,
    }


def verify_batch(spec: SourceSpec, candidates: list[EpisodeCandidate], mode: str) -> dict[str, pa.Table]:
    """One resumable unit of ingest work: a table of episode records."""
    rows = [verify_episode(spec, c, mode) for c in candidates]
    table = pa.Table.from_pylist(rows, schema=EPISODE_RECORDS.schema)
    return {"episodes": EPISODE_RECORDS.validate(table, f"source {spec.name} batch")}
