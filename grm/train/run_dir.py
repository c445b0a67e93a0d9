"""A run directory: what was trained on what, checkpoints, metrics, and the final model.

RUN/run.json              kind, arguments, corpus and its fingerprint, parent run
RUN/metrics.csv           one row per logged step
RUN/checkpoints/step-N/   optimizer, scheduler, RNG and data position (for --resume)
RUN/model/                the model (save_pretrained), written at the end
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path
from typing import Any

from grm.atomic import write_json_atomic

RUN_FILE = "run.json"
KEEP_CHECKPOINTS = 3


class RunError(RuntimeError):
    """The run directory cannot be used as asked."""


def open_run(path: Path, identity: dict[str, Any], resume: bool) -> Path:
    """Create or reopen a run; a folder holding another run, or a finished one without --resume, is refused."""
    path = Path(path)
    record = path / RUN_FILE
    if record.exists():
        existing = json.loads(record.read_text())
        if existing["identity"] != identity:
            changed = sorted(k for k in identity if existing["identity"].get(k) != identity[k])
            raise RunError(f"{path} holds another run (differs in {changed}); pick another --run")
        if not resume:
            raise RunError(f"{path} already holds this run; pass --resume to continue it, or pick another --run")
        return path
    if path.exists() and any(path.iterdir()):
        raise RunError(f"{path} is not empty and holds no grm run ({RUN_FILE}); pick another --run")
    if resume:
        raise RunError(f"{path}: nothing to resume")
    path.mkdir(parents=True, exist_ok=True)
    write_json_atomic({"identity": identity}, record)
    return path


def join_run(path: Path, identity: dict[str, Any]) -> Path:
    """The run another process (the main one) opened: it must exist and be this run."""
    record = Path(path) / RUN_FILE
    if not record.exists() or json.loads(record.read_text())["identity"] != identity:
        raise RunError(f"{path}: the main process did not open this run (see its error)")
    return Path(path)


def checkpoint_dir(run: Path, step: int) -> Path:
    return run / "checkpoints" / f"step-{step:07d}"


def latest_checkpoint(run: Path) -> Path | None:
    found = sorted((run / "checkpoints").glob("step-*")) if (run / "checkpoints").exists() else []
    complete = [c for c in found if (c / "position.json").exists()]  # written last: an interrupted save is ignored
    return complete[-1] if complete else None


def prune_checkpoints(run: Path) -> None:
    found = sorted((run / "checkpoints").glob("step-*"))
    for old in found[:-KEEP_CHECKPOINTS]:
        shutil.rmtree(old, ignore_errors=True)


def append_metrics(run: Path, row: dict[str, Any]) -> None:
    path = run / "metrics.csv"
    new = not path.exists()
    with open(path, "a", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(row))
        if new:
            writer.writeheader()
        writer.writerow(row)


def read_metrics(run: Path) -> list[dict[str, str]]:
    path = Path(run) / "metrics.csv"
    if not path.exists():
        return []
    with open(path) as f:
        return list(csv.DictReader(f))


def truncate_metrics(run: Path, after_step: int) -> None:
    """Forget metrics logged after a checkpoint (a resumed run logs those steps again)."""
    rows = [r for r in read_metrics(run) if int(r["step"]) <= after_step]
    path = Path(run) / "metrics.csv"
    if not path.exists():
        return
    path.unlink()
    for row in rows:
        append_metrics(run, row)
