"""Labelling at the decode limit, on the real fixture (2 episodes x 3 cameras, 640x480 H.264, 74% B-frames).

    .venv/bin/python -m bench.decode [--repeats N]

1. End to end against the authors' pipeline, in one run: their stage 0 (every
   frame of every camera to JPEG) + stage 1 (pairs), with the defaults of their
   `dataset/process.sh`, run as they run it (`python -m utils.N_...` in their
   dataset folder, this venv's interpreter, which has OpenCV), against grm's
   ingest -> keyframes -> sample -> pairs -> frames with default options (the
   stage functions in this process). Wall time and bytes on disk; targets
   >= 4x faster, >= 50x less disk.
2. `grm frames` alone against its limit: a plain PyAV loop that decodes exactly
   what the stored frames need (from each IDR, the packets up to the last needed
   one; reference frames decoded, unneeded non-reference frames skipped by the
   decoder) and converts + JPEG-encodes the needed frames, on the same corpus in
   the same run. Target >= 0.8.
Each figure is the best of --repeats; the machine may be shared: the ratios are the point.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import av
from rich.console import Console
from rich.table import Table

from grm.contracts import EPISODES
from grm.corpus import Corpus
from grm.frame_store import encode_jpeg, target_size
from grm.pipeline.frames import FramesConfig, build_frames, referenced_frames
from grm.pipeline.ingest.catalog import load_catalog
from grm.pipeline.ingest.run import IngestOptions, ingest
from grm.pipeline.keyframes import build_keyframes
from grm.pipeline.pairs.config import PairConfig
from grm.pipeline.pairs.stage import build_pairs
from grm.pipeline.sample import build_states

ROOT = Path(__file__).resolve().parents[1]
FIXTURE = ROOT.parent / "shared" / "data" / "robo-dopamine-example"
AUTHORS = ROOT.parent / "shared" / "reference" / "official-robo-dopamine" / "dataset"
PYTHON = Path("/work/main/.venv/bin/python") if Path("/work/main/.venv/bin/python").exists() else Path(sys.executable)
STAGE_0 = ["-m", "utils.0_preprocess_data", "--raw_dir", "{raw}", "--cvt_dir", "{out}", "--sample_factor", "20"]
STAGE_1 = ["-m", "utils.1_generate_data", "--base-dir", "{out}", "--score-bins", "25", "--gap-bins", "4",
           "--oversample-factor", "100", "--zero-ratio", "0.05", "--max_sample_num", "1000"]  # fmt: skip


def disk_bytes(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*") if p.is_file())


def authors_run(out: Path) -> tuple[float, int]:
    shutil.rmtree(out, ignore_errors=True)
    start = time.perf_counter()
    for stage in (STAGE_0, STAGE_1):
        args = [a.format(raw=FIXTURE, out=out) for a in stage]
        subprocess.run([str(PYTHON), *args], cwd=AUTHORS, check=True, capture_output=True)
    return time.perf_counter() - start, disk_bytes(out)


def grm_run(out: Path) -> tuple[float, int, dict[str, float]]:
    shutil.rmtree(out, ignore_errors=True)
    corpus, times = Corpus(out), {}
    sources = load_catalog(ROOT / "catalogs" / "robo-dopamine-example.yaml").sources
    steps = {
        "ingest": lambda: ingest(corpus, sources, IngestOptions()),
        "keyframes": lambda: build_keyframes(corpus),
        "sample": lambda: build_states(corpus),
        "pairs": lambda: build_pairs(corpus, PairConfig()),
        "frames": lambda: build_frames(corpus, FramesConfig()),
    }
    for name, step in steps.items():
        start = time.perf_counter()
        step()
        times[name] = time.perf_counter() - start
    return sum(times.values()), disk_bytes(out), times


def decode_limit(path: str, frames: list[int], size: str, quality: int) -> tuple[int, int]:
    """Plain PyAV decoding exactly what `frames` need, + their JPEG; (frames the decoder made, frames stored)."""
    with av.open(path) as container:
        stream = container.streams.video[0]
        packets = [(p.pts, p.is_keyframe) for p in container.demux(stream) if p.size]
    shown = sorted(pts for pts, _ in packets)
    needed = {shown[i] for i in frames}
    last_needed, gop = {}, 0  # per GOP (from one key packet on): the position of its last needed packet
    for i, (pts, key) in enumerate(packets):
        gop += key and i > 0
        if pts in needed:
            last_needed[gop] = i
    made = stored = 0
    with av.open(path) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        ctx = stream.codec_context
        h, w = target_size(ctx.height, ctx.width, size)
        gop, i = 0, -1

        def take(out):
            nonlocal made, stored
            for frame in out:
                made += 1
                if frame.pts in needed:
                    encode_jpeg(frame.to_ndarray(format="rgb24", height=h, width=w, interpolation="AREA"), quality)
                    stored += 1

        for packet in container.demux(stream):
            if not packet.size:
                continue
            i += 1
            if packet.is_keyframe and i > 0:
                gop += 1
                take(ctx.decode(None))
                ctx.flush_buffers()
            if gop not in last_needed or i > last_needed[gop]:
                continue
            ctx.skip_frame = "DEFAULT" if packet.pts in needed else "NONREF"
            take(ctx.decode(packet))
        take(ctx.decode(None))
    return made, stored


def best(fn, repeats: int):
    runs = [fn() for _ in range(repeats)]
    return min(runs, key=lambda r: r[0])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    console = Console(width=None if sys.stdout.isatty() else 120)
    console.print(f"{os.cpu_count()} cores, load {' / '.join(f'{x:.1f}' for x in os.getloadavg())} (1/5/15 min)")
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        authors_s, authors_bytes = best(lambda: authors_run(tmp / "authors"), args.repeats)
        grm_s, grm_bytes, stages = best(lambda: grm_run(tmp / "grm"), args.repeats)
        corpus = Corpus(tmp / "grm")
        episodes = {e["episode_id"]: e for e in corpus.read(EPISODES).to_pylist()}
        wanted = referenced_frames(corpus)
        total = sum(e["n_frames"] * len(e["videos"]) for e in episodes.values())
        config = FramesConfig()

        def limit():
            start, made, stored = time.perf_counter(), 0, 0
            for eid, frames in wanted.items():
                for video in episodes[eid]["videos"]:
                    m, s = decode_limit(video["path"], frames, config.size, config.quality)
                    made, stored = made + m, stored + s
            return time.perf_counter() - start, made, stored

        limit_s, made, stored = best(limit, args.repeats)
        frames_s = min([stages["frames"], *(_rerun_frames(corpus, config) for _ in range(args.repeats - 1))])

    table = Table("pipeline", "seconds", "disk", "ratio", title="End to end on the fixture (8,976 video frames)")
    table.add_row("authors: stage 0 + stage 1 (process.sh defaults)", f"{authors_s:.1f}",
                  f"{authors_bytes / 1e6:,.1f} MB", "1.00")  # fmt: skip
    table.add_row("grm: ingest + keyframes + sample + pairs + frames", f"{grm_s:.1f}", f"{grm_bytes / 1e6:,.2f} MB",
                  f"{authors_s / grm_s:.2f}x faster, {authors_bytes / grm_bytes:,.0f}x less disk")  # fmt: skip
    console.print(table)
    console.print("grm stages: " + ", ".join(f"{k} {v:.2f} s" for k, v in stages.items()))
    table = Table("run", "frames decoded", "frames stored", "seconds", "ratio",
                  title=f"`grm frames` against the decode limit ({total:,} frames in the videos)")  # fmt: skip
    table.add_row("limit: plain PyAV, exactly the frames needed + JPEG", f"{made:,}", f"{stored:,}",
                  f"{limit_s:.2f}", "1.00")  # fmt: skip
    table.add_row("grm frames, 1 worker", "", f"{stored:,}", f"{frames_s:.2f}", f"{limit_s / frames_s:.2f}")
    console.print(table)


def _rerun_frames(corpus: Corpus, config: FramesConfig) -> float:
    """`grm frames` once more on the same corpus (its manifest record dropped, so it runs)."""
    manifest = json.loads((corpus.root / "manifest.json").read_text())
    manifest["stages"].pop("frames", None)
    (corpus.root / "manifest.json").write_text(json.dumps(manifest))
    start = time.perf_counter()
    build_frames(corpus, config)
    return time.perf_counter() - start


if __name__ == "__main__":
    main()
