"""`manifest.json`: which stage produced which table, from what, with which code.

A stage compares its parameters, input fingerprints and code version with its
record here; when all match, its outputs are current and re-running is a no-op.
A later stage records the fingerprints of the tables it read, so it can tell
when an upstream table changed under it.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from grm import __version__
from grm.atomic import write_json_atomic

MANIFEST_FORMAT = 1


@dataclass
class StageRecord:
    params: dict[str, Any]
    inputs: dict[str, str]  # input name -> fingerprint
    outputs: dict[str, str]  # table file name -> sha256 of its bytes
    versions: dict[str, str] = field(default_factory=dict)  # grm and the libraries that shaped the output
    sizes: dict[str, int] = field(default_factory=dict)  # table file name -> bytes (absent in older manifests)

    def same_run(self, params: dict[str, Any], inputs: dict[str, str], versions: dict[str, str]) -> bool:
        return self.params == params and self.inputs == inputs and self.versions == versions


@dataclass
class Manifest:
    path: Path | str  # a URL for a corpus read through fsspec (never recorded into)
    stages: dict[str, StageRecord] = field(default_factory=dict)

    @classmethod
    def load(cls, path: Path) -> Manifest:
        return cls.parse(path, path.read_bytes() if path.exists() else None)

    @classmethod
    def parse(cls, path: Path | str, data: bytes | None) -> Manifest:
        """The manifest at `path` from its bytes (None: there is none yet)."""
        if data is None:
            return cls(path)
        try:
            raw = json.loads(data)
            if raw.get("format") != MANIFEST_FORMAT:
                raise ValueError(f"unsupported manifest format {raw.get('format')!r}")
            stages = {name: StageRecord(**record) for name, record in raw["stages"].items()}
        except (ValueError, KeyError, TypeError) as exc:
            raise ValueError(f"{path}: unreadable manifest ({exc}); move it away to rebuild the corpus") from exc
        return cls(path, stages)

    def record(self, stage: str, record: StageRecord) -> None:
        """Store the stage's record and write the manifest atomically."""
        self.stages[stage] = record
        write_json_atomic(
            {"format": MANIFEST_FORMAT, "stages": {name: asdict(r) for name, r in sorted(self.stages.items())}},
            self.path,
        )


def code_versions(*libraries: str) -> dict[str, str]:
    """grm's version plus the installed versions of `libraries` (their output format can differ)."""
    from importlib.metadata import version

    return {"grm": __version__, **{lib: version(lib) for lib in libraries}}
