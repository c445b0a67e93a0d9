"""Atomic file writes: a reader sees the old file or the new one, never half of either."""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import pyarrow as pa
import pyarrow.parquet as pq

PARQUET_OPTIONS = {"compression": "zstd", "compression_level": 3}


def _umask() -> int:
    """The process's umask, read without changing it where Linux says it (os.umask can only set it)."""
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    except OSError:
        pass
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def give_default_mode(path: Path) -> None:
    """The permissions a plain open() would have given `path` (for writers that create files 0600)."""
    os.chmod(path, 0o666 & ~_umask())


@contextmanager
def atomic_path(path: Path) -> Iterator[Path]:
    """A temporary file beside `path` to write; fsynced and renamed over `path` when the block ends cleanly."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        give_default_mode(tmp)  # after the writer: some (safetensors) replace the file with their own 0600 one
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_atomic(path: Path, write: Callable[[Path], None]) -> None:
    """Call `write(tmp)` on a temporary file beside `path`, fsync it, then rename it over `path`."""
    with atomic_path(path) as tmp:
        write(tmp)


def write_row_groups(writer: pq.ParquetWriter, table: pa.Table, row_groups_by: str | None = None) -> None:
    """Append `table`; with `row_groups_by`, each run of equal values of that column is one row group."""
    if row_groups_by is None or len(table) == 0:
        writer.write_table(table)
        return
    values = table.column(row_groups_by).to_pylist()
    starts = [i for i in range(len(values)) if i == 0 or values[i] != values[i - 1]]
    for a, b in zip(starts, [*starts[1:], len(values)], strict=True):
        writer.write_table(table.slice(a, b - a), row_group_size=b - a)


def write_parquet_atomic(table: pa.Table, path: Path, row_groups_by: str | None = None) -> None:
    """Write a Parquet file atomically; with `row_groups_by`, each run of equal values is one row group."""
    with atomic_path(path) as tmp, pq.ParquetWriter(tmp, table.schema, **PARQUET_OPTIONS) as writer:
        write_row_groups(writer, table, row_groups_by)


def write_json_atomic(value: Any, path: Path) -> None:
    text = json.dumps(value, indent=2, sort_keys=True) + "\n"
    write_atomic(path, lambda tmp: tmp.write_text(text))
