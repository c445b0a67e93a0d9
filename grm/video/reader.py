"""The frame reader every stage uses: RGB frames of one episode, per view, at a requested size."""

from __future__ import annotations

from collections.abc import Iterator, Mapping, Sequence
from typing import Any

import av
import numpy as np
from av.video.reformatter import Interpolation

from grm.video.decode import (
    VideoDecodeError,
    VideoProbe,
    VideoSegment,
    iter_segment_frames,
    iter_wanted_frames,
    probe_video,
)
from grm.video.images import ImageRows, is_image_rows, iter_image_frames, probe_image_rows

Source = VideoSegment | ImageRows


def view_source(video: Mapping[str, Any], fps: float) -> Source:
    """Where one view's frames live, from an item of an episode's `videos`."""
    if is_image_rows(video["path"]):
        return ImageRows(video["path"], video["camera"], video["from_timestamp"], video["to_timestamp"], fps)
    bounded = video["from_timestamp"] is not None
    return VideoSegment(video["path"], video["from_timestamp"], video["to_timestamp"], fps if bounded else None)


def iter_frames(source: Source, wanted: np.ndarray | None = None) -> Iterator[tuple[int, av.VideoFrame]]:
    """At least the sorted `wanted` frames (default: all) of a view, in order.

    A video is walked front to back, decoding only the wanted frames and those they depend on
    (bit-identical to a full decode: grm/video/decode.py); of image rows only the wanted pictures are decoded.
    """
    if isinstance(source, ImageRows):
        return iter_image_frames(source, wanted)
    if wanted is None:
        return iter_segment_frames(source)
    return iter_wanted_frames(source, wanted)


def count_decodable(source: Source) -> int:
    """Decode every frame of a view (catching corrupt data) and count them."""
    return sum(1 for _ in iter_frames(source))


class FrameReadError(RuntimeError):
    """Frames of an episode could not be read; the message names the episode, view and cause."""


class FrameReader:
    """Reads frames of one episode (a row of `episodes.parquet`, as a dict).

    Each view's video is read once, front to back, up to the last requested frame,
    decoding only the requested frames and the frames they reference (the same
    pixels as a full decode); a view stored as image rows decodes the requested pictures only. Only the
    requested frames are converted to RGB and resized, the same way for both.
    """

    def __init__(self, episode: Mapping[str, Any]):
        self.episode_id: str = episode["episode_id"]
        self.n_frames: int = episode["n_frames"]
        self.fps: float = episode["fps"]
        self._segments = {v["view"]: view_source(v, self.fps) for v in episode["videos"]}

    @property
    def views(self) -> list[str]:
        return list(self._segments)

    def frame_size(self, view: str) -> tuple[int, int]:
        """(height, width) the view's frames are stored at."""
        if view not in self._segments:
            raise FrameReadError(f"{self.episode_id}: no view {view!r} (has {self.views})")
        source = self._segments[view]
        try:
            probe: VideoProbe = probe_image_rows(source) if isinstance(source, ImageRows) else probe_video(source.path)
        except VideoDecodeError as exc:
            raise FrameReadError(f"{self.episode_id} view {view}: {exc}") from exc
        return probe.height, probe.width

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
            for index, frame in iter_frames(self._segments[view], unique):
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
            f"(it holds fewer frames than the episode's {self.n_frames})"
        )
