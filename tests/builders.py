"""Build real test sources: LeRobot v3 datasets with lerobot's own writer, raw videos with OpenCV.

Every frame carries its identity in its pixels (frame index as the gray level of
the left half, a per-camera colour on the right half), so tests can check that
the frame decoded is the frame that was written, within codec loss.
"""

from __future__ import annotations

import json
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pytest

FIXTURE = Path(__file__).resolve().parents[1].parent / "shared" / "data" / "robo-dopamine-example"
CATALOGS = Path(__file__).resolve().parents[1] / "catalogs"
HEIGHT, WIDTH = 48, 64
requires_fixture = pytest.mark.skipif(
    not FIXTURE.is_dir(), reason=f"real fixture not found at {FIXTURE} (the project expects ../shared/data beside it)"
)


def frame_level(frame: int) -> int:
    return 16 + (7 * frame) % 224


def camera_color(tag: int) -> tuple[int, int, int]:
    return ((70 * tag + 40) % 256, (150 + 50 * tag) % 256, (220 - 60 * tag) % 256)


def pattern(frame: int, tag: int, height: int = HEIGHT, width: int = WIDTH) -> np.ndarray:
    image = np.empty((height, width, 3), np.uint8)
    image[:, : width // 2] = frame_level(frame)
    image[:, width // 2 :] = camera_color(tag)
    return image


def assert_shows(image: np.ndarray, frame: int, tag: int, tolerance: float = 8.0) -> None:
    """The decoded image is frame `frame` of camera `tag` (codec loss allowed)."""
    w = image.shape[1]
    left = image[:, 2 : w // 2 - 2].reshape(-1, 3).mean(axis=0)
    right = image[:, w // 2 + 2 : -2].reshape(-1, 3).mean(axis=0)
    assert np.abs(left - frame_level(frame)).max() < tolerance, f"expected frame {frame}, left half {left}"
    assert np.abs(right - camera_color(tag)).max() < tolerance, f"expected camera {tag}, right half {right}"


def video_feature(height: int = HEIGHT, width: int = WIDTH, dtype: str = "video") -> dict:
    return {"dtype": dtype, "shape": (height, width, 3), "names": ["height", "width", "channels"]}


def build_lerobot(
    root: Path,
    cameras: list[str],
    episodes: list[dict[str, Any]],
    fps: int = 10,
    extra_features: dict[str, dict] | None = None,
    use_videos: bool = True,
) -> Path:
    """A LeRobot v3.0 dataset written by lerobot itself.

    Each episode dict has `length`, `task` and optionally `columns`: {feature: fn(frame) -> value}.
    Camera c of episode e shows pattern(frame, tag=e * len(cameras) + c). Without `use_videos`
    the cameras are `image` features: PNGs embedded in the data parquet rows.
    """
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = {camera: video_feature(dtype="video" if use_videos else "image") for camera in cameras}
    features["observation.state"] = {"dtype": "float32", "shape": (2,), "names": None}
    features["action"] = {"dtype": "float32", "shape": (2,), "names": None}
    features.update(extra_features or {})
    dataset = LeRobotDataset.create(
        repo_id="test/dataset", fps=fps, features=features, root=root, use_videos=use_videos
    )
    for e, episode in enumerate(episodes):
        columns: dict[str, Callable[[int], Any]] = episode.get("columns", {})
        for i in range(episode["length"]):
            frame = {camera: pattern(i, e * len(cameras) + c) for c, camera in enumerate(cameras)}
            frame["observation.state"] = np.array([i, e], np.float32)
            frame["action"] = np.array([e, i], np.float32)
            frame["task"] = episode["task"]
            frame.update({key: fn(i) for key, fn in columns.items()})
            dataset.add_frame(frame)
        dataset.save_episode()
    dataset.finalize()
    return root


def write_video(path: Path, frames: list[np.ndarray], fps: int = 15) -> None:
    height, width = frames[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"mp4v"), fps, (width, height))
    for frame in frames:
        writer.write(cv2.cvtColor(frame, cv2.COLOR_RGB2BGR))
    writer.release()


def progress_pattern(frame: int, length: int, tag: int) -> np.ndarray:
    """A picture whose brightness grows with the episode's progress (something a model can learn from)."""
    image = pattern(0, tag)
    image[:, : WIDTH // 2] = 16 + round(200 * frame / max(length - 1, 1))
    return image


def build_raw(
    root: Path,
    lengths: dict[str, int],
    cameras: tuple[str, ...] = ("cam_high", "cam_left_wrist"),
    tasks: list[str] | None = None,
    fps: int = 15,
    progress_visible: bool = False,
) -> Path:
    """Episodes in the authors' raw layout, two keyframe segments each.

    Camera c shows pattern(frame, tag=c), or with `progress_visible` a brightness that grows with progress.
    """
    root.mkdir(parents=True, exist_ok=True)
    (root / "task_instruction.json").write_text(json.dumps(tasks or ["stack the cups", "put one cup on the other"]))
    for name, length in lengths.items():
        episode = root / name
        episode.mkdir()
        for c, camera in enumerate(cameras):
            frames = [progress_pattern(i, length, c) if progress_visible else pattern(i, c) for i in range(length)]
            write_video(episode / f"{camera}.mp4", frames, fps)
        half = length // 2
        segments = [
            {"anotation": "reach", "start_frame_id": 0, "end_frame_id": half},
            {"anotation": "place", "start_frame_id": half, "end_frame_id": length - 1},
        ]
        (episode / "annotated_keyframes.json").write_text(json.dumps(segments))
    return root


def copy_tree(src: Path, dst: Path) -> Path:
    shutil.copytree(src, dst)
    for path in dst.rglob("*"):
        path.chmod(0o755 if path.is_dir() else 0o644)
    return dst


def corrupt_middle(path: Path, nbytes: int = 20000) -> None:
    """Overwrite bytes in the middle of a file with garbage (a bad disk block, a broken copy)."""
    data = bytearray(path.read_bytes())
    mid = len(data) // 2
    data[mid : mid + nbytes] = np.random.default_rng(0).integers(0, 256, nbytes, dtype=np.uint8).tobytes()
    path.write_bytes(bytes(data))


def reencode_shorter(path: Path, drop_last: int) -> None:
    """Rewrite a LeRobot video file without its last frames (a camera that stopped early)."""
    import av

    with av.open(str(path)) as src:
        stream = src.streams.video[0]
        rate = stream.average_rate
        frames = [f.to_ndarray(format="rgb24") for f in src.decode(stream)]
    tmp = path.with_suffix(".tmp.mp4")
    with av.open(str(tmp), "w") as dst:
        out = dst.add_stream("libsvtav1", rate=rate)
        out.width, out.height, out.pix_fmt = frames[0].shape[1], frames[0].shape[0], "yuv420p"
        for image in frames[:-drop_last]:
            for packet in out.encode(av.VideoFrame.from_ndarray(image, format="rgb24")):
                dst.mux(packet)
        for packet in out.encode():
            dst.mux(packet)
    tmp.replace(path)


def write_empty_video(path: Path) -> None:
    """An MP4 whose recorder never got a frame: a valid container header, no samples."""
    import av

    with av.open(str(path), "w") as container:
        stream = container.add_stream("mpeg4", rate=15)
        stream.width, stream.height, stream.pix_fmt = WIDTH, HEIGHT, "yuv420p"
        container.start_encoding()
