"""Pairs and frame-store throughput at scale, local vs Ray executor, against the authors' extract-everything way.

    .venv/bin/python -m bench.scale [--quick] [--json PATH]

1. `grm pairs` on 10,000 synthetic episodes x 200 pairs and 100,000 x 20
   (index only, both about 2M pairs): local 1 and 2 workers, Ray 1 and 2 CPUs.
2. `grm frames` on a synthetic raw source (per-camera H.264 mp4 in the
   authors' layout) with the same four executors, against plain PyAV decode +
   JPEG encode of the same frames.
3. The authors' way on the same source: every frame of every camera to its
   own JPEG file (1 and 2 processes), then the pair records as JSON of file
   paths; its time and bytes against `grm pairs` + `grm frames`.
4. The paper's corpus (100K trajectories, 35M pairs, 3,400 h of video) from
   the measured per-core costs: core-hours, and worker cores for a wall time.

Every configuration runs in a fresh subprocess, so its peak memory is its own:
the driver's high-water RSS and the whole process tree's (pool or Ray workers,
raylet, GCS) sampled every 0.2 s, with the tree's CPU time. Ray start-up
(import, init, one warm task per CPU) is timed apart from the stage. Upstream
stages are built beforehand, untimed. The machine may be shared: the load
average is printed at start and end, and core-hours come from CPU time.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import av
import cv2
import numpy as np
import pyarrow.parquet as pq
from rich.console import Console
from rich.table import Table

import pipeline.frame_store as frame_store_stage
from bench._rss import TreeSampler, driver_peak_rss
from bench.pairs import CONFIG, pyav_decode_encode, synthetic_rows
from grm.authors_format import keyframe_segments_json
from grm.contracts import EPISODES, FRAME_INDEX, FRAMES, PAIRS
from grm.corpus import Corpus
from grm.executor import LocalExecutor
from grm.frame_store import target_size
from grm.score_text import format_score
from pipeline.export.authors import question
from pipeline.frame_store import build_frames, referenced_frames
from pipeline.ingest.run import IngestOptions, ingest
from pipeline.ingest.source import SourceSpec
from pipeline.keyframes import build_keyframes
from pipeline.pairs.stage import build_pairs
from pipeline.sample import build_states
from tests.builders import write_video
from tests.corpus_builders import synthetic_corpus

ROOT = Path(__file__).resolve().parents[1]
CAMERAS = (("cam_high", "top"), ("cam_left_wrist", "left_wrist"), ("cam_right_wrist", "right_wrist"))
EXECUTORS = (("local", 1), ("local", 2), ("ray", 1), ("ray", 2))
MIB = 2**20


# ---- the synthetic raw source ----------------------------------------------------------------------------------


def camera_frames(n: int, tag: int, height: int, width: int) -> list[np.ndarray]:
    """A textured scene the camera pans over, with a moving block: real work for the codec, cheap to make."""
    rng = np.random.default_rng(tag)
    wide = width + 2 * n
    texture = cv2.resize(rng.integers(0, 256, (height // 8, wide // 8, 3), dtype=np.uint8), (wide, height))
    frames = []
    for i in range(n):
        image = np.ascontiguousarray(texture[:, 2 * i : 2 * i + width])
        x, y = (7 * i) % (width - 40), height // 2 + int(height / 4 * math.sin(i / 15))
        cv2.rectangle(image, (x, y - 20), (x + 40, y + 20), (255, 60 * tag % 256, 40), -1)
        frames.append(image)
    return frames


def write_h264(path: Path, frames: list[np.ndarray], fps: int) -> None:
    """H.264 (libx264 defaults, yuv420p), as robot recorders write and the authors' example videos are."""
    with av.open(str(path), "w") as container:
        stream = container.add_stream("libx264", rate=fps)
        stream.height, stream.width = frames[0].shape[:2]
        stream.pix_fmt = "yuv420p"
        for image in frames:
            container.mux(stream.encode(av.VideoFrame.from_ndarray(image, format="rgb24")))
        container.mux(stream.encode())


def write_raw_source(root: Path, args: argparse.Namespace) -> Path:
    """Episodes in the authors' raw layout: one mp4 per camera, annotated_keyframes.json, task_instruction.json."""
    root.mkdir(parents=True)
    (root / "task_instruction.json").write_text(json.dumps(["stack the blocks", "put one block on the other"]))
    frames = args.video_frames
    for e in range(args.video_episodes):
        n = frames + (37 * e) % (frames // 2 + 1) - frames // 4  # lengths spread +-25% around `frames`
        episode = root / f"episode_{e:04d}"
        episode.mkdir()
        for c, (camera, _) in enumerate(CAMERAS[: args.cameras]):
            images = camera_frames(n, e * args.cameras + c, args.height, args.width)
            if args.codec == "h264":
                write_h264(episode / f"{camera}.mp4", images, fps=15)
            else:
                write_video(episode / f"{camera}.mp4", images, fps=15)
        keyframes = keyframe_segments_json([0, n // 3, 2 * n // 3, n - 1], ["reach", "grasp", "place"])
        (episode / "annotated_keyframes.json").write_text(json.dumps(keyframes))
    return root


# ---- the authors' way: every frame to a file, then records of file paths ---------------------------------------


def extract_video(path: str, out_dir: str, size: str, quality: int) -> int:
    """One camera of one episode: decode every frame, resize, one JPEG file per frame."""
    folder = Path(out_dir)
    folder.mkdir(parents=True, exist_ok=True)
    params = [cv2.IMWRITE_JPEG_QUALITY, quality]
    with av.open(path) as container:
        stream = container.streams.video[0]
        stream.thread_type = "AUTO"
        height, width = target_size(stream.codec_context.height, stream.codec_context.width, size)
        n = -1
        for n, frame in enumerate(container.decode(stream)):
            image = frame.to_ndarray(format="bgr24", height=height, width=width, interpolation="AREA")
            cv2.imwrite(str(folder / f"{n:06d}.jpg"), image, params)
    return n + 1


def authors_item(pair: dict, image: Callable[[str, str, int], str]) -> dict:
    """One record as the authors train on it: the pair's image files (references on the first view) and its Q/A."""
    kept = [v for v, keep in zip(pair["views"], pair["view_mask"], strict=True) if keep]
    first = pair["views"][0]
    references = [("init_frame", "init_visible"), ("goal_frame", "goal_visible")]
    files = [image(pair["reference_episode_id"], first, pair[frame]) for frame, shown in references if pair[shown]]
    files += [image(pair["episode_id"], v, pair[side]) for side in ("before_frame", "after_frame") for v in kept]
    asked = question(pair["task_text"], first, pair["init_visible"], pair["goal_visible"], kept)
    answer = format_score(pair["hop_percent"])
    chat = [{"from": "human", "value": asked}, {"from": "gpt", "value": answer}]
    return {"id": pair["pair_id"], "image": files, "task": pair["task_text"], "conversations": chat}


def write_authors_records(corpus: Corpus, images: Path, out: Path) -> int:
    """The pairs the pairs stage made, as the authors' JSON of image paths under `images` (one file per split)."""
    cameras = {
        e["episode_id"]: (e["source_key"], {v["view"]: v["camera"] for v in e["videos"]})
        for e in corpus.read(EPISODES).to_pylist()
    }

    def image(episode_id: str, view: str, frame: int) -> str:
        key, camera = cameras[episode_id]
        return f"{images}/{key}/{camera[view]}/{frame:06d}.jpg"

    splits: dict[str, list[dict]] = {}
    for pair in corpus.read_shards(PAIRS).to_pylist():
        splits.setdefault(pair["split"], []).append(authors_item(pair, image))
    out.mkdir(parents=True, exist_ok=True)
    for split, items in splits.items():
        (out / f"{split}.json").write_text(json.dumps(items, indent=1))
    return sum(len(items) for items in splits.values())


# ---- one configuration, in its own process: jobs return the work to time ---------------------------------------


def job_pairs(spec: dict, executor) -> Callable[[], object]:
    config = replace(CONFIG, pairs_per_episode=spec["pairs_per_episode"])
    return lambda: build_pairs(Corpus(spec["corpus"]), config, executor)


def job_frames(spec: dict, executor) -> Callable[[], object]:
    frame_store_stage.FRAMES_PER_SHARD = spec["frames_per_shard"]  # tasks are planned in the driver
    return lambda: build_frames(Corpus(spec["corpus"]), size=spec["size"], quality=spec["quality"], executor=executor)


def job_limit(spec: dict, executor) -> Callable[[], object]:
    corpus = Corpus(spec["corpus"])
    episodes = {e["episode_id"]: e for e in corpus.read(EPISODES).to_pylist()}
    work = [(v["path"], f) for eid, f in referenced_frames(corpus).items() for v in episodes[eid]["videos"]]
    return lambda: sum(pyav_decode_encode(path, frames, spec["size"], spec["quality"]) for path, frames in work)


def job_extract(spec: dict, executor) -> Callable[[], object]:
    out, episodes = Path(spec["out"]), Corpus(spec["corpus"]).read(EPISODES).to_pylist()
    calls = [(v["path"], str(out / e["source_key"] / v["camera"]), spec["size"], spec["quality"])
             for e in episodes if e["status"] == "ok" for v in e["videos"]]  # fmt: skip
    return lambda: sum(n for _, n in executor.run(extract_video, calls))


def job_records(spec: dict, executor) -> Callable[[], object]:
    return lambda: write_authors_records(Corpus(spec["corpus"]), Path(spec["images"]), Path(spec["out"]))


JOBS = {"pairs": job_pairs, "frames": job_frames, "limit": job_limit, "extract": job_extract, "records": job_records}


def child(spec_json: str) -> None:
    """Run one configuration and write its timings, CPU time and peak memory to spec["result"]."""
    spec = json.loads(spec_json)
    load = os.getloadavg()
    startup = 0.0
    if spec["executor"] == "ray":
        from grm.ray_executor import RayExecutor

        start = time.perf_counter()
        executor = RayExecutor(num_cpus=spec["workers"])
        list(executor.run(time.sleep, [(0.25,)] * spec["workers"]))  # Ray up, one worker per CPU started
        startup = time.perf_counter() - start
    else:
        executor = LocalExecutor(spec["workers"])
    work = JOBS[spec["job"]](spec, executor)
    with TreeSampler() as tree:
        start = time.perf_counter()
        value = work()
        seconds = time.perf_counter() - start
    executor.close()
    result = {
        "seconds": seconds, "startup_s": startup, "value": None if isinstance(value, bool) else value,
        "driver_peak_rss": driver_peak_rss(), "tree_peak_rss": tree.peak_rss, "tree_peak_pss": tree.peak_pss,
        "tree_processes": tree.peak_processes, "tree_cpu_s": tree.cpu_seconds, "load_1min": load[0],
    }  # fmt: skip
    Path(spec["result"]).write_text(json.dumps(result))


def run_config(what: str, spec: dict, work: Path, console: Console) -> dict:
    """`spec` in a fresh Python process; its result (a failed one shows the end of its log)."""
    spec = spec | {"result": str(work / "result.json")}
    label = f"{what}: {executor_label(spec)}"
    console.print(f"[dim]· {label} ...[/]")
    code = "import sys; from bench.scale import child; child(sys.argv[1])"
    log = work / "child.log"
    with log.open("w") as out:
        done = subprocess.run([sys.executable, "-c", code, json.dumps(spec)], cwd=ROOT, stdout=out, stderr=out)
    if done.returncode != 0:
        raise RuntimeError(f"{label} failed ({done.returncode}):\n{log.read_text()[-3000:]}")
    result = spec | json.loads(Path(spec["result"]).read_text())
    return {k: v for k, v in result.items() if k not in ("corpus", "result", "out", "images")} | {"what": what}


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


# ---- derived figures and table cells ---------------------------------------------------------------------------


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


def local_one(runs: list[dict]) -> dict:
    return next(r for r in runs if (r["executor"], r["workers"]) == ("local", 1))


def efficiency(runs: list[dict], executor: str) -> float:
    """The executor's measured 2-vs-1 efficiency, at most 1 (a noisy run can measure above)."""
    found = [r["efficiency"] for r in runs if r["executor"] == executor and r["efficiency"] is not None]
    return min(1.0, found[0]) if found else 1.0


def executor_label(r: dict) -> str:
    if r["job"] in ("limit", "extract", "records"):
        return f"{r['workers']} process{'es' * (r['workers'] > 1)}"
    unit = "worker" if r["executor"] == "local" else "CPU"
    return f"{r['executor']}, {r['workers']} {unit}{'s' * (r['workers'] > 1)}"


def ratio(value: float | None) -> str:
    return "" if value is None else f"{value:.2f}"


def rate_cells(r: dict) -> list[str]:
    """seconds, rate, per core, CPU s, per CPU s, efficiency, Ray/local, Ray start-up."""
    startup = f"{r['startup_s']:.1f}" if r["startup_s"] else ""
    return [f"{r['seconds']:.1f}", f"{r['rate']:,.0f}", f"{r['rate_per_core']:,.0f}", f"{r['tree_cpu_s']:.1f}",
            f"{r['per_cpu_s']:,.0f}", ratio(r["efficiency"]), ratio(r["ray_vs_local"]), startup]  # fmt: skip


RATE_COLUMNS = ("seconds", "/s", "/s per core", "CPU s", "per CPU s", "efficiency", "Ray / local", "Ray start-up s")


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


def print_pairs(fig: dict, console: Console) -> None:
    runs = fig["runs"]
    title = f"`grm pairs` on {fig['episodes']:,} synthetic episodes x {fig['pairs_per_episode']} pairs (index only)"
    caption = f"{runs[0]['pairs']:,} pairs in {runs[0]['tasks']} tasks; rates in pairs"
    table = Table("executor", *RATE_COLUMNS, title=title, caption=caption)
    for r in runs:
        table.add_row(executor_label(r), *rate_cells(r))
    console.print(table)


# ---- 2 and 3. frames at scale, and the authors' way on the same source -----------------------------------------


def labelled_raw_source(args: argparse.Namespace, tmp: Path, console: Console) -> Corpus:
    """The synthetic raw source written, ingested, keyframed and sampled (untimed)."""
    console.print(
        f"[dim]· writing the raw source: {args.video_episodes} episodes x {args.cameras} cameras x "
        f"~{args.video_frames} frames, {args.codec} {args.width}x{args.height}[/]"
    )
    raw = write_raw_source(tmp / "raw", args)
    spec = SourceSpec(name="blocks", format="raw_video", root=raw, views=dict(CAMERAS[: args.cameras]))
    corpus = Corpus(tmp / "labelled")
    ingest(corpus, [spec], IngestOptions())
    build_keyframes(corpus)
    build_states(corpus)
    return corpus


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


def print_frames(fig: dict, console: Console) -> None:
    src, limit = fig["source"], fig["pyav_limit"]
    title = (
        f"`grm frames` at {src['size']} px on {src['episodes']} episodes x {src['cameras']} cameras "
        f"({src['codec']} {src['width']}x{src['height']})"
    )
    startups = ", ".join(f"{r['startup_s']:.1f} s ({executor_label(r)})" for r in fig["runs"] if r["startup_s"])
    caption = (
        f"{src['stored']:,} frames stored (all views), {src['decoded']:,} of {src['video_frames']:,} video frames "
        f"decoded, in {fig['runs'][0]['tasks']} tasks (frames per shard lowered to {fig['frames_per_shard']:,} from "
        f"20,000 to make several); Ray start-up {startups}"
    )
    table = Table("run", "seconds", "stored/s", "decoded/s", "CPU s", "stored per CPU s", "efficiency", "Ray / local",
                  "per core vs PyAV", title=title, caption=caption)  # fmt: skip
    for r in [limit, *fig["runs"]]:
        name, of_limit = r["what"] if r is limit else executor_label(r), r["rate_per_core"] / limit["rate"]
        table.add_row(name, f"{r['seconds']:.1f}", f"{r['rate']:,.0f}", f"{r['decoded_rate']:,.0f}",
                      f"{r['tree_cpu_s']:.1f}", f"{r['per_cpu_s']:,.0f}", ratio(r["efficiency"]),
                      ratio(r["ray_vs_local"]), f"{of_limit:.2f}")  # fmt: skip
    console.print(table)


def mib(r: dict) -> str:
    return f"{r['bytes'] / MIB:,.1f} / {r['disk_bytes'] / MIB:,.1f}"


def print_authors(fig: dict, console: Console) -> None:
    ratios, pairs = fig["ratios"], fig["pairs"]
    title = f"The authors' way vs grm on the same source ({pairs['pairs']:,} pairs, {fig['source']['size']} px)"
    table = Table("run", "seconds", "CPU s", "files", "MiB (apparent / on disk)", title=title)
    rows = [(f"{r['what']}, {executor_label(r)}", r) for r in fig["authors_extract"]]
    rows += [(fig["authors_records"]["what"], fig["authors_records"]), ("grm pairs, local 1 worker", pairs)]
    rows += [(f"grm frames, {executor_label(r)}", r) for r in fig["runs"] if r["executor"] == "local"]
    for name, r in rows:
        table.add_row(name, f"{r['seconds']:.1f}", f"{r['tree_cpu_s']:.1f}", f"{r['files']:,}", mib(r))
    console.print(table)
    for w in (1, 2):
        console.print(
            f"authors' time / grm time, {w} process(es) / worker(s): {ratios['time'][w]:.1f}x "
            f"({ratios['theirs_s'][w]:.1f} s extract + records vs {ratios['ours_s'][w]:.1f} s pairs + frames)"
        )
    console.print(
        f"their JPEG files / our frames shards: {ratios['bytes']:.1f}x the bytes ({ratios['disk_bytes']:.1f}x on "
        f"disk), {ratios['files']:,.0f}x the files"
    )


def print_memory(pairs: list[dict], frames: dict, console: Console) -> None:
    table = Table("run", "executor", "driver peak RSS MiB", "tree peak RSS MiB", "tree peak PSS MiB", "processes",
                  title="Peak memory per configuration (each in a fresh process)",
                  caption="driver: its own high-water RSS; tree: the driver and every descendant, summed, sampled "
                          "every 0.2 s (RSS counts shared pages once per process, PSS shares them out)")  # fmt: skip
    runs = [r for p in pairs for r in p["runs"]] + [frames["pairs"], *frames["runs"], frames["pyav_limit"]]
    for r in [*runs, *frames["authors_extract"], frames["authors_records"]]:
        table.add_row(r["what"], executor_label(r), f"{r['driver_peak_rss'] / MIB:,.0f}",
                      f"{r['tree_peak_rss'] / MIB:,.0f}", f"{r['tree_peak_pss'] / MIB:,.0f}",
                      str(r["tree_processes"]))  # fmt: skip
    console.print(table)


# ---- 4. the paper's corpus -------------------------------------------------------------------------------------


def pair_cost(pairs: list[dict], cost: Callable[[dict], float]) -> tuple[float, float, str]:
    """(seconds per episode, seconds per pair) on one core; fitted when two corpora differ in pairs per episode."""
    one = [(p["episodes"], local_one(p["runs"])) for p in pairs]
    if len(one) >= 2 and one[0][1]["pairs"] * one[1][0] != one[1][1]["pairs"] * one[0][0]:
        a = np.array([[e, r["pairs"]] for e, r in one[:2]], float)
        per_episode, per_pair = np.linalg.solve(a, [cost(r) for _, r in one[:2]])
        if per_episode >= 0 and per_pair > 0:
            return float(per_episode), float(per_pair), "t = a x episodes + b x pairs fitted to the two corpora"
    episodes, run = max(one, key=lambda x: x[1]["pairs"] / x[0])
    return 0.0, cost(run) / run["pairs"], f"the {run['pairs'] / episodes:.0f} pairs/episode corpus's rate"


def paper_estimate(args: argparse.Namespace, pairs: list[dict], frames: dict, clock: str) -> dict:
    """Core-hours and worker cores for the paper's corpus from one-core costs (`clock`: tree CPU time or wall time)."""
    key = "tree_cpu_s" if clock == "cpu" else "seconds"
    src = frames["source"]
    per_episode, per_pair, how = pair_cost(pairs, lambda r: r[key])
    pairs_core_h = (args.paper_episodes * per_episode + args.paper_pairs * per_pair) / 3600
    video = args.paper_hours * 3600 * args.paper_fps * args.paper_views  # video frames, all views
    decoded = video * src["decoded"] / src["video_frames"]
    stored = decoded * src["stored"] / src["decoded"]
    ours, extract, records = local_one(frames["runs"]), local_one(frames["authors_extract"]), frames["authors_records"]
    frames_core_h = decoded * ours[key] / src["decoded"] / 3600
    record_share = args.paper_pairs / frames["pairs"]["pairs"]
    authors_core_h = (video * extract[key] / extract["files"] + record_share * records[key]) / 3600
    most_per_episode = max(pairs, key=lambda p: p["pairs_per_episode"])  # closest to the paper's 350
    eff = {
        "pairs": efficiency(most_per_episode["runs"], "ray"),
        "frames": efficiency(frames["runs"], "ray"),
        "authors": efficiency(frames["authors_extract"], "local"),
    }
    needed = pairs_core_h / eff["pairs"] + frames_core_h / eff["frames"]  # worker cores x wall hours
    walls = (24, 8)
    return {
        "clock": clock, "episodes": args.paper_episodes, "pairs": args.paper_pairs, "hours": args.paper_hours,
        "fps": args.paper_fps, "views": args.paper_views, "video_frames": video,
        "measured_on": f"{src['codec']} {src['width']}x{src['height']}, stored at {src['size']} px",
        "referenced_per_decoded": src["stored"] / src["decoded"],
        "decoded_per_video_frame": src["decoded"] / src["video_frames"], "efficiency": eff,
        "pair_seconds_per_episode": per_episode, "pair_seconds_per_pair": per_pair, "pair_cost_from": how,
        "pairs_core_hours": pairs_core_h, "frames_decoded": decoded, "frames_stored": stored,
        "decoded_per_core_s": src["decoded"] / ours[key], "frames_core_hours": frames_core_h,
        "frame_store_tb": stored * ours["bytes"] / ours["stored"] / 1e12,
        "total_core_hours": pairs_core_h + frames_core_h,
        "cores": {f"{w}h": math.ceil(needed / w) for w in walls},
        "authors_files_per_core_s": extract["files"] / extract[key], "authors_core_hours": authors_core_h,
        "authors_tb": (video * extract["disk_bytes"] / extract["files"] + record_share * records["bytes"]) / 1e12,
        "authors_cores": {f"{w}h": math.ceil(authors_core_h / eff["authors"] / w) for w in walls},
    }  # fmt: skip


def print_estimate(e: dict, wall: dict, console: Console) -> None:
    eff = e["efficiency"]
    console.rule("paper corpus estimate")
    for line in [
        f"assumed: {e['episodes']:,} trajectories, {e['pairs']:,.0f} pairs, {e['hours']:,.0f} h of video at "
        f"{e['fps']:g} fps per view x {e['views']} views = {e['video_frames']:,.0f} video frames",
        f"assumed: per-core costs as measured here on one core (local, 1 worker), from the process tree's CPU time "
        f"(the machine is shared; from wall time: {wall['total_core_hours']:,.1f} core-hours)",
        f"assumed: decoding as on this benchmark's {e['measured_on']} (it grows about with pixels and depends on the "
        f"codec: rerun with --width/--height/--codec of the real videos); referenced / decoded frames "
        f"{e['referenced_per_decoded']:.3f} and decoded / all video frames {e['decoded_per_video_frame']:.3f} as here",
        f"assumed: the parallel efficiency measured at 2 CPUs holds at any worker count (Ray: pairs "
        f"{eff['pairs']:.2f}, frames {eff['frames']:.2f}; authors' extraction at 2 processes: {eff['authors']:.2f})",
        f"pairs: {e['pair_seconds_per_episode'] * 1e3:.2f} ms per episode + {e['pair_seconds_per_pair'] * 1e6:.1f} us "
        f"per pair ({e['pair_cost_from']}) -> {e['pairs_core_hours']:.2f} core-hours",
        f"frames: {e['frames_decoded']:,.0f} decoded at {e['decoded_per_core_s']:,.0f}/s per core, "
        f"{e['frames_stored']:,.0f} stored -> {e['frames_core_hours']:,.1f} core-hours, frame store "
        f"{e['frame_store_tb']:.2f} TB",
        f"grm: {e['total_core_hours']:,.1f} core-hours -> at the measured efficiency {e['cores']['24h']:,} worker "
        f"cores for a 24 h wall time, {e['cores']['8h']:,} for 8 h",
        f"authors' way ({e['authors_files_per_core_s']:,.0f} frame files/s per core, then the JSON records): "
        f"{e['authors_core_hours']:,.1f} core-hours, {e['video_frames']:,.0f} files, {e['authors_tb']:.1f} TB on disk "
        f"-> {e['authors_cores']['24h']:,} cores for 24 h, {e['authors_cores']['8h']:,} for 8 h (their own pair "
        f"sampling not counted: they get ours)",
    ]:
        console.print(line)


def loads(load: tuple[float, float, float]) -> str:
    return " / ".join(f"{x:.2f}" for x in load) + " (1 / 5 / 15 min)"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--quick", action="store_true", help="a smoke run: 2,000 / 10,000 episodes, 16 videos")
    parser.add_argument("--episodes", type=int, nargs="+", help="synthetic corpora (default 10000 100000)")
    parser.add_argument("--pairs-per-episode", type=int, nargs="+", help="one per corpus (default 200 20)")
    parser.add_argument("--video-episodes", type=int, help="episodes of the raw source (default 48)")
    parser.add_argument("--video-frames", type=int, default=300, help="about this many frames per episode")
    parser.add_argument("--video-pairs", type=int, default=200, help="pairs per episode of the raw source")
    parser.add_argument("--cameras", type=int, default=2, choices=(1, 2, 3))
    parser.add_argument("--codec", default="h264", choices=("h264", "mp4v"), help="mp4v: tests.builders.write_video")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--size", default="128", help="frame store size, as `grm frames --size`")
    parser.add_argument("--quality", type=int, default=90)
    parser.add_argument("--frames-tasks", type=int, default=12, help="split the raw source into this many frame tasks")
    parser.add_argument("--paper-episodes", type=int, default=100_000)
    parser.add_argument("--paper-pairs", type=float, default=35e6)
    parser.add_argument("--paper-hours", type=float, default=3400)
    parser.add_argument("--paper-fps", type=float, default=15)
    parser.add_argument("--paper-views", type=int, default=3)
    parser.add_argument("--json", type=Path, help="write every figure here")
    args = parser.parse_args()
    episodes = args.episodes or ([2_000, 10_000] if args.quick else [10_000, 100_000])
    per_episode = args.pairs_per_episode or [200, 20]
    if len(per_episode) == 1:
        per_episode *= len(episodes)
    if len(per_episode) != len(episodes):
        parser.error("--pairs-per-episode takes one value, or one per --episodes")
    args.video_episodes = args.video_episodes or (16 if args.quick else 48)

    console = Console(width=None if sys.stdout.isatty() else 120)
    began, load_start = time.perf_counter(), os.getloadavg()
    console.print(f"load average at start: {loads(load_start)} on {os.cpu_count()} CPUs")
    with tempfile.TemporaryDirectory(prefix="grm-scale-") as name:
        tmp = Path(name)
        pairs = []
        for n, k in zip(episodes, per_episode, strict=True):
            pairs.append(bench_pairs(n, k, tmp, console))
            print_pairs(pairs[-1], console)
        frames = bench_frames(args, tmp, console)
    print_frames(frames, console)
    print_authors(frames, console)
    print_memory(pairs, frames, console)
    estimate = {clock: paper_estimate(args, pairs, frames, clock) for clock in ("cpu", "wall")}
    print_estimate(estimate["cpu"], estimate["wall"], console)
    load_end, total = os.getloadavg(), time.perf_counter() - began
    console.print(f"load average at end: {loads(load_end)}; the benchmark took {total / 60:.1f} min")
    if args.json:
        import ray

        machine = {"cpus": os.cpu_count(), "python": platform.python_version(), "ray": ray.__version__,
                   "av": av.__version__, "platform": platform.platform()}  # fmt: skip
        figures = {"machine": machine, "args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
                   "load_start": load_start, "load_end": load_end, "seconds": total, "pairs": pairs, "frames": frames,
                   "estimate": estimate}  # fmt: skip
        args.json.write_text(json.dumps(figures, indent=1))
        console.print(f"figures written to {args.json}")


if __name__ == "__main__":
    main()
