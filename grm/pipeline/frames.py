"""`grm frames`: every frame a pair references, per view, decoded once, stored once as JPEG.

Each episode's frames form one row group of one shard; `frame_index.parquet`
says which, so a loader fetches an episode (every frame of its pairs) with a
single row-group read (grm/frame_store/reader.py).
"""

from __future__ import annotations

import shutil
from collections import defaultdict
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc

from grm.console import progress_bar
from grm.contracts import EPISODES, FRAME_INDEX, FRAMES, PAIRS
from grm.corpus import Corpus
from grm.executor import Executor, LocalExecutor
from grm.fingerprint import fingerprint_file
from grm.frame_store import check_size, encode_jpeg, target_size
from grm.pipeline.resumable import Task, part_path, run_tasks
from grm.stages import StageRun, publish_directory
from grm.video import FrameReader, FrameReadError
from grm.video.decode import VideoDecodeError

STAGE = "frames"
FRAMES_PER_SHARD = 20_000  # per view, planned


def episode_frames(episode: dict[str, Any], frames: list[int], size: str, quality: int) -> dict[str, list]:
    """Columns of one episode's stored frames, sorted by view then frame."""
    reader = FrameReader(episode)
    columns: dict[str, list] = {name: [] for name in FRAMES.schema.names}
    for video in episode["videos"]:
        h, w = target_size(*reader.frame_size(video["view"]), size)
        images = reader.read(frames, (h, w), [video["view"]])[video["view"]]
        for frame, image in zip(frames, images, strict=True):
            columns["episode_id"].append(episode["episode_id"])
            columns["view"].append(video["view"])
            columns["frame"].append(frame)
            columns["jpeg"].append(encode_jpeg(image, quality))
            columns["height"].append(h)
            columns["width"].append(w)
    return columns


def frames_shard(work: list[tuple[dict, list[int]]], size: str, quality: int) -> Iterator[tuple[str, pa.Table]]:
    """One resumable task: each episode's stored frames as soon as they are made, then how each episode went.

    Streamed (see grm/pipeline/resumable.py): a worker holds one episode's JPEGs at a time, not its shard's.
    """
    index = []
    for episode, frames in work:
        try:
            columns = episode_frames(episode, frames, size, quality)
        except (FrameReadError, VideoDecodeError, ValueError) as exc:
            index.append({"episode_id": episode["episode_id"], "status": "skipped", "error": str(exc), "frames": 0})
            continue
        index.append({"episode_id": episode["episode_id"], "status": "ok", "error": None, "frames": len(frames)})
        yield "frames", FRAMES.validate(pa.table(columns, schema=FRAMES.schema), "frame shard")
    if not any(row["status"] == "ok" for row in index):
        yield "frames", FRAMES.schema.empty_table()
    for row in index:
        row.update(shard=None, row_group=None)  # known once the shard is published
    yield "index", pa.Table.from_pylist(index, schema=FRAME_INDEX.schema)


def referenced_frames(corpus: Corpus) -> dict[str, list[int]]:
    """Per episode, the sorted frames any pair shows of it (its own BEFORE/AFTER, its s_0/s_M as a reference).

    Read one shard at a time and reduced to distinct (episode, frame) in Arrow:
    memory grows with the corpus's states, not with its pairs.
    """
    shown = [("episode_id", "before_frame"), ("episode_id", "after_frame"),
             ("reference_episode_id", "init_frame"), ("reference_episode_id", "goal_frame")]  # fmt: skip
    wanted: dict[str, set[int]] = defaultdict(set)
    for shard in corpus.iter_shards(PAIRS, sorted({c for pair in shown for c in pair})):
        seen = (
            pa.concat_tables(pa.table({"episode_id": shard.column(e), "frame": shard.column(f)}) for e, f in shown)
            .group_by(["episode_id", "frame"])
            .aggregate([])
        )
        for eid, frame in zip(seen.column("episode_id").to_pylist(), seen.column("frame").to_pylist(), strict=True):
            wanted[eid].add(frame)
    return {eid: sorted(frames) for eid, frames in sorted(wanted.items())}


def _batches(work: list[tuple[dict, list[int]]]) -> list[list[tuple[dict, list[int]]]]:
    batches, current, count = [], [], 0
    for item in work:
        if current and count + len(item[1]) > FRAMES_PER_SHARD:
            batches.append(current)
            current, count = [], 0
        current.append(item)
        count += len(item[1])
    return [*batches, current] if current else batches


def build_frames(corpus: Corpus, size: str = "256", quality: int = 90, executor: Executor | None = None) -> bool:
    """Write `frames/` and `frame_index.parquet`; False when they were already current."""
    check_size(size)
    if not 1 <= quality <= 100:
        raise ValueError(f"--quality must be in 1..100, got {quality}")
    run = StageRun.plan(corpus, STAGE, {"size": size, "quality": quality}, "pyarrow", "av", "opencv-python-headless")
    if run.is_done(corpus):
        return False
    episodes = corpus.read(EPISODES)
    rows = {e["episode_id"]: e for e in episodes.filter(pc.equal(episodes.column("status"), "ok")).to_pylist()}
    work = [(rows[eid], frames) for eid, frames in referenced_frames(corpus).items()]
    tasks = [Task(f"shard-{i:05d}", (batch, size, quality), size=len(batch)) for i, batch in enumerate(_batches(work))]
    folder = run.work_dir(corpus)
    with progress_bar() as progress:
        bar = progress.add_task("frames", total=len(work))
        parts = run_tasks(
            frames_shard, tasks, folder, executor or LocalExecutor(), ("frames", "index"),
            lambda n: progress.advance(bar, n), row_groups_by={"frames": "episode_id"}, collect=("index",),
        )  # fmt: skip
    shards = folder / "publish"
    shutil.rmtree(shards, ignore_errors=True)
    shards.mkdir()
    outputs, index = {}, []
    for i, (task, part) in enumerate(zip(tasks, parts, strict=True)):
        name = f"{FRAMES.filename}/part-{i:05d}.parquet"
        part_path(folder, task, "frames").rename(shards / Path(name).name)
        outputs[name] = fingerprint_file(shards / Path(name).name)
        stored = iter(range(len(part["index"])))
        for row in part["index"].to_pylist():
            ok = row["status"] == "ok" and row["frames"] > 0
            index.append(row | {"shard": name if ok else None, "row_group": next(stored) if ok else None})
    publish_directory(shards, corpus.root / FRAMES.filename)
    outputs[FRAME_INDEX.filename] = corpus.write(FRAME_INDEX, pa.Table.from_pylist(index, schema=FRAME_INDEX.schema))
    run.record(corpus, outputs)
    return True
