"""A run directory: what was trained on what, checkpoints, metrics, and the final model.

RUN/run.json              kind, arguments, corpus and its fingerprint, parent run
RUN/metrics.csv           one row per logged step
RUN/checkpoints/step-N/   optimizer, scheduler, RNG and data position (for --resume)
RUN/model/                the model (save_pretrained), written at the end
RUN/result.json           written after the model: the run finished (its last step, loss and val MSE)
"""

from __future__ import annotations

import csv
import json
import shutil
from pathlib import Path
from typing import Any

from grm.atomic import write_atomic, write_json_atomic

RUN_FILE = "run.json"
RESULT_FILE = "result.json"
KEEP_CHECKPOINTS = 3


class RunError(RuntimeError):
    """The run directory cannot be used as asked."""


def open_run(path: Path, identity: dict[str, Any], resume: bool, option: str = "--run") -> Path:
    """Create or reopen a run; a folder holding another run, or this unfinished one without --resume, is refused.

    `option`: the command's option naming the folder, for the messages."""
    path = Path(path)
    record = path / RUN_FILE
    if path.exists() and not path.is_dir():
        raise RunError(f"{path} is a file, not a run directory: pick another {option}")
    if record.exists():
        existing = _read_json(record, option)
        if existing.get("identity") != identity:
            changed = sorted(k for k in identity if (existing.get("identity") or {}).get(k) != identity[k])
            raise RunError(f"{path} holds another run (differs in {changed}); pick another {option}")
        if not resume and read_result(path) is None:
            raise RunError(f"{path} already holds this run; pass --resume to continue it, or pick another {option}")
        return path
    if path.exists() and any(path.iterdir()):
        raise RunError(f"{path} is not empty and holds no grm run ({RUN_FILE}); pick another {option}")
    if resume:
        raise RunError(f"{path}: nothing to resume")
    path.mkdir(parents=True, exist_ok=True)
    write_json_atomic({"identity": identity}, record)
    return path


def _read_json(path: Path, option: str) -> dict[str, Any]:
    try:
        value = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        raise RunError(f"{path} is unreadable ({exc}): the run is damaged; pick another {option}") from exc
    if not isinstance(value, dict):
        raise RunError(f"{path} is not a grm run record: pick another {option}")
    return value


def read_result(run: Path) -> dict[str, Any] | None:
    """What a finished run ended with ({step, loss, val_mse}); None while it has not finished."""
    path = Path(run) / RESULT_FILE
    return _read_json(path, "--run") if path.exists() else None


def record_result(run: Path, result: dict[str, Any]) -> None:
    """Written after the model: from here on the run is finished at `result["step"]`."""
    write_json_atomic(result, Path(run) / RESULT_FILE)


def last_logged(run: Path) -> dict[str, Any]:
    """The last metrics row, as a result (a resumed run that has no step left to take ends with it)."""
    rows = read_metrics(run)
    if not rows:
        return {}
    row = rows[-1]
    return {
        "step": int(row["step"]),
        "loss": float(row["loss"]),
        "val_mse": float(row["val_mse"]) if row["val_mse"] else "",
    }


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
    if rows:
        write_atomic(Path(run) / "metrics.csv", lambda tmp: _write_rows(tmp, rows))
    else:
        (Path(run) / "metrics.csv").unlink(missing_ok=True)


def _write_rows(path: Path, rows: list[dict[str, str]]) -> None:
    with open(path, "w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
