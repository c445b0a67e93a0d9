"""Sequential PyAV decoding of one episode's window of a video file.

Random access per frame (seek + decode for every index) costs a GOP decode per
frame; every reader here walks the video once, front to back. `iter_wanted_frames`
walks it once too, but decodes only the wanted frames and the frames they depend
on (see its docstring for why the pixels are a full decode's).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator, Sequence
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
    container, stream = _open(segment)
    with container:
        last = -1
        try:
            if segment.from_timestamp is None:
                for last, frame in enumerate(container.decode(stream)):
                    yield last, frame
                return
            fps, start, end = segment.fps, segment.from_timestamp, segment.to_timestamp
            half_frame = 0.5 / fps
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


# ---- decoding only what the wanted frames need ---------------------------------------------------------------------

# Decoders whose skip_frame=NONREF drops exactly the frames no other frame references (switched per packet: a frame
# thread copies the setting when the packet is submitted). Other decoders decode everything they are sent.
SKIPS_NONREF = frozenset({"h264", "hevc", "mpeg1video", "mpeg2video", "mpeg4"})
# Codecs whose key packets, when no later packet shows before them, start a fresh decode that is bit-identical to
# decoding from the start: an IDR picture (H.264, H.265: checked in the packet's NAL units) or a key frame that
# refreshes every reference (AV1, VP8, VP9, MPEG-4 part 2 I-VOP: its trailing frames reference it and later only).
RESTARTS_AT_KEY = frozenset({"av1", "libdav1d", "libaom-av1", "vp8", "vp9", "libvpx", "libvpx-vp9", "mpeg4"})


def _h264_slice(header: int) -> int | None:
    kind = header & 0x1F
    return kind if kind in (1, 5) else None  # coded slice, IDR slice


def _hevc_slice(header: int) -> int | None:
    kind = (header >> 1) & 0x3F
    return kind if kind < 32 else None  # VCL NAL units


_SLICES = {"h264": (_h264_slice, {5}), "hevc": (_hevc_slice, {19, 20})}  # IDR only (an H.265 CRA has RASL frames)

_log = logging.getLogger(__name__)
_said: set[str] = set()


def _say_once(reason: str, path: str) -> None:
    if reason not in _said:
        _said.add(reason)
        _log.warning("%s: decoding every frame of videos with %s (said once)", path, reason)


class _Inexact(Exception):
    """The decoder did not do what the plan assumed; the caller falls back to a full decode."""


@dataclass(frozen=True)
class _Packet:
    pts: int
    restart: bool  # a fresh decode may begin here


def _nal_units(data: bytes, length_size: int | None) -> Iterator[int]:
    """First header byte of each NAL unit: length-prefixed (MP4 avcC/hvcC) or Annex B start codes."""
    if length_size:
        i = 0
        while i + length_size < len(data):
            n = int.from_bytes(data[i : i + length_size], "big")
            yield data[i + length_size]
            i += length_size + n
        return
    i = data.find(b"\x00\x00\x01")
    while 0 <= i < len(data) - 3:
        yield data[i + 3]
        i = data.find(b"\x00\x00\x01", i + 3)


def _length_size(codec: str, extradata: bytes | None) -> int | None:
    if not extradata or extradata[:1] != b"\x01":  # Annex B in the packets
        return None
    if codec == "h264" and len(extradata) > 4:
        return (extradata[4] & 3) + 1
    if codec == "hevc" and len(extradata) > 21:
        return (extradata[21] & 3) + 1
    return None


def _is_idr(codec: str, data: bytes, length_size: int | None) -> bool:
    kind_of, idr = _SLICES[codec]
    slices = [k for h in _nal_units(data, length_size) if (k := kind_of(h)) is not None]
    return bool(slices) and all(k in idr for k in slices)


def _open(segment: VideoSegment):
    """The container and its video stream, positioned where the full decode starts (the keyframe before a window)."""
    try:
        container = av.open(segment.path)
    except FileNotFoundError as exc:
        raise VideoDecodeError(f"{segment.path}: video file not found") from exc
    except (av.error.FFmpegError, OSError) as exc:
        raise VideoDecodeError(f"{segment.path}: cannot open video ({exc})") from exc
    if not container.streams.video:
        container.close()
        raise VideoDecodeError(f"{segment.path}: no video stream")
    stream = container.streams.video[0]
    stream.thread_type = "AUTO"
    if segment.from_timestamp:
        try:
            container.seek(int(segment.from_timestamp / stream.time_base), stream=stream, backward=True)
        except av.error.FFmpegError as exc:
            container.close()
            raise VideoDecodeError(f"{segment.path}: decoding failed at the first frame (seek: {exc})") from exc
    return container, stream


def _demux_plan(segment: VideoSegment) -> tuple[list[_Packet], dict[int, int]]:
    """Every packet of the segment in decode order, and {pts: episode frame index} of the frames it shows."""
    container, stream = _open(segment)
    with container:
        codec = stream.codec_context.name
        length_size = _length_size(codec, stream.codec_context.extradata)
        packets: list[_Packet] = []
        shown: list[int] = []
        tb = stream.time_base
        end_pts = None if segment.from_timestamp is None else segment.to_timestamp / tb
        for packet in container.demux(stream):
            if not packet.size:
                continue
            if packet.pts is None:
                raise _Inexact("packets without timestamps")
            restart = False
            if packet.is_keyframe:
                restart = _is_idr(codec, bytes(packet), length_size) if codec in _SLICES else codec in RESTARTS_AT_KEY
            packets.append(_Packet(packet.pts, restart))
            if not packet.is_discard:
                shown.append(packet.pts)
            if end_pts is not None and packet.dts is not None and packet.dts >= end_pts:
                break  # decode order: every later packet shows after the window
    if len(set(shown)) != len(shown):
        raise _Inexact("packets with repeated timestamps")
    # A key packet is no place to restart when a later packet shows before it (open GOP: leading pictures).
    earliest_after = None
    for i in range(len(packets) - 1, -1, -1):
        p = packets[i]
        if p.restart and earliest_after is not None and earliest_after < p.pts:
            packets[i] = _Packet(p.pts, False)
        earliest_after = p.pts if earliest_after is None else min(earliest_after, p.pts)
    if segment.from_timestamp is None:
        return packets, {pts: i for i, pts in enumerate(sorted(shown))}
    fps, start, end = segment.fps, segment.from_timestamp, segment.to_timestamp
    half, index = 0.5 / fps, {}
    for pts in shown:
        t = float(pts * tb)
        if start - half <= t < end - half:
            index[pts] = round((t - start) * fps)
    return packets, index


def decode_spans(packets: list[_Packet], needed: set[int]) -> list[tuple[int, int]]:
    """[first, last] packet positions (decode order) to decode: from the restart before each needed packet to it."""
    spans: list[tuple[int, int]] = []
    restart = 0
    for i, p in enumerate(packets):
        if p.restart:
            restart = i
        if p.pts in needed:
            if spans and spans[-1][0] == restart:
                spans[-1] = (restart, i)
            else:
                spans.append((restart, i))
    return spans


def _decode_sparse(segment: VideoSegment, wanted: set[int], progress: list[int]) -> Iterator[tuple[int, av.VideoFrame]]:
    packets, index = _demux_plan(segment)
    needed = {pts for pts, i in index.items() if i in wanted}
    if not needed:
        return
    spans = decode_spans(packets, needed)
    known = {p.pts for p in packets}
    pending = set(needed)

    def take(frames) -> Iterator[tuple[int, av.VideoFrame]]:
        for frame in frames:
            if frame.pts not in known:
                raise _Inexact(f"the decoder made a frame at pts {frame.pts} that no packet has")
            if frame.pts in pending:
                pending.discard(frame.pts)
                progress[0] = index[frame.pts]
                yield index[frame.pts], frame

    container, stream = _open(segment)
    # Slice threads only: a frame-threaded decoder that logs from its threads (corrupt input) while PyAV's Python
    # log callback is installed deadlocks when it is freed (avcodec_free_context under the GIL); same pixels.
    stream.thread_type = "SLICE"
    with container:
        ctx = stream.codec_context
        skips = ctx.name in SKIPS_NONREF
        position, span = -1, 0
        for packet in container.demux(stream):
            if not packet.size:
                continue
            position += 1
            if position >= len(packets) or packet.pts != packets[position].pts:
                raise _Inexact("the second read of the packets differs from the first")
            first, last = spans[span]
            if position < first:
                continue
            ctx.skip_frame = "DEFAULT" if (packet.pts in needed or not skips) else "NONREF"
            yield from take(ctx.decode(packet))
            if position == last:
                ctx.skip_frame = "DEFAULT"
                yield from take(ctx.decode(None))  # drain; the next span starts afresh at a restart point
                if {packets[i].pts for i in range(first, last + 1)} & pending:
                    raise _Inexact("the decoder did not return every frame it was sent")
                span += 1
                if span == len(spans):
                    return
                ctx.flush_buffers()
    raise _Inexact("the packets ended before the plan")


def iter_wanted_frames(segment: VideoSegment, wanted: Sequence[int]) -> Iterator[tuple[int, av.VideoFrame]]:
    """Yield (episode frame index, frame) for the `wanted` frames that exist, in order, decoding only them and
    the frames they depend on.

    Pixels are a full decode's, bit for bit: a packet whose frame is not wanted is sent with skip_frame=NONREF,
    so the decoder drops it only if no other frame references it, and decoding jumps ahead (drain, flush, go on at
    the next packet needed) only to a picture that references nothing before it and that no later packet shows
    before. Where the stream gives no such guarantee (no timestamps, repeated ones, a decoder that does not return
    what was planned) the segment is decoded in full instead, and a warning says why, once per reason.
    """
    want = {int(i) for i in wanted}
    if not want:
        return
    progress = [-1]  # the last frame yielded
    try:
        yield from _decode_sparse(segment, want, progress)
        return
    except _Inexact as exc:
        _say_once(str(exc), segment.path)
    except av.error.FFmpegError as exc:
        where = f"after frame {progress[0]}" if progress[0] >= 0 else "at the first frame"
        raise VideoDecodeError(f"{segment.path}: decoding failed {where} ({exc})") from exc
    for index, frame in iter_segment_frames(segment):
        if index > progress[0] and index in want:
            yield index, frame


def count_packets(segment: VideoSegment) -> int:
    """Count the segment's frames by reading every packet, decoding none (`grm ingest --verify packets`).

    Catches what a damaged container shows without decoding: a file that cannot be opened, a packet that
    cannot be read in full (truncated), packets without timestamps, and fewer packets than its header declares.
    Damage inside a packet's bitstream shows only when it is decoded (`grm frames` quarantines such episodes).
    """
    container, stream = _open(segment)
    with container:
        declared, sized, shown = stream.frames, 0, 0
        tb = stream.time_base
        bounded = segment.from_timestamp is not None
        if bounded:
            half = 0.5 / segment.fps
            start, end = segment.from_timestamp - half, segment.to_timestamp - half
        try:
            for packet in container.demux(stream):
                if not packet.size:
                    continue
                if packet.is_corrupt:
                    raise VideoDecodeError(f"{segment.path}: packet {sized} cannot be read in full (truncated file?)")
                if packet.pts is None:
                    raise VideoDecodeError(f"{segment.path}: packet {sized} has no timestamp; cannot place its frame")
                sized += 1
                if packet.is_discard:
                    continue
                if not bounded:
                    shown += 1
                    continue
                if start <= float(packet.pts * tb) < end:
                    shown += 1
                if packet.dts is not None and float(packet.dts * tb) >= segment.to_timestamp:
                    break
        except av.error.FFmpegError as exc:
            raise VideoDecodeError(f"{segment.path}: reading packets failed after packet {sized} ({exc})") from exc
    if not bounded and declared and declared not in (sized, shown):
        raise VideoDecodeError(f"{segment.path}: its header declares {declared} frames but it holds {sized} packets")
    return shown
