"""Rerun recordings for keyframe review: an episode's views, signals, keyframes and progress on one timeline."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from grm.annotate.propose import visual_energy
from grm.annotate.signals import EpisodeSignals
from grm.annotations import Decision
from grm.atomic import atomic_path
from grm.frame_store import encode_jpeg, target_size
from grm.video import FrameReader, probe_video

APPLICATION = "grm_review"


@contextmanager
def recording_file(path: Path, application_id: str, recording_id: str) -> Iterator[rr.RecordingStream]:
    """A recording saved to `path`, which appears complete when the block ends (a killed command leaves none)."""
    with atomic_path(path) as tmp:
        rec = rr.RecordingStream(application_id, recording_id=recording_id)
        rec.save(tmp)
        try:
            yield rec
        finally:
            rec.disconnect()


def progress_curve(keyframes: list[int], n_frames: int) -> np.ndarray:
    """Ground-truth Phi(t): j / N at K_j, linear in between, 0 before K_0 and 1 after K_N."""
    n = len(keyframes) - 1
    return np.interp(np.arange(n_frames), keyframes, np.arange(n + 1) / n)


def review_blueprint(views: list[str]) -> rrb.Blueprint:
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Grid(*[rrb.Spatial2DView(origin=f"views/{v}", name=v) for v in views]),
            rrb.Vertical(
                rrb.StateTimelineView(origin="keyframes", name="sub-tasks"),
                rrb.TimeSeriesView(origin="progress", name="progress Phi(t)"),
                rrb.TimeSeriesView(origin="signals", name="signals"),
                rrb.TextLogView(origin="log", name="keyframes"),
            ),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )


def _set_frame(rec: rr.RecordingStream, frame: int, fps: float) -> None:
    rec.set_time("frame", sequence=frame)
    rec.set_time("time", duration=frame / fps)


def log_keyframes(rec: rr.RecordingStream, kind: str, keyframes: list[int], names: list[str], fps: float,
                  n_frames: int, note: str) -> None:  # fmt: skip
    """One lane of sub-task names, the Phi(t) curve it implies, and a log line per keyframe."""
    for j, frame in enumerate(keyframes):
        _set_frame(rec, frame, fps)
        name = names[j] if j < len(names) else None
        rec.log(f"keyframes/{kind}", rr.StateChange(state=name) if name else rr.StateChange.cleared())
        what = f"starts {name!r}" if name else "ends the task"
        rec.log("log", rr.TextLog(f"{kind} K{j} = frame {frame} {what} {note}".rstrip(), level=rr.TextLogLevel.INFO))
    curve = progress_curve(keyframes, n_frames)
    rec.send_columns(
        f"progress/{kind}",
        indexes=[
            rr.TimeColumn("frame", sequence=np.arange(n_frames)),
            rr.TimeColumn("time", duration=np.arange(n_frames) / fps),
        ],
        columns=rr.Scalars.columns(scalars=curve),
    )


def write_review(
    path: Path,
    episode: dict[str, Any],
    signals: EpisodeSignals,
    decisions: dict[str, Decision | dict],
    size: int = 256,
    stride: int = 1,
) -> Path:
    """Write the recording; `decisions` maps a lane name (proposed, accepted, dataset) to its keyframes."""
    with recording_file(path, APPLICATION, episode["episode_id"]) as rec:
        _log_review(rec, episode, signals, decisions, size, stride)
    return path


def _log_review(rec: rr.RecordingStream, episode: dict[str, Any], signals: EpisodeSignals,
                decisions: dict[str, Decision | dict], size: int, stride: int) -> None:  # fmt: skip
    fps, n = episode["fps"], episode["n_frames"]
    rec.send_blueprint(review_blueprint(episode["views"]))
    frames = list(range(0, n, stride))
    reader = FrameReader(episode)
    for video in episode["videos"]:
        probe = probe_video(video["path"])
        h, w = target_size(probe.height, probe.width, str(size))
        images = reader.read(frames, (h, w), [video["view"]])[video["view"]]
        for frame, image in zip(frames, images, strict=True):
            _set_frame(rec, frame, fps)
            rec.log(f"views/{video['view']}", rr.EncodedImage(contents=encode_jpeg(image, 85), media_type="image/jpeg"))
    index = [rr.TimeColumn("frame", sequence=np.arange(n)), rr.TimeColumn("time", duration=np.arange(n) / fps)]
    energy, _ = visual_energy(signals.visual, fps)
    rec.send_columns("signals/visual_change", indexes=index, columns=rr.Scalars.columns(scalars=energy))
    if signals.gripper is not None:
        rec.send_columns("signals/gripper", indexes=index, columns=rr.Scalars.columns(scalars=signals.gripper))
    if signals.ee_position is not None:
        speed = np.linalg.norm(np.diff(signals.ee_position, axis=0, prepend=signals.ee_position[:1]), axis=1) * fps
        rec.send_columns("signals/ee_speed", indexes=index, columns=rr.Scalars.columns(scalars=speed))
    for kind, decision in decisions.items():
        if isinstance(decision, Decision):
            note = f"({decision.status} by {decision.author}, decision {decision.id})"
            log_keyframes(rec, kind, decision.keyframes, decision.names, fps, n, note)
        else:
            log_keyframes(rec, kind, decision["keyframes"], decision["names"], fps, n, f"({decision['note']})")
