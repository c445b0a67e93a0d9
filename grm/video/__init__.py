"""Decoding episode videos: sequential PyAV reads and the per-episode frame reader."""

from grm.video.decode import (
    VideoDecodeError,
    VideoProbe,
    VideoSegment,
    count_decodable_frames,
    iter_segment_frames,
    probe_video,
)
from grm.video.reader import FrameReader, FrameReadError

__all__ = [
    "FrameReadError",
    "FrameReader",
    "VideoDecodeError",
    "VideoProbe",
    "VideoSegment",
    "count_decodable_frames",
    "iter_segment_frames",
    "probe_video",
]
