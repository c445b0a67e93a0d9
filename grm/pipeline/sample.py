"""`grm sample`: adaptive sampling of each episode's states (eq. 1) -> `states.parquet`."""

from __future__ import annotations

from typing import Any

import pyarrow as pa
import pyarrow.compute as pc

from grm.console import progress_bar
from grm.contracts import EPISODES, KEYFRAMES, STATES
from grm.corpus import Corpus
from grm.executor import Executor, LocalExecutor
from grm.hops import ROUNDING_MODES, points_per_segment, sample_state_frames
from grm.pipeline.resumable import Task, run_tasks
from grm.stages import StageRun

STAGE = "sample"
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


def parse_chunk_sizes(values: list[str]) -> tuple[int, dict[str, int]]:
    """`--chunk-size 20 --chunk-size metaworld=10` -> (default, per-source overrides)."""
    default, per_source = DEFAULT_CHUNK_SIZE, {}
    for value in values:
        name, sep, size = value.rpartition("=")
        if not size.isdigit() or int(size) < 1 or (sep and not name):
            raise ValueError(f"--chunk-size takes C or SOURCE=C with C >= 1, got {value!r}")
        if sep:
            per_source[name] = int(size)
        else:
            default = int(size)
    return default, per_source


def states_batch(keyframes: list[dict[str, Any]], chunk_sizes: list[int], rounding: str) -> dict[str, pa.Table]:
    """One resumable task: the states rows of a batch of episodes."""
    rows = [sample_episode(k, c, rounding) for k, c in zip(keyframes, chunk_sizes, strict=True)]
    return {"states": pa.Table.from_pylist(rows, schema=STATES.schema)}


def build_states(
    corpus: Corpus,
    chunk_size: int = DEFAULT_CHUNK_SIZE,
    per_source: dict[str, int] | None = None,
    rounding="floor",
    executor: Executor | None = None,
) -> tuple[pa.Table, bool]:
    """(states table, whether it was rebuilt)."""
    if rounding not in ROUNDING_MODES:
        raise ValueError(f"rounding must be one of {ROUNDING_MODES}, got {rounding!r}")
    per_source = dict(sorted((per_source or {}).items()))
    params = {"chunk_size": chunk_size, "per_source": per_source, "rounding": rounding}
    run = StageRun.plan(corpus, STAGE, params, "pyarrow")
    if run.is_done(corpus):
        return corpus.read(STATES), False
    episodes = corpus.read(EPISODES)
    source_of = dict(zip(episodes.column("episode_id").to_pylist(), episodes.column("source").to_pylist(), strict=True))
    unknown = sorted(set(per_source) - set(source_of.values()))
    if unknown:
        raise ValueError(f"--chunk-size for source(s) {unknown} not in the corpus ({sorted(set(source_of.values()))})")
    keyframes = corpus.read(KEYFRAMES).sort_by("episode_id").to_pylist()
    sizes = [per_source.get(source_of[k["episode_id"]], chunk_size) for k in keyframes]
    step = EPISODES_PER_TASK
    tasks = [
        Task(
            f"batch-{i // step:06d}", (keyframes[i : i + step], sizes[i : i + step], rounding), len(sizes[i : i + step])
        )
        for i in range(0, len(keyframes), step)
    ]
    with progress_bar() as progress:
        bar = progress.add_task("sample", total=len(keyframes))
        parts = run_tasks(
            states_batch, tasks, run.work_dir(corpus), executor or LocalExecutor(), ("states",),
            lambda n: progress.advance(bar, n),
        )  # fmt: skip
    table = pa.concat_tables([part["states"] for part in parts]) if parts else STATES.schema.empty_table()
    run.record(corpus, {STATES.filename: corpus.write(STATES, table)})
    return table, True


def usable_states(states: pa.Table) -> pa.Table:
    return states.filter(pc.equal(states.column("status"), "ok"))
