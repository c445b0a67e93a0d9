"""The folder an export writes into: empty, or a previous export that may be replaced."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

from grm import __version__
from grm.atomic import write_json_atomic

MARKER = "grm_export.json"


def prepare_export_dir(out: Path, kind: str) -> None:
    """Empty `out` if it holds an earlier grm export; refuse a folder with anything else in it."""
    if out.exists() and any(out.iterdir()):
        marker = out / MARKER
        if not marker.exists():
            raise ValueError(f"{out} is not empty and holds no earlier grm export ({MARKER}); pick an empty folder")
        shutil.rmtree(out)
    out.mkdir(parents=True, exist_ok=True)


def finish_export(out: Path, kind: str, counts: dict[str, int]) -> None:
    """Written last: an export without its marker is incomplete."""
    write_json_atomic({"kind": kind, "grm": __version__, "rows": counts}, out / MARKER)


def read_marker(out: Path) -> dict:
    return json.loads((out / MARKER).read_text())
