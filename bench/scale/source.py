"""The synthetic raw source: per-camera videos in the authors' layout, written, then ingested and labelled."""

from __future__ import annotations

import argparse
import json
import math
from pathlib import Path

import av
import cv2
import numpy as np
from rich.console import Console

from grm.authors_format import keyframe_segments_json
from grm.corpus import Corpus
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.pipeline.ingest.source import SourceSpec
from grm.pipeline.keyframes import build_keyframes
from grm.pipeline.sample import build_states
from tests.builders import write_video

CAMERAS = (("cam_high", "top"), ("cam_left_wrist", "left_wrist"), ("cam_right_wrist", "right_wrist"))


def camera_frames(n: int, tag: int, height: int, width: int) -> list[np.ndarray]:
    """A textured scene the camera pans over, with a moving block: real work for the codec, cheap to make."""
    rng = np.random.default_rng(tag)
    wide = width + 2 * n
    texture = cv2.resize(rng.integers(0, 256, (height // 8, wide // 8, 3), dtype=np.uint8), (wide, height))
    frames = []
    for i in range(n):
        image = np.ascontiguousarray(texture[:, 2 * i : 2 * i + width])
        x, y = (7 * i) % (width - 40), height // 2 + int(height / 4 * math.sin(i / 15))
        cv2.rectangle(image, (x, y - 20), (x + 40, y + 20), (255, 60 * tag % 256, 40), -1)
        frames.append(image)
    return frames


def write_h264(path: Path, frames: list[np.ndarray], fps: int) -> None:
    """H.264 (libx264 defaults, yuv420p), as robot recorders write and the authors' example videos are."""
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.height, stream.width = frames[0].shape[:2]
        stream.pix_fmt = "yuv420p"
        for image in frames:
            container.mux(stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")))
        container.mux(stream.encode())


def write_raw_source(root: Path, args: argparse.Namespace) -> Path:
    """Episodes in the authors' raw layout: one mp4 per camera, annotated_keyframes.json, task_instruction.json."""
    root.mkdir(parents=True)
    (root / "task_instruction.json").write_text(json.dumps(["stack the blocks", "put one block on the other"]))
    frames = args.video_frames
    for e in range(args.video_episodes):
        n = frames + (37 * e) % (frames // 2 + 1) - frames // 4  # lengths spread +-25% around `frames`
        episode = root / f"episode_{e:04d}"
        episode.mkdir()
        for c, (camera, _) in enumerate(CAMERAS[: args.cameras]):
            images = camera_frames(n, e * args.cameras + c, args.height, args.width)
            if args.codec == "h264":
                write_h264(episode / f"{camera}.mp4", images, fps=15)
            else:
                write_video(episode / f"{camera}.mp4", images, fps=15)
        keyframes = keyframe_segments_json([0, n // 3, 2 * n // 3, n - 1], ["reach", "grasp", "place"])
        (episode / "annotated_keyframes.json").write_text(json.dumps(keyframes))
    return root


def labelled_raw_source(args: argparse.Namespace, tmp: Path, console: Console) -> Corpus:
    """The synthetic raw source written, ingested, keyframed and sampled (untimed)."""
    console.print(
        f"[dim]· writing the raw source: {args.video_episodes} episodes x {args.cameras} cameras x "
        f"~{args.video_frames} frames, {args.codec} {args.width}x{args.height}[/]"
    )
    raw = write_raw_source(tmp / "raw", args)
    spec = SourceSpec(name="blocks", format="raw_video", root=raw, views=dict(CAMERAS[: args.cameras]))
    corpus = Corpus(tmp / "labelled")
    ingest(corpus, [spec], IngestOptions())
    build_keyframes(corpus)
    build_states(corpus)
    return corpus
