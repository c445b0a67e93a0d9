"""`episodes.parquet`: one row per ingested episode, usable or quarantined."""

from __future__ import annotations

import pyarrow as pa

from grm.contracts.table import TableContract
from grm.vocabulary import CANONICAL_VIEWS, DOMAINS, EPISODE_STATUSES, OUTCOMES, SOURCE_FORMATS, SPLITS

# Where one view's frames live. A LeRobot v3 video file holds many episodes back to
# back, so the episode is the [from_timestamp, to_timestamp) window of the file;
# a standalone per-episode video has both bounds null and starts at its first frame.
VIDEO_TYPE = pa.struct(
    [
        pa.field("view", pa.string(), nullable=False),  # canonical view name
        pa.field("camera", pa.string(), nullable=False),  # the source's own camera key
        pa.field("path", pa.string(), nullable=False),  # absolute path of the video file
        pa.field("from_timestamp", pa.float64()),
        pa.field("to_timestamp", pa.float64()),
    ]
)

# A sub-task segment as the dataset itself annotates it (frames are episode-relative).
DATASET_KEYFRAME_TYPE = pa.struct(
    [
        pa.field("name", pa.string(), nullable=False),
        pa.field("start_frame", pa.int64(), nullable=False),
        pa.field("end_frame", pa.int64(), nullable=False),
    ]
)

EPISODE_RECORD_FIELDS = [
    pa.field("episode_id", pa.string(), nullable=False),  # "<source>:<episode key>", never row order
    pa.field("source", pa.string(), nullable=False),
    pa.field("source_key", pa.string(), nullable=False),  # the episode's key inside its source
    pa.field("format", pa.string(), nullable=False),
    pa.field("uri", pa.string(), nullable=False),  # dataset root or episode directory
    pa.field("task", pa.string()),  # canonical task text; null only when quarantined
    pa.field("task_variants", pa.list_(pa.string()), nullable=False),  # paraphrases, canonical excluded
    pa.field("views", pa.list_(pa.string()), nullable=False),
    pa.field("videos", pa.list_(VIDEO_TYPE), nullable=False),  # one per view, same order
    pa.field("n_frames", pa.int64(), nullable=False),
    pa.field("fps", pa.float64(), nullable=False),
    pa.field("outcome", pa.string(), nullable=False),
    pa.field("domain", pa.string(), nullable=False),
    pa.field("embodiment", pa.string(), nullable=False),
    pa.field("weight", pa.float64(), nullable=False),  # the source's mix weight
    pa.field("status", pa.string(), nullable=False),
    pa.field("error", pa.string()),  # why the episode is quarantined
    pa.field("keyframes_source", pa.string()),  # where the dataset's own keyframes came from
    pa.field("dataset_keyframes", pa.list_(DATASET_KEYFRAME_TYPE)),
]
SPLIT_FIELD = pa.field("split", pa.string(), nullable=False)

# What ingest computes per episode; the split is added when the corpus table is assembled.
EPISODE_RECORD_SCHEMA = pa.schema(EPISODE_RECORD_FIELDS)
EPISODES_SCHEMA = pa.schema([*EPISODE_RECORD_FIELDS, SPLIT_FIELD])


def _check_usable_rows(table: pa.Table) -> list[str]:
    problems = []
    cols = table.select(["episode_id", "status", "error", "task", "n_frames", "fps", "views", "videos"])
    for row in cols.to_pylist():
        eid = row["episode_id"]
        if row["status"] == "quarantined":
            if not row["error"]:
                problems.append(f"{eid}: quarantined without an error")
            continue
        if row["error"]:
            problems.append(f"{eid}: status ok but error {row['error']!r}")
        if not row["task"]:
            problems.append(f"{eid}: usable episode without a task")
        if row["n_frames"] <= 0 or row["fps"] <= 0:
            problems.append(f"{eid}: n_frames={row['n_frames']} fps={row['fps']} must be positive")
        if not row["views"] or len(set(row["views"])) != len(row["views"]):
            problems.append(f"{eid}: views {row['views']} must be non-empty and distinct")
        if [v["view"] for v in row["videos"]] != row["views"]:
            problems.append(f"{eid}: videos do not match views {row['views']}")
    return problems


_EPISODE_CHOICES = {
    "format": SOURCE_FORMATS,
    "views": CANONICAL_VIEWS,
    "outcome": OUTCOMES,
    "domain": DOMAINS,
    "status": EPISODE_STATUSES,
}

EPISODE_RECORDS = TableContract(
    filename="episode records",
    schema=EPISODE_RECORD_SCHEMA,
    key=("episode_id",),
    choices=_EPISODE_CHOICES,
    row_checks=(_check_usable_rows,),
)
EPISODES = TableContract(
    filename="episodes.parquet",
    schema=EPISODES_SCHEMA,
    key=("episode_id",),
    choices={**_EPISODE_CHOICES, "split": SPLITS},
    row_checks=(_check_usable_rows,),
)
