"""A corpus is a directory of validated Parquet tables plus `manifest.json`."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq

from grm.atomic import write_parquet_atomic
from grm.contracts.table import ContractError, TableContract
from grm.fingerprint import fingerprint_file
from grm.manifest import Manifest


class Corpus:
    def __init__(self, root: Path | str):
        self.root = Path(root)

    def __repr__(self) -> str:
        return f"Corpus({str(self.root)!r})"

    @property
    def manifest(self) -> Manifest:
        return Manifest.load(self.root / "manifest.json")

    def path(self, contract: TableContract) -> Path:
        return self.root / contract.filename

    def has(self, contract: TableContract) -> bool:
        return self.path(contract).exists()

    def work_dir(self, stage: str) -> Path:
        """Scratch space for a stage's resumable partial results."""
        return self.root / ".work" / stage

    def read(self, contract: TableContract) -> pa.Table:
        path = self.path(contract)
        if not path.exists():
            raise FileNotFoundError(f"{self.root} has no {contract.filename}: run the stage that builds it first")
        try:
            table = pq.read_table(path)
        except (OSError, pa.ArrowException) as exc:
            raise ContractError(f"{path}: unreadable Parquet ({exc})") from exc
        return contract.validate(table, str(path))

    def shard_paths(self, contract: TableContract) -> list[Path]:
        """The shards of a sharded table (a directory of part-NNNNN.parquet files), in order."""
        directory = self.root / contract.filename
        if not directory.is_dir():
            raise FileNotFoundError(f"{self.root} has no {contract.filename}/: run the stage that builds it first")
        return sorted(directory.glob("part-*.parquet"))

    def read_shards(self, contract: TableContract, columns: list[str] | None = None) -> pa.Table:
        """All shards of a sharded table; every row is validated when all columns are read."""
        tables = []
        for path in self.shard_paths(contract):
            if not pq.read_schema(path).equals(contract.schema, check_metadata=False):
                raise ContractError(f"{path}: schema differs from the {contract.filename} contract")
            table = pq.read_table(path, columns=columns)
            tables.append(contract.validate(table, str(path)) if columns is None else table)
        empty = contract.schema.empty_table()
        return pa.concat_tables(tables) if tables else (empty if columns is None else empty.select(columns))

    def write(self, contract: TableContract, table: pa.Table) -> str:
        """Validate and atomically write a table; return the sha256 of the written file."""
        path = self.path(contract)
        table = contract.conform(table, str(path))
        write_parquet_atomic(table, path)
        return fingerprint_file(path)
