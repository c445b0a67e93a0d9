"""A Rerun recording of one evaluated episode: its views, the predicted hops, every progress curve, the judgment."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from grm.eval.perspectives import Curves, picture_size
from grm.frame_store import encode_jpeg
from grm.video import FrameReader


def write_episode_recording(path: Path, episode: dict[str, Any], curves: Curves, judged: str, size: int = 192) -> Path:
    order = np.argsort(curves.frames)
    frames = [curves.frames[i] for i in order]
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("grm_eval", recording_id=episode["episode_id"])
    rec.save(path)
    rec.send_blueprint(rrb.Blueprint(rrb.Horizontal(
        rrb.Grid(*[rrb.Spatial2DView(origin=f"views/{v}", name=v) for v in episode["views"]]),
        rrb.Vertical(rrb.TimeSeriesView(origin="progress", name="progress"),
                     rrb.TimeSeriesView(origin="hop", name="hop"),
                     rrb.TimeSeriesView(origin="consistency", name="consistency weight"),
                     rrb.StateTimelineView(origin="judgment", name="judgment")),
        column_shares=[3, 2],
    ), collapse_panels=True))  # fmt: skip
    h, w = picture_size(episode, None)
    scale = min(1.0, size / max(h, w))
    pictures = FrameReader(episode).read(frames, (max(2, round(h * scale / 2) * 2), max(2, round(w * scale / 2) * 2)))
    index = [rr.TimeColumn("frame", sequence=frames), rr.TimeColumn("time", duration=np.array(frames) / episode["fps"])]
    for view, images in pictures.items():
        for frame, image in zip(frames, images, strict=True):
            rec.set_time("frame", sequence=frame)
            rec.set_time("time", duration=frame / episode["fps"])
            rec.log(f"views/{view}", rr.EncodedImage(contents=encode_jpeg(image, 85), media_type="image/jpeg"))
    for name, values in curves.progress.items():
        rec.send_columns(f"progress/{name}", indexes=index, columns=rr.Scalars.columns(scalars=values[order]))
    rec.send_columns("consistency/w", indexes=index, columns=rr.Scalars.columns(scalars=curves.weights[order]))
    hops = {"forward": curves.hops.forward, "backward": curves.hops.backward,
            "incremental": np.concatenate([[0.0], curves.hops.incremental])}  # fmt: skip
    for name, values in hops.items():
        rec.send_columns(f"hop/{name}", indexes=index, columns=rr.Scalars.columns(scalars=np.asarray(values)[order]))
    rec.set_time("frame", sequence=frames[0])
    rec.set_time("time", duration=frames[0] / episode["fps"])
    rec.log("judgment", rr.StateChange(state=f"{judged} (outcome: {episode['outcome']})"))
    rec.disconnect()
    return path
