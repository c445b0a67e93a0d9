"""`frames/*.parquet`: every frame a pair references, per view, decoded once and stored once as JPEG.

Rows are sorted by (episode_id, view, frame) and each episode is its own row
group, so a loader reads one episode's frames with one row-group read.
"""

from __future__ import annotations

import pyarrow as pa

from grm.contracts.table import TableContract, skipped_rows_have_reasons
from grm.vocabulary import CANONICAL_VIEWS, STAGE_STATUSES

FRAMES_DIR = "frames"

FRAMES = TableContract(
    filename=FRAMES_DIR,
    schema=pa.schema(
        [
            pa.field("episode_id", pa.string(), nullable=False),
            pa.field("view", pa.string(), nullable=False),
            pa.field("frame", pa.int64(), nullable=False),
            pa.field("jpeg", pa.binary(), nullable=False),
            pa.field("height", pa.int32(), nullable=False),
            pa.field("width", pa.int32(), nullable=False),
        ]
    ),
    key=("episode_id", "view", "frame"),
    choices={"view": CANONICAL_VIEWS},
)

FRAME_INDEX = TableContract(
    filename="frame_index.parquet",
    schema=pa.schema(
        [
            pa.field("episode_id", pa.string(), nullable=False),
            pa.field("status", pa.string(), nullable=False),
            pa.field("error", pa.string()),  # why its frames could not be stored
            pa.field("shard", pa.string()),  # e.g. frames/part-00003.parquet
            pa.field("row_group", pa.int32()),  # the episode's row group in that shard
            pa.field("frames", pa.int64(), nullable=False),  # distinct frames stored (per view)
        ]
    ),
    key=("episode_id",),
    choices={"status": STAGE_STATUSES},
    row_checks=(skipped_rows_have_reasons,),
)
