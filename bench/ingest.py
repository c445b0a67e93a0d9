"""Frame reader and ingest throughput on the real fixture videos, against plain PyAV on the same files.

    make bench        (or: .venv/bin/python -m bench.ingest [--repeats N])

Each row times the grm code and a plain PyAV loop on the same frames in the same
run (best of N) and prints their ratio; the target is >= 0.8. The PyAV loops are
the limit: sequential decode of the same files with the same threading, keeping
the same frames as RGB arrays at the same size.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from functools import partial
from pathlib import Path

import av
from rich.console import Console
from rich.table import Table

from grm.contracts import EPISODES
from grm.corpus import Corpus
from grm.pipeline.ingest.catalog import load_catalog
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.video import FrameReader, VideoSegment, count_decodable_frames

ROOT = Path(__file__).resolve().parents[1]


def pyav_decode(path: str, every: int, size: tuple[int, int] | None, convert: bool) -> int:
    """Plain PyAV: decode every frame, keep every `every`-th one as an RGB array."""
    kwargs = {"format": "rgb24"} | ({"height": size[0], "width": size[1], "interpolation": "AREA"} if size else {})
    kept, decoded = [], 0
    with av.open(path) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        for i, frame in enumerate(container.decode(stream)):
            decoded += 1
            if convert and i % every == 0:
                kept.append(frame.to_ndarray(**kwargs))
    return len(kept) if convert else decoded


def best_time(fn, repeats: int):
    """(fastest wall time of `repeats` calls, what the call returned)."""
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - start)
    return best, result


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    console = Console(width=None if sys.stdout.isatty() else 120)
    catalog = load_catalog(ROOT / "catalogs" / "robo-dopamine-example.yaml")

    def ingest_fixture() -> list[dict]:
        with tempfile.TemporaryDirectory() as tmp:
            ingest(Corpus(tmp), catalog.sources, IngestOptions(verify="full"))
            return Corpus(tmp).read(EPISODES).to_pylist()

    ingest_seconds, rows = best_time(ingest_fixture, args.repeats)

    cases = [
        ("every frame, 224x224", 1, (224, 224)),
        ("every 5th frame, native 640x480", 5, None),
        ("every 30th frame, 224x224", 30, (224, 224)),
    ]
    table = Table(
        "workload", "frames", "reader frames out/s", "PyAV frames out/s", "reader / PyAV", title="Frame reader"
    )
    for label, every, size in cases:
        reader_s = pyav_s = 0.0
        frames = 0
        for row in rows:
            wanted = list(range(0, row["n_frames"], every))
            reader = FrameReader(row)
            for video in row["videos"]:
                t, _ = best_time(partial(reader.read, wanted, size, [video["view"]]), args.repeats)
                reader_s += t
                t, n = best_time(partial(pyav_decode, video["path"], every, size, True), args.repeats)
                pyav_s += t
                frames += n
        table.add_row(
            label, str(frames), f"{frames / reader_s:,.0f}", f"{frames / pyav_s:,.0f}", f"{pyav_s / reader_s:.2f}"
        )
    console.print(table)

    check = Table("workload", "frames", "ingest check frames/s", "PyAV decode frames/s", "ratio", title="Ingest check")
    check_s = pyav_s = 0.0
    frames = 0
    for row in rows:
        for video in row["videos"]:
            t, n = best_time(partial(count_decodable_frames, VideoSegment(video["path"])), args.repeats)
            check_s += t
            frames += n
            t, _ = best_time(partial(pyav_decode, video["path"], 1, None, False), args.repeats)
            pyav_s += t
    check.add_row("decode every frame, no conversion", str(frames), f"{frames / check_s:,.0f}",
                  f"{frames / pyav_s:,.0f}", f"{pyav_s / check_s:.2f}")  # fmt: skip
    console.print(check)
    console.print(
        f"Whole `grm ingest` of the fixture (1 worker, full verification, {frames:,} frames): "
        f"{ingest_seconds:.1f} s = {frames / ingest_seconds:,.0f} frames/s, "
        f"{(pyav_s / ingest_seconds):.2f} of the PyAV decode limit"
    )


if __name__ == "__main__":
    main()
