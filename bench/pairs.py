"""Pair generation and frame-store throughput, each against its limit measured in the same run.

    make bench        (or: .venv/bin/python -m bench.pairs [--episodes N])

1. `grm pairs` on a few thousand synthetic episodes (index only, no video):
   pairs/s of the stage with 1 and 2 workers, against the per-episode pair
   function alone on the same episodes (stage overhead), and the parallel efficiency.
2. `grm frames` on the real fixture against plain PyAV decode + OpenCV JPEG
   encode of the same frames at the same size (target >= 0.8).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import av
import numpy as np
from rich.console import Console
from rich.table import Table

from grm.contracts import EPISODES, FRAMES, STATES
from grm.corpus import Corpus
from grm.executor import LocalExecutor
from grm.frame_store import encode_jpeg, target_size
from grm.pipeline.frames import FramesConfig, build_frames, referenced_frames
from grm.pipeline.ingest.catalog import load_catalog
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.pipeline.keyframes import build_keyframes
from grm.pipeline.pairs.config import PairConfig
from grm.pipeline.pairs.episode import episode_pairs
from grm.pipeline.pairs.stage import build_pairs, plan_inputs
from grm.pipeline.sample import build_states
from tests.corpus_builders import episode_row, segments, synthetic_corpus

ROOT = Path(__file__).resolve().parents[1]
CONFIG = PairConfig(pairs_per_episode=200, view_dropout=0.1, context_dropout=0.1)


def synthetic_rows(n: int, rng: np.random.Generator) -> list[dict]:
    rows = []
    for i in range(n):
        frames = int(rng.integers(600, 3000))
        cuts = np.sort(rng.choice(np.arange(50, frames - 50), int(rng.integers(2, 8)), replace=False))
        bounds = [0, *cuts.tolist(), frames - 1]
        rows.append(episode_row(f"src{i % 4}", f"episode_{i:06d}", frames, segments(*bounds), task=f"task {i % 37}"))
    return rows


def bench_pairs(n: int, console: Console) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        corpus = synthetic_corpus(Path(tmp) / "c", synthetic_rows(n, np.random.default_rng(0)))
        build_keyframes(corpus)
        build_states(corpus)
        inputs, _ = plan_inputs(corpus.read(EPISODES), corpus.read(STATES), CONFIG)
        start = time.perf_counter()
        pure = sum(len(episode_pairs(ep, CONFIG)[0]) for ep in inputs)
        pure_s = time.perf_counter() - start
        timings = {}
        for workers in (1, 2):
            copy = synthetic_corpus(Path(tmp) / f"w{workers}", synthetic_rows(n, np.random.default_rng(0)))
            build_keyframes(copy)
            build_states(copy)
            start = time.perf_counter()
            build_pairs(copy, CONFIG, LocalExecutor(workers))
            timings[workers] = time.perf_counter() - start
    table = Table("run", "pairs", "seconds", "pairs/s", "ratio", title=f"`grm pairs` on {n:,} synthetic episodes")
    table.add_row("pair function alone (1 process)", f"{pure:,}", f"{pure_s:.1f}", f"{pure / pure_s:,.0f}", "1.00")
    for workers, seconds in timings.items():
        table.add_row(f"stage, {workers} worker(s)", f"{pure:,}", f"{seconds:.1f}", f"{pure / seconds:,.0f}",
                      f"{pure_s / seconds:.2f}")  # fmt: skip
    console.print(table)
    console.print(f"parallel efficiency, 2 workers vs 1: {timings[1] / timings[2] / 2:.2f}")


def pyav_decode_encode(path: str, frames: list[int], size: str, quality: int) -> int:
    """Plain PyAV: decode to the last needed frame, convert the needed ones at size, JPEG-encode them."""
    wanted, done = set(frames), 0
    with av.open(path) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        h, w = target_size(stream.codec_context.height, stream.codec_context.width, size)
        for i, frame in enumerate(container.decode(stream)):
            if i in wanted:
                encode_jpeg(frame.to_ndarray(format="rgb24", height=h, width=w, interpolation="AREA"), quality)
                done += 1
            if i >= frames[-1]:
                break
    return done


def bench_frames(console: Console) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        corpus = Corpus(Path(tmp) / "fixture")
        ingest(corpus, load_catalog(ROOT / "catalogs" / "robo-dopamine-example.yaml").sources, IngestOptions())
        build_keyframes(corpus)
        build_states(corpus)
        build_pairs(corpus, CONFIG)
        episodes = {e["episode_id"]: e for e in corpus.read(EPISODES).to_pylist()}
        wanted = referenced_frames(corpus)
        start = time.perf_counter()
        build_frames(corpus, FramesConfig("256", 90))
        stage_s = time.perf_counter() - start
        stored = sum(1 for _ in corpus.read_shards(FRAMES, ["frame"]).column("frame"))
        start = time.perf_counter()
        plain = sum(
            pyav_decode_encode(v["path"], frames, "256", 90)
            for eid, frames in wanted.items()
            for v in episodes[eid]["videos"]
        )
        plain_s = time.perf_counter() - start
    table = Table(
        "run", "frames (all views)", "seconds", "frames/s", "ratio", title="`grm frames` on the fixture, 256 px"
    )
    table.add_row("PyAV decode + JPEG encode", f"{plain:,}", f"{plain_s:.1f}", f"{plain / plain_s:,.0f}", "1.00")
    table.add_row("grm frames, 1 worker", f"{stored:,}", f"{stage_s:.1f}", f"{stored / stage_s:,.0f}",
                  f"{plain_s / stage_s:.2f}")  # fmt: skip
    console.print(table)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3000)
    args = parser.parse_args()
    console = Console(width=None if sys.stdout.isatty() else 120)
    bench_pairs(args.episodes, console)
    bench_frames(console)


if __name__ == "__main__":
    main()
