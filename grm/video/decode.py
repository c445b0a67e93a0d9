"""Sequential PyAV decoding of one episode's window of a video file.

Random access per frame (seek + decode for every index) costs a GOP decode per
frame; every reader here walks the video once, front to back.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import av


class VideoDecodeError(RuntimeError):
    """A video could not be opened or decoded; the message names the file and the cause."""


@dataclass(frozen=True)
class VideoSegment:
    """The frames of one episode inside a video file.

    A standalone per-episode file has no bounds and is counted from its first
    frame. A LeRobot v3 file stores many episodes back to back; the episode is
    [from_timestamp, to_timestamp) and frame i is at from_timestamp + i / fps.
    """

    path: str
    from_timestamp: float | None = None
    to_timestamp: float | None = None
    fps: float | None = None

    def __post_init__(self):
        bounded = self.from_timestamp is not None
        if bounded and (self.to_timestamp is None or not self.fps):
            raise ValueError(f"{self.path}: a timestamp window needs to_timestamp and fps")


def iter_segment_frames(segment: VideoSegment) -> Iterator[tuple[int, av.VideoFrame]]:
    """Yield (episode-relative frame index, frame) in presentation order.

    Stops at the end of the episode's window; a consumer may stop earlier.
    """
    try:
        container = av.open(segment.path)
    except FileNotFoundError as exc:
        raise VideoDecodeError(f"{segment.path}: video file not found") from exc
    except (av.error.FFmpegError, OSError) as exc:
        raise VideoDecodeError(f"{segment.path}: cannot open video ({exc})") from exc
    with container:
        if not container.streams.video:
            raise VideoDecodeError(f"{segment.path}: no video stream")
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        last = -1
        try:
            if segment.from_timestamp is None:
                for last, frame in enumerate(container.decode(stream)):
                    yield last, frame
                return
            fps, start, end = segment.fps, segment.from_timestamp, segment.to_timestamp
            half_frame = 0.5 / fps
            if start > 0:
                container.seek(int(start / stream.time_base), stream=stream, backward=True)
            for frame in container.decode(stream):
                if frame.time is None:
                    raise VideoDecodeError(f"{segment.path}: frame without a timestamp; cannot place it")
                if frame.time < start - half_frame:
                    continue
                if frame.time >= end - half_frame:
                    return
                last = round((frame.time - start) * fps)
                yield last, frame
        except av.error.FFmpegError as exc:
            where = f"after frame {last}" if last >= 0 else "at the first frame"
            raise VideoDecodeError(f"{segment.path}: decoding failed {where} ({exc})") from exc


def count_decodable_frames(segment: VideoSegment) -> int:
    """Decode every frame of the segment (catching corrupt data) and count them."""
    return sum(1 for _ in iter_segment_frames(segment))


@dataclass(frozen=True)
class VideoProbe:
    frames: int  # as the container header claims (packets counted when it does not say)
    fps: float | None
    width: int
    height: int


def probe_video(path: str) -> VideoProbe:
    """What a video file's header says, without decoding pixels (of a Parquet file of image rows: see images.py)."""
    from grm.video.images import is_image_rows, probe_image_file  # images.py builds on this module

    if is_image_rows(path):
        return probe_image_file(path)
    try:
        with av.open(path) as container:
            if not container.streams.video:
                raise VideoDecodeError(f"{path}: no video stream")
            stream = container.streams.video[0]
            frames = stream.frames or sum(1 for packet in container.demux(stream) if packet.size)
            fps = float(stream.average_rate) if stream.average_rate else None
            return VideoProbe(frames, fps, stream.codec_context.width, stream.codec_context.height)
    except FileNotFoundError as exc:
        raise VideoDecodeError(f"{path}: video file not found") from exc
    except (av.error.FFmpegError, OSError) as exc:
        raise VideoDecodeError(f"{path}: cannot read video header ({exc})") from exc
