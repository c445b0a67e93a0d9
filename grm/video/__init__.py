"""Reading episode frames: sequential PyAV video reads, image rows of LeRobot `image` features, the frame reader."""

from grm.video.decode import (
    VideoDecodeError,
    VideoProbe,
    VideoSegment,
    count_decodable_frames,
    iter_segment_frames,
    iter_wanted_frames,
    probe_video,
)
from grm.video.images import ImageRows, is_image_rows
from grm.video.reader import FrameReader, FrameReadError, Source, count_decodable, view_source

__all__ = [
    "FrameReadError",
    "FrameReader",
    "ImageRows",
    "Source",
    "VideoDecodeError",
    "VideoProbe",
    "VideoSegment",
    "count_decodable",
    "count_decodable_frames",
    "is_image_rows",
    "iter_segment_frames",
    "iter_wanted_frames",
    "probe_video",
    "view_source",
]
