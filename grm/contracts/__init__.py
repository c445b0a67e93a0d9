"""Arrow schemas and row rules of the corpus tables (every column: docs/corpus.md)."""

from grm.contracts.dataset_sidecar import EPISODE_SIDECAR, SIDECAR_PATH
from grm.contracts.episodes import EPISODE_RECORDS, EPISODES
from grm.contracts.frames import FRAME_INDEX, FRAMES
from grm.contracts.keyframes import KEYFRAMES
from grm.contracts.pairs import PAIR_EPISODES, PAIRS
from grm.contracts.states import STATES
from grm.contracts.table import ContractError, TableContract

__all__ = [
    "EPISODES",
    "EPISODE_RECORDS",
    "EPISODE_SIDECAR",
    "FRAMES",
    "FRAME_INDEX",
    "KEYFRAMES",
    "PAIRS",
    "PAIR_EPISODES",
    "SIDECAR_PATH",
    "STATES",
    "ContractError",
    "TableContract",
]
