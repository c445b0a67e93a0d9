"""A table contract: the Arrow schema of one corpus table plus the rules its rows obey.

Every table is validated against its contract when it is written and when it is
read, so a stage never consumes a table that another version or a hand edit broke.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import pyarrow as pa
import pyarrow.compute as pc


class ContractError(ValueError):
    """A table does not satisfy its contract; the message names the table and the rows."""


RowCheck = Callable[[pa.Table], list[str]]


def skipped_rows_have_reasons(table: pa.Table) -> list[str]:
    """Per-episode stage tables: a row with status `skipped` must say why in `error`, an `ok` row must not."""
    rows = table.select(["episode_id", "status", "error"]).to_pylist()
    return [
        f"{r['episode_id']}: status {r['status']} with error {r['error']!r}"
        for r in rows
        if (r["status"] == "skipped") != bool(r["error"])
    ]


@dataclass(frozen=True)
class TableContract:
    filename: str
    schema: pa.Schema
    key: tuple[str, ...]  # columns whose values together must be unique
    choices: Mapping[str, tuple[str, ...]] = field(default_factory=dict)  # closed vocabularies
    row_checks: tuple[RowCheck, ...] = ()

    def conform(self, table: pa.Table, where: str) -> pa.Table:
        """Reorder/cast `table` to the contract's schema, then validate it (used before writing)."""
        missing = [f.name for f in self.schema if f.name not in table.column_names]
        extra = [c for c in table.column_names if c not in self.schema.names]
        if missing or extra:
            raise ContractError(f"{where}: columns missing {missing} / unexpected {extra}")
        table = table.select(self.schema.names)
        nulls = self._null_problems(table)
        if nulls:
            raise ContractError(f"{where}: " + "; ".join(nulls))
        try:
            table = table.cast(self.schema)
        except (pa.ArrowInvalid, pa.ArrowTypeError, pa.ArrowNotImplementedError, ValueError) as exc:
            raise ContractError(f"{where}: cannot cast to the {self.filename} schema: {exc}") from exc
        return self.validate(table, where)

    def _null_problems(self, table: pa.Table) -> list[str]:
        return [
            f"column {f.name!r} has {table.column(f.name).null_count} null value(s)"
            for f in self.schema
            if not f.nullable and table.column(f.name).null_count
        ]

    def validate(self, table: pa.Table, where: str) -> pa.Table:
        """Raise ContractError naming every broken rule; return the table unchanged when it holds."""
        if not table.schema.equals(self.schema, check_metadata=False):
            raise ContractError(
                f"{where}: schema differs from the {self.filename} contract\n"
                f"expected:\n{self.schema}\nfound:\n{table.schema}"
            )
        problems = self._null_problems(table)
        counts = table.group_by(list(self.key)).aggregate([([], "count_all")])
        dupes = counts.filter(pc.greater(counts.column("count_all"), 1))
        if len(dupes):
            shown = [tuple(r[k] for k in self.key) for r in dupes.select(list(self.key)).slice(0, 5).to_pylist()]
            shown = [s[0] if len(s) == 1 else s for s in shown]
            problems.append(f"duplicate {', '.join(self.key)} values: {sorted(shown)}")
        for column, allowed in self.choices.items():
            values = table.column(column)
            if pa.types.is_list(values.type):
                values = pc.list_flatten(values)
            bad = set(pc.unique(values).to_pylist()) - set(allowed) - {None}
            if bad:
                problems.append(f"column {column!r} has invalid value(s) {sorted(bad)} (valid: {', '.join(allowed)})")
        if not problems:  # row checks assume the basic shape holds
            for check in self.row_checks:
                problems.extend(check(table))
        if problems:
            raise ContractError(f"{where}: " + "; ".join(problems))
        return table
