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
from grm.segments import keyframes_from_segments
from grm.video import FrameReader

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


def review_blueprint(views: list[str], web: bool = False) -> rrb.Blueprint:
    """Views left, lanes and plots right; `web`: paused on the frame timeline, time panel open for scrubbing."""
    panels = []
    if web:
        panels = [rrb.TimePanel(state="expanded", timeline="frame", play_state="paused"),
                  rrb.BlueprintPanel(state="collapsed"), rrb.SelectionPanel(state="collapsed")]  # fmt: skip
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
        *panels,
        collapse_panels=not web,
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


def plotted_signals(signals: EpisodeSignals) -> dict[str, np.ndarray]:
    """What the review plots per frame: visual change energy, gripper opening, end-effector speed."""
    plotted = {"visual_change": visual_energy(signals.visual, signals.fps)[0]}
    if signals.gripper is not None:
        plotted["gripper"] = signals.gripper
    if signals.ee_position is not None:
        position = signals.ee_position
        plotted["ee_speed"] = np.linalg.norm(np.diff(position, axis=0, prepend=position[:1]), axis=1) * signals.fps
    return plotted


def review_lanes(episode: dict[str, Any], history: list[Decision]) -> dict[str, Decision | dict]:
    """The keyframe sets a review shows: the latest proposal, the latest accepted decision, the dataset's."""
    lanes: dict[str, Decision | dict] = {}
    for status, lane in (("proposed", "proposed"), ("accepted", "accepted")):
        found = [d for d in history if d.status == status]
        if found:
            lanes[lane] = found[-1]
    if episode["dataset_keyframes"]:
        keyframes, names = keyframes_from_segments(episode["dataset_keyframes"], episode["n_frames"])
        lanes["dataset"] = {"keyframes": keyframes, "names": names, "note": episode["keyframes_source"]}
    return lanes


def write_review(
    path: Path,
    episode: dict[str, Any],
    signals: EpisodeSignals,
    decisions: dict[str, Decision | dict],
    size: int = 256,
    stride: int = 1,
    web: bool = False,
) -> Path:
    """Write the recording; `decisions` maps a lane name (proposed, accepted, dataset) to its keyframes."""
    with recording_file(path, APPLICATION, episode["episode_id"]) as rec:
        _log_review(rec, episode, signals, decisions, size, stride, web)
    return path


def _log_review(rec: rr.RecordingStream, episode: dict[str, Any], signals: EpisodeSignals,
                decisions: dict[str, Decision | dict], size: int, stride: int, web: bool) -> None:  # fmt: skip
    fps, n = episode["fps"], episode["n_frames"]
    rec.send_blueprint(review_blueprint(episode["views"], web))
    frames = list(range(0, n, stride))
    reader = FrameReader(episode)
    for video in episode["videos"]:
        h, w = target_size(*reader.frame_size(video["view"]), str(size))
        images = reader.read(frames, (h, w), [video["view"]])[video["view"]]
        for frame, image in zip(frames, images, strict=True):
            _set_frame(rec, frame, fps)
            rec.log(f"views/{video['view']}", rr.EncodedImage(contents=encode_jpeg(image, 85), media_type="image/jpeg"))
    index = [rr.TimeColumn("frame", sequence=np.arange(n)), rr.TimeColumn("time", duration=np.arange(n) / fps)]
    for name, values in plotted_signals(signals).items():
        rec.send_columns(f"signals/{name}", indexes=index, columns=rr.Scalars.columns(scalars=values))
    for kind, decision in decisions.items():
        if isinstance(decision, Decision):
            note = f"({decision.status} by {decision.author}, decision {decision.id})"
            log_keyframes(rec, kind, decision.keyframes, decision.names, fps, n, note)
        else:
            log_keyframes(rec, kind, decision["keyframes"], decision["names"], fps, n, f"({decision['note']})")
