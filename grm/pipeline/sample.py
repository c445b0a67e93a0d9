"""`grm sample`: adaptive sampling of each episode's states (eq. 1) -> `states.parquet`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import pyarrow as pa
import pyarrow.compute as pc

from grm.cli_options import option
from grm.contracts import EPISODES, KEYFRAMES, STATES
from grm.corpus import Corpus
from grm.executor import Executor
from grm.hops import ROUNDING_MODES, points_per_segment, sample_state_frames
from grm.pipeline.stage import Stage, StageTask
from grm.vocabulary import check_choice

DEFAULT_CHUNK_SIZE = 20  # C, as the authors' command line
EPISODES_PER_TASK = 5_000


def sample_episode(keyframes: dict[str, Any], chunk_size: int, rounding: str) -> dict[str, Any]:
    """The states row of one episode: m points per segment, or why it cannot be sampled."""
    row = {
        "episode_id": keyframes["episode_id"],
        "status": "skipped",
        "points_per_segment": 0,
        "frames": [],
        "segments": [],
    }
    if keyframes["status"] != "ok":
        return row | {"error": f"no keyframes: {keyframes['error']}"}
    k, names = keyframes["keyframes"], keyframes["names"]
    span, n_segments = k[-1] - k[0], len(k) - 1
    m = points_per_segment(span, chunk_size, n_segments, rounding)
    if m < 1:
        return row | {
            "error": f"too short to sample: {span} frames between the first and last keyframe make "
            f"{span // chunk_size} chunks of {chunk_size} for {n_segments} segments (m = 0); lower --chunk-size"
        }
    frames, segments = sample_state_frames(k, m)
    for j in range(n_segments):
        if k[j + 1] - k[j] < m:
            return row | {
                "points_per_segment": m,
                "error": f"segment {j} ({names[j]!r}) spans {k[j + 1] - k[j]} frames, too few for the {m} "
                "intervals every segment gets; lower --chunk-size or check the keyframes",
            }
    return row | {"status": "ok", "error": None, "points_per_segment": m, "frames": frames, "segments": segments}


@dataclass(frozen=True)
class ChunkSizes:
    """C of eq. 1 for every source, with per-source overrides."""

    default: int = DEFAULT_CHUNK_SIZE
    per_source: tuple[tuple[str, int], ...] = ()

    @classmethod
    def parse(cls, values: list[str]) -> ChunkSizes:
        """`--chunk-size 20 --chunk-size metaworld=10` -> default 20, metaworld 10."""
        default, per_source = DEFAULT_CHUNK_SIZE, {}
        for value in values:
            name, sep, size = value.rpartition("=")
            if not size.isdigit() or int(size) < 1 or (sep and not name):
                raise ValueError(f"--chunk-size takes C or SOURCE=C with C >= 1, got {value!r}")
            if sep:
                per_source[name] = int(size)
            else:
                default = int(size)
        return cls(default, tuple(sorted(per_source.items())))

    def of(self, source: str) -> int:
        return dict(self.per_source).get(source, self.default)


@dataclass(frozen=True)
class SampleConfig:
    chunk_size: ChunkSizes = option(
        ChunkSizes(),
        flag="--chunk-size",
        cli_type=list[str] | None,
        parse=ChunkSizes.parse,
        show=str(DEFAULT_CHUNK_SIZE),
        help="C of eq. 1 (frames per sample point), or SOURCE=C for one source; repeatable.",
    )
    rounding: str = option("floor", help="floor (the paper's eq. 1) or round (the authors' code).")

    def __post_init__(self):
        check_choice(self.rounding, ROUNDING_MODES, "rounding")

    def params(self) -> dict[str, Any]:
        return {"chunk_size": self.chunk_size.default, "per_source": dict(self.chunk_size.per_source),
                "rounding": self.rounding}  # fmt: skip


@dataclass(frozen=True)
class SampleTask(StageTask):
    counted = "keyframes"
    keyframes: list[dict[str, Any]]  # keyframes rows of a batch of episodes
    chunk_sizes: list[int]  # C of each
    rounding: str


class SampleStage(Stage):
    name = "sample"
    outputs = ("states",)

    def plan(self) -> list[SampleTask]:
        episodes = self.corpus.read(EPISODES)
        source_of = dict(
            zip(episodes.column("episode_id").to_pylist(), episodes.column("source").to_pylist(), strict=True)
        )
        sources = sorted(set(source_of.values()))
        if unknown := sorted({name for name, _ in self.config.chunk_size.per_source} - set(sources)):
            raise ValueError(f"--chunk-size for source(s) {unknown} not in the corpus ({sources})")
        keyframes = self.corpus.read(KEYFRAMES).sort_by("episode_id").to_pylist()
        sizes = [self.config.chunk_size.of(source_of[k["episode_id"]]) for k in keyframes]
        step = EPISODES_PER_TASK
        return [
            SampleTask(f"batch-{i // step:06d}", keyframes[i : i + step], sizes[i : i + step], self.config.rounding)
            for i in range(0, len(keyframes), step)
        ]

    @staticmethod
    def run_task(task: SampleTask) -> dict[str, pa.Table]:
        rows = [sample_episode(k, c, task.rounding) for k, c in zip(task.keyframes, task.chunk_sizes, strict=True)]
        return {"states": pa.Table.from_pylist(rows, schema=STATES.schema)}

    def publish(self, tasks, parts, work_dir) -> dict[str, str]:
        table = pa.concat_tables([part["states"] for part in parts]) if parts else STATES.schema.empty_table()
        return {STATES.filename: self.corpus.write(STATES, table)}


def build_states(
    corpus: Corpus, config: SampleConfig | None = None, executor: Executor | None = None
) -> tuple[pa.Table, bool]:
    """(states table, whether it was rebuilt)."""
    rebuilt = SampleStage(corpus, config or SampleConfig()).run(executor)
    return corpus.read(STATES), rebuilt


def usable_states(states: pa.Table) -> pa.Table:
    return states.filter(pc.equal(states.column("status"), "ok"))
