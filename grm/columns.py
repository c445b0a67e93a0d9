"""Column references like `action[3]` or `observation.state[0:3]`: a data column, optionally a slice of it."""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np

_SPEC = re.compile(r"^(?P<name>[A-Za-z0-9_.]+)(\[(?P<start>\d+)(?P<range>:(?P<stop>\d+))?\])?$")


@dataclass(frozen=True)
class ColumnRef:
    name: str
    start: int | None = None  # None: the whole column
    stop: int | None = None  # None with a start: the single element `start`

    @classmethod
    def parse(cls, text: str) -> ColumnRef:
        match = _SPEC.match(text)
        if match is None:
            raise ValueError(f"{text!r} is not a column reference (COLUMN, COLUMN[i] or COLUMN[a:b])")
        start = int(match["start"]) if match["start"] is not None else None
        stop = int(match["stop"]) if match["stop"] is not None else None
        if start is not None and stop is not None and stop <= start:
            raise ValueError(f"{text!r}: empty slice")
        return cls(match["name"], start, stop)

    def select(self, values: np.ndarray) -> np.ndarray:
        """(rows, k) float array of the referenced elements of a (rows,) or (rows, dims) column."""
        values = np.asarray(values, dtype=np.float64)
        values = values[:, None] if values.ndim == 1 else values
        if self.start is None:
            return values
        stop = self.stop if self.stop is not None else self.start + 1
        if stop > values.shape[1]:
            raise ValueError(f"{self}: the column has {values.shape[1]} elements")
        return values[:, self.start : stop]

    def __str__(self) -> str:
        if self.start is None:
            return self.name
        return f"{self.name}[{self.start}]" if self.stop is None else f"{self.name}[{self.start}:{self.stop}]"
