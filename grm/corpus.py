"""A corpus is a directory of validated Parquet tables plus `manifest.json`.

Stages build corpora on the local disk; training also reads one in place at an
fsspec URL (a shared filesystem or an object store) through `open_corpus`.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING

import pyarrow as pa
import pyarrow.parquet as pq

from grm.atomic import write_parquet_atomic
from grm.contracts.table import ContractError, TableContract
from grm.fingerprint import fingerprint_file
from grm.manifest import Manifest

if TYPE_CHECKING:
    from fsspec import AbstractFileSystem


class MissingFilesystemError(ImportError):
    """A corpus URL whose fsspec filesystem package is not installed."""


class Corpus:
    """A corpus on the local disk: stages read and write it."""

    filesystem: AbstractFileSystem | None = None  # None: pyarrow opens local paths itself

    def __init__(self, root: Path | str):
        self.root = Path(root)

    def __repr__(self) -> str:
        return f"Corpus({str(self.root)!r})"

    @property
    def manifest(self) -> Manifest:
        return Manifest.load(self.root / "manifest.json")

    def location(self, relative: str) -> Path:
        """Where a file of the corpus lies, as `read_parquet` and `parquet_file` take it."""
        return self.root / relative

    def path(self, contract: TableContract) -> Path:
        return self.location(contract.filename)

    def has(self, contract: TableContract) -> bool:
        return self.path(contract).exists()

    def work_dir(self, stage: str) -> Path:
        """Scratch space for a stage's resumable partial results."""
        return self.root / ".work" / stage

    def prune_work_dirs(self) -> None:
        """Remove scratch folders left empty (a finished stage removes what it put there)."""
        for folder in sorted((self.root / ".work").glob("**/"), key=lambda p: -len(p.parts)):
            if folder.is_dir() and not any(folder.iterdir()):
                folder.rmdir()

    def size(self, relative: str) -> int | None:
        """Bytes of a file of the corpus; None when it is missing."""
        path = self.location(relative)
        return path.stat().st_size if path.is_file() else None

    def read(self, contract: TableContract) -> pa.Table:
        path = self.path(contract)
        if not self.has(contract):
            raise _not_built(self, contract.filename)
        try:
            table = self.read_parquet(path)
        except (OSError, pa.ArrowException) as exc:
            raise self.unreadable(contract.filename, exc) from exc
        return contract.validate(table, str(path))

    def unreadable(self, relative: str, exc: BaseException) -> ContractError:
        """The error for a damaged file of the corpus: which one, and the stage that writes it again."""
        written_by = [name for name, record in self.manifest.stages.items() if relative in record.outputs]
        fix = f"delete it and re-run `grm {written_by[0]}`" if written_by else "rebuild the corpus"
        return ContractError(f"{self.location(relative)}: unreadable Parquet ({exc}); {fix}")

    def shard_paths(self, contract: TableContract) -> list[Path]:
        """The shards of a sharded table (a directory of part-NNNNN.parquet files), in order."""
        directory = self.root / contract.filename
        if not directory.is_dir():
            raise _not_built(self, f"{contract.filename}/")
        return sorted(directory.glob("part-*.parquet"))

    def iter_shards(self, contract: TableContract, columns: list[str] | None = None) -> Iterator[pa.Table]:
        """The shards of a sharded table, one at a time; every row is validated when all columns are read."""
        for path in self.shard_paths(contract):
            try:
                schema = pq.read_schema(path, filesystem=self.filesystem)
                table = self.read_parquet(path, columns)
            except (OSError, pa.ArrowException) as exc:
                raise self.unreadable(f"{contract.filename}/{Path(path).name}", exc) from exc
            if not schema.equals(contract.schema, check_metadata=False):
                raise ContractError(f"{path}: schema differs from the {contract.filename} contract")
            yield contract.validate(table, str(path)) if columns is None else table

    def read_shards(self, contract: TableContract, columns: list[str] | None = None) -> pa.Table:
        """All shards of a sharded table; every row is validated when all columns are read."""
        tables = list(self.iter_shards(contract, columns))
        empty = contract.schema.empty_table()
        return pa.concat_tables(tables) if tables else (empty if columns is None else empty.select(columns))

    def read_parquet(self, path: Path | str, columns: list[str] | None = None) -> pa.Table:
        """A Parquet file of the corpus (a path from `path`, `location` or `shard_paths`)."""
        return pq.read_table(path, columns=columns, filesystem=self.filesystem)

    def parquet_file(self, relative: str) -> pq.ParquetFile:
        """A Parquet file of the corpus opened for reading row groups."""
        return pq.ParquetFile(self.location(relative), filesystem=self.filesystem)

    def write(self, contract: TableContract, table: pa.Table) -> str:
        """Validate and atomically write a table; return the sha256 of the written file."""
        path = self.path(contract)
        table = contract.conform(table, str(path))
        write_parquet_atomic(table, path)
        return fingerprint_file(path)


class RemoteCorpus(Corpus):
    """A corpus read in place at an fsspec URL (s3://, gs://, memory://, file://...); only stages write corpora."""

    def __init__(self, url: str):
        self.root = url.rstrip("/")
        self.filesystem, self._base = _filesystem(self.root)

    @property
    def manifest(self) -> Manifest:
        path = self.location("manifest.json")
        data = self.filesystem.cat_file(path) if self.filesystem.exists(path) else None
        return Manifest.parse(f"{self.root}/manifest.json", data)

    def location(self, relative: str) -> str:
        return f"{self._base}/{relative}"

    def has(self, contract: TableContract) -> bool:
        return self.filesystem.exists(self.path(contract))

    def size(self, relative: str) -> int | None:
        path = self.location(relative)
        return self.filesystem.size(path) if self.filesystem.isfile(path) else None

    def shard_paths(self, contract: TableContract) -> list[str]:
        directory = self.path(contract)
        if not self.filesystem.isdir(directory):
            raise _not_built(self, f"{contract.filename}/")
        return sorted(self.filesystem.glob(f"{directory}/part-*.parquet"))


def open_corpus(location: Path | str) -> Corpus:
    """The corpus at a local path (made absolute) or at an fsspec URL, for reading."""
    return RemoteCorpus(str(location)) if "://" in str(location) else Corpus(Path(location).resolve())


def _filesystem(url: str) -> tuple[AbstractFileSystem, str]:
    from fsspec.core import url_to_fs

    try:
        return url_to_fs(url)
    except ImportError as exc:
        missing = getattr(exc.__cause__, "name", None) or exc.name  # the module that failed to import
        advice = f"the {missing} package: pip install {missing}" if missing else f"its filesystem package ({exc})"
        raise MissingFilesystemError(f"reading {url} needs {advice}") from exc


def _not_built(corpus: Corpus, name: str) -> FileNotFoundError:
    return FileNotFoundError(f"{corpus.root} has no {name}: run the stage that builds it first")
