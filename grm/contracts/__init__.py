"""Arrow schemas and row rules of the corpus tables (see DESIGN.md for the data flow)."""

from grm.contracts.dataset_sidecar import EPISODE_SIDECAR, SIDECAR_PATH
from grm.contracts.episodes import EPISODE_RECORDS, EPISODES
from grm.contracts.table import ContractError, TableContract

__all__ = ["EPISODES", "EPISODE_RECORDS", "EPISODE_SIDECAR", "SIDECAR_PATH", "ContractError", "TableContract"]
