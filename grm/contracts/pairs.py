"""`pairs/*.parquet`: hop-labelled (BEFORE, AFTER) training pairs, and `pair_episodes.parquet`, how each
episode's quotas were met.

Augmentations (view dropout, context dropout, permuted view order, replaced
references) are recorded as fields here, never baked into pixels.
"""

from __future__ import annotations

import pyarrow as pa
import pyarrow.compute as pc

from grm.contracts.table import TableContract, skipped_rows_have_reasons
from grm.vocabulary import CANONICAL_VIEWS, SPLITS, STAGE_STATUSES

PAIRS_DIR = "pairs"


def _check_pairs(table: pa.Table) -> list[str]:
    problems = []
    hop = table.column("hop")
    if pc.any(pc.or_(pc.less(hop, -1.0), pc.greater(hop, 1.0))).as_py():
        problems.append("hop outside [-1, 1]")
    zero = table.column("is_zero_hop")
    if pc.any(pc.and_(zero, pc.not_equal(hop, 0.0))).as_py():
        problems.append("zero-hop anchors with a non-zero hop")
    for row in table.select(["pair_id", "views", "view_mask", "init_visible", "goal_visible"]).to_pylist():
        if len(row["views"]) != len(row["view_mask"]) or not any(row["view_mask"]):
            problems.append(f"{row['pair_id']}: view mask must match the views and keep at least one")
        if not (row["init_visible"] or row["goal_visible"]):
            problems.append(f"{row['pair_id']}: context dropout masks one reference, never both")
    return problems[:10]


PAIRS = TableContract(
    filename=PAIRS_DIR,
    schema=pa.schema(
        [
            pa.field("pair_id", pa.string(), nullable=False),  # "<episode_id>:<pair>:<permutation>"
            pa.field("episode_id", pa.string(), nullable=False),
            pa.field("source", pa.string(), nullable=False),
            pa.field("split", pa.string(), nullable=False),
            pa.field("task", pa.string(), nullable=False),  # canonical text
            pa.field("task_text", pa.string(), nullable=False),  # the wording this pair shows (a paraphrase or not)
            pa.field("is_zero_hop", pa.bool_(), nullable=False),
            pa.field("before_state", pa.int32(), nullable=False),  # p
            pa.field("after_state", pa.int32()),  # q; null for a zero-hop anchor on an unsampled frame
            pa.field("before_frame", pa.int64(), nullable=False),
            pa.field("after_frame", pa.int64(), nullable=False),
            pa.field("before_phi", pa.float64(), nullable=False),
            pa.field("after_phi", pa.float64(), nullable=False),
            pa.field("hop", pa.float64(), nullable=False),  # eq. 2 (exactly 0 for anchors)
            pa.field("hop_percent", pa.int32(), nullable=False),  # the VLM's integer answer
            pa.field("gap", pa.int32(), nullable=False),  # |q - p| in sampled states (0 for anchors)
            pa.field("hop_bin", pa.int32()),  # stratum; null for anchors
            pa.field("gap_bin", pa.int32()),
            pa.field("reference_episode_id", pa.string(), nullable=False),  # whose init/goal frames (parity option)
            pa.field("init_frame", pa.int64(), nullable=False),
            pa.field("goal_frame", pa.int64(), nullable=False),
            pa.field("views", pa.list_(pa.string()), nullable=False),  # view order of this row
            pa.field("view_mask", pa.list_(pa.bool_()), nullable=False),  # False: dropped for this pair
            pa.field("init_visible", pa.bool_(), nullable=False),  # context dropout
            pa.field("goal_visible", pa.bool_(), nullable=False),
            pa.field("permutation", pa.int32(), nullable=False),  # 0: the episode's own view order
        ]
    ),
    key=("pair_id",),
    choices={"split": SPLITS, "views": CANONICAL_VIEWS},
    row_checks=(_check_pairs,),
)

PAIR_EPISODES = TableContract(
    filename="pair_episodes.parquet",
    schema=pa.schema(
        [
            pa.field("episode_id", pa.string(), nullable=False),
            pa.field("status", pa.string(), nullable=False),
            pa.field("error", pa.string()),
            pa.field("budget", pa.int64(), nullable=False),  # pairs asked of this episode (weight, task cap)
            pa.field("candidates", pa.int64(), nullable=False),  # distinct valid (p, q) pairs
            pa.field("hop_quota", pa.int64(), nullable=False),
            pa.field("hop_taken", pa.int64(), nullable=False),
            pa.field("zero_quota", pa.int64(), nullable=False),
            pa.field("zero_taken", pa.int64(), nullable=False),
            pa.field("cell_shortfall", pa.list_(pa.int32()), nullable=False),  # per hop_bin * n_gap + gap_bin
        ]
    ),
    key=("episode_id",),
    choices={"status": STAGE_STATUSES},
    row_checks=(skipped_rows_have_reasons,),
)
