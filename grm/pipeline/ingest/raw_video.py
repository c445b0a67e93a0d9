"""Raw per-camera video episodes, the input layout of the authors' pipeline:

    ROOT/task_instruction.json          ["canonical task", "paraphrase", ...]  (shared)
    ROOT/episode_*/<camera>.mp4         one file per camera
    ROOT/episode_*/annotated_keyframes.json
        [{"anotation": "...", "start_frame_id": 8, "end_frame_id": 147}, ...]

An episode directory may carry its own task_instruction.json, which wins over the shared one.
Without a camera mapping, the authors' camera names map onto views (AUTHORS_CAMERA_VIEWS).
"""

from __future__ import annotations

from pathlib import Path

from grm.authors_format import MetadataError, read_keyframes, read_task_texts
from grm.pipeline.ingest.candidate import CameraVideo, EpisodeCandidate, resolve_task
from grm.pipeline.ingest.source import SourceError, SourceSpec, is_utf8, shown_name, source_reader
from grm.video import VideoSegment

VIDEO_SUFFIXES = (".mp4", ".mkv", ".mov", ".avi", ".webm")
TASK_FILE = "task_instruction.json"
KEYFRAMES_FILE = "annotated_keyframes.json"
AUTHORS_CAMERA_VIEWS = {"cam_high": "top", "cam_left_wrist": "left_wrist", "cam_right_wrist": "right_wrist"}


def _camera_files(episode_dir: Path) -> tuple[dict[str, Path], list[str]]:
    """camera -> video file of an episode, and the problem of each video whose name is not UTF-8."""
    videos = [p for p in sorted(episode_dir.iterdir()) if p.suffix.lower() in VIDEO_SUFFIXES]
    unnamed = [p.name for p in videos if not is_utf8(p.name)]
    bad = [f"video file name '{shown_name(name)}' is not valid UTF-8; rename it" for name in unnamed]
    return {p.stem: p for p in videos if p.name not in unnamed}, bad


def _episode_views(spec: SourceSpec, cameras_seen: set[str]) -> dict[str, str]:
    """camera -> view for this source, checked once for all episodes."""
    if spec.views:
        return dict(spec.views)
    views = {camera: spec.view_of(camera) or AUTHORS_CAMERA_VIEWS.get(camera) for camera in sorted(cameras_seen)}
    unnamed = [camera for camera, view in views.items() if view is None]
    if unnamed:
        hint = " ".join(f"--view {camera}=VIEW" for camera in unnamed)
        raise SourceError(
            f"{spec.root}: camera(s) {unnamed} are not canonical view names; map them ({hint}) "
            "or with `views:` in the catalog"
        )
    return views


@source_reader
def raw_video_candidates(spec: SourceSpec) -> list[EpisodeCandidate]:
    root = spec.root
    if not root.is_dir():
        raise SourceError(f"{root}: not a directory")
    episode_dirs = sorted(p for p in root.glob(spec.episode_glob) if p.is_dir())
    if not episode_dirs:
        raise SourceError(f"{root}: no episode directories matching {spec.episode_glob!r}")
    readable = [d for d in episode_dirs if is_utf8(d.name)]
    files, bad_files = {}, {}
    for d in readable:
        files[d.name], bad_files[d.name] = _camera_files(d)
    views = _episode_views(spec, {camera for cams in files.values() for camera in cams})

    shared_texts: list[str] = []
    shared_problem = None
    if (root / TASK_FILE).exists():
        try:
            shared_texts = read_task_texts(root / TASK_FILE)
        except MetadataError as exc:
            shared_problem = str(exc)

    candidates = [_unreadable_name(d) for d in episode_dirs if not is_utf8(d.name)]
    for episode_dir in readable:
        cand = EpisodeCandidate(key=episode_dir.name, uri=str(episode_dir.resolve()))
        problems = [shared_problem] if shared_problem else []
        problems += bad_files[episode_dir.name]
        present = files[episode_dir.name]
        if not present:
            problems.append(f"episode is empty: no video files in {episode_dir}")
        for camera, view in views.items():
            if camera in present:
                segment = VideoSegment(path=str(present[camera].resolve()))
                cand.cameras.append(CameraVideo(view=view, camera=camera, segment=segment))
            elif present:
                problems.append(f"missing camera video {camera!r} (view {view}) in {episode_dir}")
        texts = shared_texts
        if (episode_dir / TASK_FILE).exists():
            try:
                texts = read_task_texts(episode_dir / TASK_FILE)
            except MetadataError as exc:
                problems.append(str(exc))
        cand.task, cand.task_variants = resolve_task(spec, texts)
        cand.outcome = spec.outcome
        keyframes_path = episode_dir / KEYFRAMES_FILE
        if keyframes_path.exists():
            try:
                cand.keyframes = read_keyframes(keyframes_path)
                cand.keyframes_source = str(keyframes_path.resolve())
            except MetadataError as exc:
                problems.append(str(exc))
        cand.problem = "; ".join(problems) or None
        candidates.append(cand)
    return sorted(candidates, key=lambda c: c.key)


def _unreadable_name(episode_dir: Path) -> EpisodeCandidate:
    """A quarantined episode for a directory whose name cannot be stored: under its name with \\xNN escapes."""
    key = shown_name(episode_dir.name)
    problem = f"episode directory name '{key}' is not valid UTF-8; rename it"
    return EpisodeCandidate(key=key, uri=shown_name(str(episode_dir.resolve())), problem=problem)
