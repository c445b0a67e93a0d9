"""Decoding only the wanted frames (and what they reference) gives a full decode's pixels, bit for bit."""

from __future__ import annotations

import logging
from fractions import Fraction
from pathlib import Path

import av
import numpy as np
import pytest

from grm.video import decode
from grm.video.decode import VideoSegment, iter_segment_frames, iter_wanted_frames
from tests.builders import FIXTURE, requires_fixture

W, H, N = 64, 48, 72


def picture(i: int) -> np.ndarray:
    """A textured picture that moves with i, so every frame differs and motion prediction has work to do."""
    y, x = np.mgrid[0:H, 0:W]
    rng = np.random.default_rng(i // 9)
    image = np.stack([(x * 4 + i * 3) % 256, (y * 5 + i * 7) % 256, ((x + y) * 2 + i) % 256], axis=-1)
    image[rng.integers(0, H - 8) :][:8, rng.integers(0, W - 8) :][:, :8] = 255
    return image.astype(np.uint8)


def encode(path: Path, codec: str, options: dict[str, str], vfr: bool = False, n: int = N) -> Path:
    with av.open(str(path), "w") as container:
        stream = container.add_stream(codec, rate=15, options=options)
        stream.width, stream.height, stream.pix_fmt = W, H, "yuv420p"
        if vfr:
            stream.time_base = stream.codec_context.time_base = Fraction(1, 1000)
        pts = 0
        for i in range(n):
            frame = av.VideoFrame.from_ndarray(picture(i), format="rgb24")
            if vfr:
                frame.pts, frame.time_base = pts, Fraction(1, 1000)
                pts += (50, 67, 80, 33)[i % 4]
            for packet in stream.encode(frame):
                container.mux(packet)
        for packet in stream.encode():
            container.mux(packet)
    return path


VIDEOS = {
    "h264 B-frames closed GOP": ("libx264", {"bf": "3", "g": "12", "x264-params": "scenecut=0"}),
    "h264 B-pyramid open GOP": ("libx264", {"x264-params": "bframes=3:b-pyramid=normal:keyint=12:open-gop=1"}),
    "h264 no B-frames": ("libx264", {"bf": "0", "g": "10"}),
    "h264 VFR": ("libx264", {"bf": "2", "g": "12"}),
    "h265 B-frames open GOP (CRA)": ("libx265", {"x265-params": "keyint=12:min-keyint=12:bframes=3:log-level=error"}),
    "h265 closed GOP": ("libx265", {"x265-params": "keyint=12:bframes=2:open-gop=0:log-level=error"}),
    "mpeg4 B-frames": ("mpeg4", {"bf": "2", "g": "12"}),
    "av1": ("libsvtav1", {"preset": "12", "g": "12"}),
    "vp9": ("libvpx-vp9", {"g": "12", "deadline": "realtime"}),
}

WANTED = [
    [0],
    [N - 1],
    [5, 6, 7],
    [1, 30, 31, 70],  # far apart: decoding restarts at a later GOP where it may
    list(range(0, N, 5)),
    list(range(3, N, 7)),
    sorted(set(np.random.default_rng(1).integers(0, N, 12).tolist())),
    list(range(N)),
]


@pytest.fixture(scope="module", params=sorted(VIDEOS))
def video(request, tmp_path_factory) -> Path:
    codec, options = VIDEOS[request.param]
    try:
        av.codec.Codec(codec, "w")
    except av.error.FFmpegError:
        pytest.skip(f"PyAV has no {codec} encoder")
    path = tmp_path_factory.mktemp("videos") / f"{request.param.replace(' ', '_')}.mp4"
    return encode(path, codec, options, vfr="VFR" in request.param)


def full_decode(segment: VideoSegment) -> dict[int, np.ndarray]:
    return {i: frame.to_ndarray(format="rgb24") for i, frame in iter_segment_frames(segment)}


def assert_same_as_full(segment: VideoSegment, wanted: list[int], full: dict[int, np.ndarray]) -> None:
    got = {i: frame.to_ndarray(format="rgb24") for i, frame in iter_wanted_frames(segment, wanted)}
    assert list(got) == [i for i in sorted(set(wanted)) if i in full]
    for i, image in got.items():
        assert np.array_equal(image, full[i]), f"frame {i} differs from the full decode"


@pytest.mark.parametrize("wanted", WANTED, ids=lambda w: f"{len(w)}-frames")
def test_skipping_decode_is_bit_identical_to_a_full_decode(video, wanted, caplog):
    segment = VideoSegment(str(video))
    full = full_decode(segment)
    assert len(full) == N
    with caplog.at_level(logging.WARNING, logger=decode.__name__):
        assert_same_as_full(segment, wanted, full)
    assert not caplog.records, "these streams need no fallback"


def test_decoding_restarts_only_at_pictures_that_reference_nothing_before(tmp_path):
    closed = encode(tmp_path / "closed.mp4", *VIDEOS["h264 B-frames closed GOP"])
    open_ = encode(tmp_path / "open.mp4", *VIDEOS["h265 B-frames open GOP (CRA)"])
    packets, index = decode._demux_plan(VideoSegment(str(closed)))
    assert sum(p.restart for p in packets) == N // 12  # every IDR
    needed = {pts for pts, i in index.items() if i in (1, 30, 70)}
    assert len(decode.decode_spans(packets, needed)) == 3  # two jumps ahead: the frames between are never sent
    packets, _ = decode._demux_plan(VideoSegment(str(open_)))
    assert sum(p.restart for p in packets) == 1  # only the first picture: a CRA has leading frames


def test_a_window_of_a_longer_file_reads_the_same_frames(tmp_path):
    """LeRobot v3 keeps many episodes in one file: the episode is a [from, to) window of it."""
    path = encode(tmp_path / "long.mp4", *VIDEOS["h264 B-frames closed GOP"])
    segment = VideoSegment(str(path), from_timestamp=2.0, to_timestamp=4.0, fps=15)
    full = full_decode(segment)
    assert sorted(full) == list(range(30))
    for wanted in ([0], [29], [3, 17, 18], list(range(0, 30, 4))):
        assert_same_as_full(segment, wanted, full)


def test_a_stream_without_the_guarantees_is_decoded_in_full_and_says_so_once(tmp_path, monkeypatch, caplog):
    path = encode(tmp_path / "v.mp4", *VIDEOS["h264 B-frames closed GOP"])
    monkeypatch.setattr(decode, "_said", set())

    def no_plan(segment):
        raise decode._Inexact("packets without timestamps")

    monkeypatch.setattr(decode, "_demux_plan", no_plan)
    full = full_decode(VideoSegment(str(path)))
    with caplog.at_level(logging.WARNING, logger=decode.__name__):
        for wanted in ([2, 40], [5]):
            assert_same_as_full(VideoSegment(str(path)), wanted, full)
    assert len(caplog.records) == 1 and "packets without timestamps" in caplog.records[0].getMessage()


@requires_fixture
def test_the_fixture_videos_skip_decode_to_the_same_pixels():
    """The real videos: 640x480 H.264, 74% B-frames, 250-frame GOP."""
    path = FIXTURE / "episode_001" / "cam_right_wrist.mp4"
    segment = VideoSegment(str(path))
    wanted = sorted({*range(0, 1277, 20), 1276, 13, 14, 15, 611, 1001})
    full = {i: f.to_ndarray(format="rgb24") for i, f in iter_segment_frames(segment) if i in set(wanted)}
    assert_same_as_full(segment, wanted, full)
