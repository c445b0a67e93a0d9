"""Arrow schemas and row rules of the corpus tables (see DESIGN.md for the data flow)."""

from grm.contracts.episodes import EPISODE_RECORDS, EPISODES
from grm.contracts.table import ContractError, TableContract

__all__ = ["EPISODES", "EPISODE_RECORDS", "ContractError", "TableContract"]
