"""Pictures stored as encoded images (PNG, JPEG) in a Parquet column: LeRobot's `image` features.

A LeRobot dataset made with `use_videos=False` embeds every camera frame in its data
Parquet rows. Such a file is read like a v3 video file whose frames are its rows at
the dataset's fps: an episode is the [from_timestamp, to_timestamp) window of it, so
row r of the file is at r / fps. Frames come out as `av.VideoFrame`s, so every
consumer converts and resizes them exactly as it does decoded video.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import av
import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from grm.video.decode import VideoDecodeError, VideoProbe

IMAGE_ROWS_SUFFIX = ".parquet"  # a view whose path ends so holds image rows; any other path is a video


def is_image_rows(path: str) -> bool:
    return path.endswith(IMAGE_ROWS_SUFFIX)


@dataclass(frozen=True)
class ImageRows:
    """The pictures of one episode in column `column` of the Parquet file `path`."""

    path: str
    column: str
    from_timestamp: float
    to_timestamp: float
    fps: float

    @property
    def start(self) -> int:
        return round(self.from_timestamp * self.fps)

    @property
    def stop(self) -> int:
        return round(self.to_timestamp * self.fps)


def _holds_images(kind: pa.DataType) -> bool:
    return pa.types.is_binary(kind) or pa.types.is_struct(kind) and kind.get_field_index("bytes") >= 0


def _open(path: str) -> pq.ParquetFile:
    try:
        return pq.ParquetFile(path)
    except FileNotFoundError as exc:
        raise VideoDecodeError(f"{path}: image rows file not found") from exc
    except (OSError, pa.ArrowException) as exc:
        raise VideoDecodeError(f"{path}: cannot open the Parquet file of image rows ({exc})") from exc


def _row_groups(parquet: pq.ParquetFile, first: int, last: int) -> tuple[list[int], int]:
    """The row groups holding file rows first..last, and the file row where the first of them starts."""
    sizes = np.array([parquet.metadata.row_group(g).num_rows for g in range(parquet.metadata.num_row_groups)])
    ends = np.cumsum(sizes)
    if not sizes.size or last >= ends[-1]:
        raise VideoDecodeError(f"holds {ends[-1] if sizes.size else 0} rows, fewer than the {last + 1} needed")
    lo, hi = (int(np.searchsorted(ends, row, side="right")) for row in (first, last))
    return list(range(lo, hi + 1)), int(ends[lo] - sizes[lo])


def _read_rows(rows: ImageRows, wanted: np.ndarray) -> tuple[pa.Array, np.ndarray | None, int]:
    """(encoded images, frame_index values or None, file row of their first element) covering `wanted`."""
    parquet = _open(rows.path)
    schema = parquet.schema_arrow
    if rows.column not in schema.names or not _holds_images(schema.field(rows.column).type):
        raise VideoDecodeError(f"{rows.path}: no image column {rows.column!r}")
    columns = [rows.column] + (["frame_index"] if "frame_index" in parquet.schema_arrow.names else [])
    try:
        groups, begin = _row_groups(parquet, rows.start + int(wanted[0]), rows.start + int(wanted[-1]))
        table = parquet.read_row_groups(groups, columns=columns)
    except VideoDecodeError as exc:
        raise VideoDecodeError(f"{rows.path}: {exc}") from exc
    except (OSError, pa.ArrowException) as exc:
        raise VideoDecodeError(f"{rows.path}: cannot read column {rows.column!r} ({exc})") from exc
    images = table.column(rows.column).combine_chunks()
    if pa.types.is_struct(images.type):  # the Hugging Face `Image` feature: {bytes, path}; lerobot embeds bytes
        images = images.field("bytes")
    frame_index = table.column("frame_index").to_numpy() if "frame_index" in columns else None
    return images, frame_index, begin


def decode_image(data: bytes | None, where: str) -> av.VideoFrame:
    if not data:
        raise VideoDecodeError(f"{where}: no image bytes (only pictures embedded in the rows are read)")
    image = cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise VideoDecodeError(f"{where}: not a decodable PNG/JPEG image")
    return av.VideoFrame.from_ndarray(cv2.cvtColor(image, cv2.COLOR_BGR2RGB), format="rgb24")


def iter_image_frames(rows: ImageRows, wanted: Sequence[int] | None = None) -> Iterator[tuple[int, av.VideoFrame]]:
    """Yield (episode-relative frame index, frame) for the sorted `wanted` frames (default: all), in order.

    Only the wanted rows are decoded. A row whose `frame_index` is not its place in the
    episode means the window points at the wrong rows: an error, never a wrong picture.
    """
    wanted = np.arange(rows.stop - rows.start) if wanted is None else np.asarray(wanted, np.int64)
    if wanted.size == 0:
        return
    images, frame_index, begin = _read_rows(rows, wanted)
    for frame in wanted.tolist():
        at = rows.start + frame - begin
        where = f"{rows.path} row {rows.start + frame} column {rows.column!r}"
        if frame_index is not None and frame_index[at] != frame:
            raise VideoDecodeError(f"{where}: holds frame_index {frame_index[at]}, expected frame {frame}")
        yield frame, decode_image(images[at].as_py(), where)


def probe_image_rows(rows: ImageRows) -> VideoProbe:
    """Frame count of the window and the size of its first picture."""
    frames = rows.stop - rows.start
    if frames <= 0:
        raise VideoDecodeError(f"{rows.path}: column {rows.column!r} holds no rows for the episode")
    _, first = next(iter_image_frames(rows, [0]))
    return VideoProbe(frames, rows.fps, first.width, first.height)


def probe_image_file(path: str) -> VideoProbe:
    """What `probe_video` says of a Parquet file of image rows: its rows, and the size of its first image column.

    The cameras of one dataset may differ in size: `FrameReader.frame_size` is exact per view.
    """
    parquet = _open(path)
    for field in parquet.schema_arrow:
        if _holds_images(field.type):
            rows = parquet.metadata.num_rows
            probe = probe_image_rows(ImageRows(path, field.name, 0.0, min(rows, 1), 1.0))  # the first row only
            return VideoProbe(rows, None, probe.width, probe.height)
    raise VideoDecodeError(f"{path}: no image column")
