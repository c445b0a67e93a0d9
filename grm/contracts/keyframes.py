"""`keyframes.parquet`: each episode's sub-task boundaries K_0..K_N, their names and where they came from."""

from __future__ import annotations

import pyarrow as pa
import pyarrow.compute as pc

from grm.contracts.table import TableContract, skipped_rows_have_reasons
from grm.vocabulary import KEYFRAME_PROVENANCES, STAGE_STATUSES


def _check(table: pa.Table) -> list[str]:
    problems = []
    for row in (
        table.filter(pc.equal(table.column("status"), "ok")).select(["episode_id", "keyframes", "names"]).to_pylist()
    ):
        eid, k = row["episode_id"], row["keyframes"]
        if len(k) < 2 or len(row["names"]) != len(k) - 1:
            problems.append(f"{eid}: {len(k)} keyframes need {len(k) - 1} names, got {len(row['names'])}")
        elif any(b <= a for a, b in zip(k, k[1:], strict=False)):
            problems.append(f"{eid}: keyframes {k} are not strictly increasing")
    return problems


KEYFRAMES = TableContract(
    filename="keyframes.parquet",
    schema=pa.schema(
        [
            pa.field("episode_id", pa.string(), nullable=False),
            pa.field("status", pa.string(), nullable=False),
            pa.field("error", pa.string()),  # why the episode has no usable keyframes
            pa.field("provenance", pa.string(), nullable=False),
            pa.field("detail", pa.string()),  # e.g. the file the keyframes were read from
            pa.field("keyframes", pa.list_(pa.int64()), nullable=False),  # K_0..K_N, episode frame indices
            pa.field("names", pa.list_(pa.string()), nullable=False),  # segment j = [K_j, K_j+1] does names[j]
            pa.field("flagged", pa.bool_(), nullable=False),  # a stand-in (one segment spanning the episode)
        ]
    ),
    key=("episode_id",),
    choices={"status": STAGE_STATUSES, "provenance": KEYFRAME_PROVENANCES},
    row_checks=(skipped_rows_have_reasons, _check),
)
