"""The frame reader every stage uses: RGB frames of one episode, per view, at a requested size."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from av.video.reformatter import Interpolation

from grm.video.decode import VideoDecodeError, VideoSegment, iter_segment_frames


class FrameReadError(RuntimeError):
    """Frames of an episode could not be read; the message names the episode, view and cause."""


class FrameReader:
    """Reads frames of one episode (a row of `episodes.parquet`, as a dict).

    Each view's video is decoded once, front to back, up to the last requested
    frame; only the requested frames are converted to RGB and resized.
    """

    def __init__(self, episode: Mapping[str, Any]):
        self.episode_id: str = episode["episode_id"]
        self.n_frames: int = episode["n_frames"]
        self.fps: float = episode["fps"]
        self._segments = {
            v["view"]: VideoSegment(
                path=v["path"],
                from_timestamp=v["from_timestamp"],
                to_timestamp=v["to_timestamp"],
                fps=self.fps if v["from_timestamp"] is not None else None,
            )
            for v in episode["videos"]
        }

    @property
    def views(self) -> list[str]:
        return list(self._segments)

    def read(
        self,
        frames: Sequence[int],
        size: tuple[int, int] | None = None,
        views: Sequence[str] | None = None,
    ) -> dict[str, np.ndarray]:
        """Return {view: uint8 array (len(frames), H, W, 3)} in the order `frames` were asked.

        `frames` may be unsorted and repeat; `size` is (height, width), None keeps
        the stored resolution; `views` defaults to every view of the episode.
        """
        wanted = np.asarray(frames, dtype=np.int64)
        if wanted.ndim != 1:
            raise FrameReadError(f"{self.episode_id}: frames must be a flat sequence of indices")
        bad = wanted[(wanted < 0) | (wanted >= self.n_frames)]
        if bad.size:
            raise FrameReadError(
                f"{self.episode_id}: frame(s) {bad[:5].tolist()} outside the episode (0..{self.n_frames - 1})"
            )
        views = self.views if views is None else list(views)
        unknown = [v for v in views if v not in self._segments]
        if unknown:
            raise FrameReadError(f"{self.episode_id}: no view(s) {unknown} (has {self.views})")
        unique, order = np.unique(wanted, return_inverse=True)
        in_order = len(unique) == len(wanted) and bool(np.all(unique == wanted))
        out = {}
        for view in views:
            images = self._read_view(view, unique, size)
            out[view] = images if in_order else images[order]
        return out

    def _read_view(self, view: str, unique: np.ndarray, size: tuple[int, int] | None) -> np.ndarray:
        reformat: dict[str, Any] = {"format": "rgb24"}
        if size is not None:
            reformat.update(height=size[0], width=size[1], interpolation=Interpolation.AREA)
        if unique.size == 0:
            return np.zeros((0, *(size or (0, 0)), 3), np.uint8)
        images: np.ndarray | None = None
        found = 0
        target = int(unique[0])
        try:
            for index, frame in iter_segment_frames(self._segments[view]):
                if index < target:
                    continue
                if index > target:  # the video skipped a frame we need
                    break
                image = frame.to_ndarray(**reformat)
                if images is None:
                    images = np.empty((len(unique), *image.shape), np.uint8)
                images[found] = image
                found += 1
                if found == len(unique):
                    return images
                target = int(unique[found])
        except VideoDecodeError as exc:
            raise FrameReadError(f"{self.episode_id} view {view}: {exc}") from exc
        raise FrameReadError(
            f"{self.episode_id} view {view}: frame {target} not found in {self._segments[view].path} "
            f"(the video holds fewer frames than the episode's {self.n_frames})"
        )
