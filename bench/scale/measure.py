"""Each part's configurations run (`configs.run_config`) and gathered into its figures: rates, counts, bytes."""

from __future__ import annotations

import argparse
import math
import shutil
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
from rich.console import Console

from bench.pairs import synthetic_rows
from bench.scale.configs import run_config
from bench.scale.source import labelled_raw_source
from grm.contracts import EPISODES, FRAME_INDEX, FRAMES, PAIRS
from grm.corpus import Corpus
from grm.pipeline.frames import referenced_frames
from grm.pipeline.keyframes import build_keyframes
from grm.pipeline.sample import build_states
from tests.corpus_builders import synthetic_corpus

EXECUTORS = (("local", 1), ("local", 2), ("ray", 1), ("ray", 2))


def fresh_copy(src: Path, dst: Path, *leave_out: str) -> Path:
    """A copy of a corpus without its work folder (and `leave_out`): the stage under test starts from nothing."""
    shutil.rmtree(dst, ignore_errors=True)
    shutil.copytree(src, dst, ignore=shutil.ignore_patterns(".work", *leave_out))
    return dst


def disk_usage(paths: list[Path]) -> dict[str, int]:
    """Files, apparent bytes and bytes allocated on disk under `paths`."""
    files = [p for top in paths for p in ([top] if top.is_file() else top.rglob("*")) if p.is_file()]
    stats = [p.stat() for p in files]
    return {
        "files": len(files),
        "bytes": sum(s.st_size for s in stats),
        "disk_bytes": sum(s.st_blocks * 512 for s in stats),
    }


def rows_in(paths: list[Path]) -> int:
    return sum(pq.ParquetFile(p).metadata.num_rows for p in paths)


def add_rates(runs: list[dict], count: str) -> None:
    """Per run: rate, per worker core, per CPU second; 2-vs-1 parallel efficiency; Ray/local at the same workers."""
    by = {(r["executor"], r["workers"]): r for r in runs}
    for r in runs:
        r["rate"] = r[count] / r["seconds"]
        r["rate_per_core"] = r["rate"] / r["workers"]
        r["per_cpu_s"] = r[count] / r["tree_cpu_s"] if r["tree_cpu_s"] else None
        one = by.get((r["executor"], 1))
        r["efficiency"] = r["rate"] / (r["workers"] * one["rate"]) if one and r["workers"] > 1 else None
        local = by.get(("local", r["workers"]))
        r["ray_vs_local"] = r["rate"] / local["rate"] if local and r["executor"] == "ray" else None


# ---- 1. pairs at scale -----------------------------------------------------------------------------------------


def bench_pairs(episodes: int, per_episode: int, tmp: Path, console: Console) -> dict:
    template = synthetic_corpus(tmp / f"pairs-{episodes}", synthetic_rows(episodes, np.random.default_rng(0)))
    build_keyframes(template)
    build_states(template)
    runs = []
    for kind, workers in EXECUTORS:
        corpus = fresh_copy(template.root, tmp / "pairs-run")
        spec = {"job": "pairs", "corpus": str(corpus), "executor": kind, "workers": workers,
                "pairs_per_episode": per_episode}  # fmt: skip
        result = run_config(f"pairs {episodes:,} x {per_episode}", spec, tmp, console)
        shards = Corpus(corpus).shard_paths(PAIRS)
        result["pairs"], result["tasks"] = rows_in(shards), len(shards)
        runs.append(result)
        shutil.rmtree(corpus)
    shutil.rmtree(template.root)
    add_rates(runs, "pairs")
    return {"episodes": episodes, "pairs_per_episode": per_episode, "runs": runs}


# ---- 2 and 3. frames at scale, and the authors' way on the same source -----------------------------------------


def frame_counts(corpus: Corpus) -> dict[str, int]:
    """Frames the frames stage stores (all views) and decodes (each video up to its last referenced frame)."""
    episodes = {e["episode_id"]: e for e in corpus.read(EPISODES).to_pylist() if e["status"] == "ok"}
    wanted = referenced_frames(corpus)
    return {
        "episodes": len(episodes),
        "referenced_per_view": sum(len(f) for f in wanted.values()),
        "stored": sum(len(f) * len(episodes[eid]["videos"]) for eid, f in wanted.items()),
        "decoded": sum((f[-1] + 1) * len(episodes[eid]["videos"]) for eid, f in wanted.items()),
        "video_frames": sum(e["n_frames"] * len(e["videos"]) for e in episodes.values()),
    }


def bench_frames(args: argparse.Namespace, tmp: Path, console: Console) -> dict:
    labelled = labelled_raw_source(args, tmp, console)
    common = {"executor": "local", "workers": 1, "corpus": str(labelled.root), "size": args.size,
              "quality": args.quality}  # fmt: skip
    pairs = run_config("pairs (raw source)", common | {"job": "pairs", "pairs_per_episode": args.video_pairs}, tmp,
                       console)  # fmt: skip
    pairs |= disk_usage([labelled.root / PAIRS.filename]) | {"pairs": rows_in(labelled.shard_paths(PAIRS))}
    counts = frame_counts(labelled)
    per_shard = math.ceil(counts["referenced_per_view"] / args.frames_tasks)
    runs = []
    for kind, workers in EXECUTORS:
        corpus = fresh_copy(labelled.root, tmp / "frames-run", FRAMES.filename, FRAME_INDEX.filename)
        job = {"job": "frames", "corpus": str(corpus), "frames_per_shard": per_shard, "executor": kind,
               "workers": workers}  # fmt: skip
        result = run_config("frames", common | job, tmp, console)
        shards = Corpus(corpus).shard_paths(FRAMES)
        result |= {"stored": rows_in(shards), "tasks": len(shards), "decoded": counts["decoded"]}
        result |= disk_usage([corpus / FRAMES.filename, corpus / FRAME_INDEX.filename])
        runs.append(result)
        shutil.rmtree(corpus)
    add_rates(runs, "stored")
    limit = run_config("plain PyAV + JPEG (limit)", common | {"job": "limit"}, tmp, console)
    limit |= {"stored": limit["value"], "decoded": counts["decoded"]}
    add_rates([limit], "stored")
    for r in [*runs, limit]:
        r["decoded_rate"], r["decoded_per_cpu_s"] = r["decoded"] / r["seconds"], r["decoded"] / r["tree_cpu_s"]
    source = {k: getattr(args, k) for k in ("cameras", "video_frames", "video_pairs", "codec", "height", "width",
                                            "size", "quality")}  # fmt: skip
    figures = {"source": source | counts, "frames_per_shard": per_shard, "runs": runs, "pyav_limit": limit}
    figures |= {"pairs": pairs} | bench_authors(common, tmp, console)
    figures["ratios"] = authors_ratios(figures)
    return figures


def bench_authors(common: dict, tmp: Path, console: Console) -> dict:
    """The authors' way on the same source: every frame to a file (1 and 2 processes), then JSON records of paths."""
    images = tmp / "authors" / "images"
    extract = []
    for workers in (1, 2):
        shutil.rmtree(images, ignore_errors=True)
        job = {"job": "extract", "out": str(images), "workers": workers}
        extract.append(run_config("authors: every frame to a file", common | job, tmp, console))
        extract[-1] |= disk_usage([images])
    add_rates(extract, "files")
    out = tmp / "authors" / "json"
    job = {"job": "records", "images": str(images), "out": str(out)}
    records = run_config("authors: path records -> JSON", common | job, tmp, console)
    records |= disk_usage([out])
    shutil.rmtree(tmp / "authors")
    return {"authors_extract": extract, "authors_records": records}


def authors_ratios(fig: dict) -> dict:
    """Authors' time / ours (extract + records vs pairs + frames) at 1 and 2 processes, and their bytes / ours."""
    local = {r["workers"]: r for r in fig["runs"] if r["executor"] == "local"}
    extract, records = {r["workers"]: r for r in fig["authors_extract"]}, fig["authors_records"]
    ours = {w: fig["pairs"]["seconds"] + local[w]["seconds"] for w in (1, 2)}
    theirs = {w: extract[w]["seconds"] + records["seconds"] for w in (1, 2)}
    return {
        "ours_s": ours, "theirs_s": theirs, "time": {w: theirs[w] / ours[w] for w in (1, 2)},
        **{k: extract[1][k] / local[1][k] for k in ("bytes", "disk_bytes", "files")},
    }  # fmt: skip
