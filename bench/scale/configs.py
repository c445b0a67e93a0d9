"""One configuration in a fresh Python process: a job (the work to time) on an executor, with its memory and CPU.

`run_config` starts the process; `child` is what runs in it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

from rich.console import Console

import grm.pipeline.frames as frame_store_stage
from bench.pairs import CONFIG, pyav_decode_encode
from bench.scale.authors import extract_video, write_authors_records
from bench.scale.memory import TreeSampler, driver_peak_rss
from grm.contracts import EPISODES
from grm.corpus import Corpus
from grm.executor import LocalExecutor
from grm.pipeline.frames import FramesConfig, build_frames, referenced_frames
from grm.pipeline.pairs.stage import build_pairs

ROOT = Path(__file__).resolve().parents[2]


# ---- jobs: each returns the work to time -----------------------------------------------------------------------


def job_pairs(spec: dict, executor) -> Callable[[], object]:
    config = replace(CONFIG, pairs_per_episode=spec["pairs_per_episode"])
    return lambda: build_pairs(Corpus(spec["corpus"]), config, executor)


def job_frames(spec: dict, executor) -> Callable[[], object]:
    frame_store_stage.FRAMES_PER_SHARD = spec["frames_per_shard"]  # tasks are planned in the driver
    return lambda: build_frames(Corpus(spec["corpus"]), FramesConfig(spec["size"], spec["quality"]), executor)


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


# ---- the child process and its driver --------------------------------------------------------------------------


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


def executor_label(r: dict) -> str:
    """How a configuration ran: "local, 2 workers", "ray, 1 CPU", or "2 processes" for the plain jobs."""
    if r["job"] in ("limit", "extract", "records"):
        return f"{r['workers']} process{'es' * (r['workers'] > 1)}"
    unit = "worker" if r["executor"] == "local" else "CPU"
    return f"{r['executor']}, {r['workers']} {unit}{'s' * (r['workers'] > 1)}"


def run_config(what: str, spec: dict, work: Path, console: Console) -> dict:
    """`spec` in a fresh Python process; its result (a failed one shows the end of its log)."""
    spec = spec | {"result": str(work / "result.json")}
    label = f"{what}: {executor_label(spec)}"
    console.print(f"[dim]· {label} ...[/]")
    code = "import sys; from bench.scale.configs import child; child(sys.argv[1])"
    log = work / "child.log"
    with log.open("w") as out:
        done = subprocess.run([sys.executable, "-c", code, json.dumps(spec)], cwd=ROOT, stdout=out, stderr=out)
    if done.returncode != 0:
        raise RuntimeError(f"{label} failed ({done.returncode}):\n{log.read_text()[-3000:]}")
    result = spec | json.loads(Path(spec["result"]).read_text())
    return {k: v for k, v in result.items() if k not in ("corpus", "result", "out", "images")} | {"what": what}
