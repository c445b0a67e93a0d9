"""`meta/grm_episodes.parquet`: what a generated LeRobot dataset knows about its episodes beyond lerobot's own
metadata (outcome from the simulator, how the episode was made, ground-truth sub-task keyframes).

`grm datagen` writes it; `grm ingest` reads it when present.
"""

from __future__ import annotations

import pyarrow as pa

from grm.contracts.episodes import DATASET_KEYFRAME_TYPE
from grm.contracts.table import TableContract
from grm.vocabulary import OUTCOMES

SIDECAR_PATH = "meta/grm_episodes.parquet"

EPISODE_SIDECAR = TableContract(
    filename=SIDECAR_PATH,
    schema=pa.schema(
        [
            pa.field("episode_index", pa.int64(), nullable=False),  # lerobot's episode index
            pa.field("outcome", pa.string(), nullable=False),
            pa.field("task_variants", pa.list_(pa.string()), nullable=False),
            pa.field("keyframes", pa.list_(DATASET_KEYFRAME_TYPE), nullable=False),
            pa.field("generation_mode", pa.string(), nullable=False),  # e.g. expert, partial:stop
            pa.field("max_progress", pa.float64(), nullable=False),  # ground-truth progress reached, [0, 1]
            pa.field("final_success", pa.bool_(), nullable=False),  # the simulator's flag on the last frame
            pa.field("generator_task", pa.string(), nullable=False),  # e.g. the Metaworld environment name
            pa.field("seed", pa.int64(), nullable=False),
        ]
    ),
    key=("episode_index",),
    choices={"outcome": OUTCOMES},
)
