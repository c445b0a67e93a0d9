"""`states.parquet`: each episode's sampled states s_0..s_M (eq. 1), with Phi(s_i) = i / M."""

from __future__ import annotations

import pyarrow as pa
import pyarrow.compute as pc

from grm.contracts.table import TableContract, skipped_rows_have_reasons
from grm.vocabulary import STAGE_STATUSES


def _check(table: pa.Table) -> list[str]:
    problems = []
    for row in table.filter(pc.equal(table.column("status"), "ok")).to_pylist():
        eid, frames = row["episode_id"], row["frames"]
        if len(frames) < 2 or len(row["segments"]) != len(frames):
            problems.append(f"{eid}: needs >= 2 states with one segment each")
        elif any(b <= a for a, b in zip(frames, frames[1:], strict=False)):
            problems.append(f"{eid}: state frames are not strictly increasing")
    return problems


STATES = TableContract(
    filename="states.parquet",
    schema=pa.schema(
        [
            pa.field("episode_id", pa.string(), nullable=False),
            pa.field("status", pa.string(), nullable=False),
            pa.field("error", pa.string()),  # why the episode could not be sampled
            pa.field("points_per_segment", pa.int64(), nullable=False),  # m of eq. 1
            pa.field("frames", pa.list_(pa.int64()), nullable=False),  # frame of s_i; M = len - 1
            pa.field("segments", pa.list_(pa.int32()), nullable=False),  # keyframe segment of s_i
        ]
    ),
    key=("episode_id",),
    choices={"status": STAGE_STATUSES},
    row_checks=(skipped_rows_have_reasons, _check),
)
