"""`grm frames`: every frame a pair references, per view, decoded once, stored once as JPEG.

Each episode's frames form one row group of one shard; `frame_index.parquet`
says which, so a loader fetches an episode (every frame of its pairs) with a
single row-group read (grm/frame_store/reader.py).

Decoding here is the check for bitstream damage (ingest reads packets only, by
default): an episode whose video fails to decode is `skipped` in frame_index with
the reason and the frame, and quarantined in `episodes.parquet` (docs/corpus.md,
"Quarantine after ingest").
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterator
from dataclasses import asdict, dataclass
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc

from grm.cli_options import option
from grm.contracts import EPISODES, FRAME_INDEX, FRAMES, PAIRS
from grm.corpus import Corpus
from grm.executor import Executor
from grm.fingerprint import fingerprint_json
from grm.frame_store import check_size, encode_jpeg, target_size
from grm.pipeline.stage import Stage, StageTask
from grm.video import FrameReader, FrameReadError
from grm.video.decode import VideoDecodeError

FRAMES_PER_SHARD = 20_000  # per view, planned
QUARANTINED_BY = "frames: "  # how the error of an episode this stage quarantined begins in episodes.parquet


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


@dataclass(frozen=True)
class FramesConfig:
    size: str = option("256", help="N: longer side at most N px (aspect kept); or HxW exactly.")
    quality: int = option(90, min=1, max=100, help="JPEG quality, 1-100.")

    def __post_init__(self):
        check_size(self.size)
        if not 1 <= self.quality <= 100:
            raise ValueError(f"--quality must be in 1..100, got {self.quality}")

    def params(self) -> dict[str, Any]:
        return asdict(self)


@dataclass(frozen=True)
class FramesTask(StageTask):
    counted = "work"
    work: list[tuple[dict, list[int]]]  # (episodes row, the frames its pairs show)
    config: FramesConfig


class FramesStage(Stage):
    name = "frames"
    outputs = ("frames", "index")
    collect = ("index",)
    row_groups_by = {"frames": "episode_id"}
    libraries = ("pyarrow", "av", "opencv-python-headless")

    updates_upstream = True  # publish() may quarantine episodes in ingest's table

    def plan(self) -> list[FramesTask]:
        episodes = self.corpus.read(EPISODES)
        usable = pc.or_kleene(
            pc.equal(episodes.column("status"), "ok"), pc.starts_with(episodes.column("error"), QUARANTINED_BY)
        )  # an episode an earlier run of this stage quarantined keeps its task and its skipped row
        rows = {e["episode_id"]: e for e in episodes.filter(usable).to_pylist()}
        work = [(rows[eid], frames) for eid, frames in referenced_frames(self.corpus).items()]
        return [FramesTask(f"shard-{i:05d}", batch, self.config) for i, batch in enumerate(_batches(work))]

    @staticmethod
    def run_task(task: FramesTask) -> Iterator[tuple[str, pa.Table]]:
        """Each episode's stored frames as soon as they are made, then how each episode went.

        Streamed (see grm/pipeline/resumable.py): a worker holds one episode's JPEGs at a time, not its shard's.
        """
        index = []
        for episode, frames in task.work:
            if episode["status"] != "ok":  # quarantined by an earlier run of this stage: its video fails to decode
                error = episode["error"].removeprefix(QUARANTINED_BY)
                index.append({"episode_id": episode["episode_id"], "status": "skipped", "error": error, "frames": 0})
                continue
            try:
                columns = episode_frames(episode, frames, task.config.size, task.config.quality)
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

    def publish(self, tasks, parts, work_dir) -> dict[str, str]:
        outputs = self.publish_shards(tasks, work_dir, "frames", FRAMES.filename)
        index = []
        for shard, part in zip(outputs, parts, strict=True):
            stored = iter(range(len(part["index"])))
            for row in part["index"].to_pylist():
                ok = row["status"] == "ok" and row["frames"] > 0
                index.append(row | {"shard": shard if ok else None, "row_group": next(stored) if ok else None})
        table = pa.Table.from_pylist(index, schema=FRAME_INDEX.schema)
        quarantine(self.corpus, {row["episode_id"]: row["error"] for row in index if row["status"] == "skipped"})
        return outputs | {FRAME_INDEX.filename: self.corpus.write(FRAME_INDEX, table)}


def quarantine(corpus: Corpus, failed: dict[str, str]) -> None:
    """Mark episodes whose frames could not be read as quarantined in `episodes.parquet` (under the corpus lock).

    Only the status and error of those rows change, so the outputs of keyframes, sample and pairs stay what they
    are for every other episode: ingest's record gets the new file's sha256, and the stages that recorded the old
    one are re-based on it (docs/corpus.md, "Quarantine after ingest").
    """
    episodes = corpus.read(EPISODES)
    rows = episodes.to_pylist()
    changed = False
    for row in rows:
        if row["episode_id"] in failed and row["status"] == "ok":
            row.update(status="quarantined", error=QUARANTINED_BY + failed[row["episode_id"]])
            changed = True
    if not changed:
        return
    stages = corpus.manifest.stages
    ingest = stages["ingest"]
    before = fingerprint_json(ingest.outputs)
    sha = corpus.write(EPISODES, pa.Table.from_pylist(rows, schema=episodes.schema))
    ingest.outputs = ingest.outputs | {EPISODES.filename: sha}
    ingest.sizes = ingest.sizes | {EPISODES.filename: corpus.size(EPISODES.filename)}
    corpus.manifest.record("ingest", ingest)
    after = fingerprint_json(ingest.outputs)
    for name, record in list(corpus.manifest.stages.items()):
        if record.inputs.get("ingest") == before:
            record.inputs = record.inputs | {"ingest": after}
            corpus.manifest.record(name, record)


def build_frames(corpus: Corpus, config: FramesConfig | None = None, executor: Executor | None = None) -> bool:
    """Write `frames/` and `frame_index.parquet`; False when they were already current."""
    return FramesStage(corpus, config or FramesConfig()).run(executor)
