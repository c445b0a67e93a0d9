"""Folders a command writes as a whole (exports, reports): built beside, moved in, replacing only its own files.

    OUT/grm_output.json   {"kind", "grm", "files": [every file the output wrote], "complete", "result", "inputs"}

A command may write into a missing or empty folder, or over an earlier output of
the same kind; it replaces and deletes only the files that output's marker
lists, so anything else put into OUT stays, and a folder holding files with no
marker, or another kind's output, is refused. The new files are written into
`.OUT.grm-build` beside OUT first: a command killed while building leaves OUT
as it was (and the next run removes the build folder it recognises by its
marker); killed while moving files in, OUT's marker lists old and new files, so
the next run replaces them all. An output made from the same `inputs` (say, the
fingerprints of the tables it reads) whose files are all there is up to date.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable
from pathlib import Path
from typing import Any

from grm import __version__
from grm.atomic import write_json_atomic
from grm.console import console

MARKER = "grm_output.json"


class OutputDirError(ValueError):
    """The output folder holds something the command must not replace; the message says what to do."""


def _read_marker(folder: Path) -> dict[str, Any] | None:
    path = folder / MARKER
    if not path.is_file():
        return None
    try:
        marker = json.loads(path.read_text())
        if isinstance(marker["kind"], str) and all(isinstance(f, str) for f in marker["files"]):
            return marker
    except (ValueError, KeyError, TypeError):
        pass
    raise OutputDirError(f"{path} is not a readable grm output marker: move the folder away or pick another --out")


def earlier_files(out: Path, kind: str) -> set[str]:
    """The files an earlier `kind` output in `out` wrote (none when `out` is missing or empty); else refuses."""
    if not out.exists():
        return set()
    if not out.is_dir():
        raise OutputDirError(f"{out} is a file, not a folder: pick another --out")
    marker = _read_marker(out)
    if marker is None:
        if any(out.iterdir()):
            raise OutputDirError(
                f"{out} is not empty and holds no grm output ({MARKER}); grm replaces only its own output: "
                "empty it or pick another --out"
            )
        return set()
    if marker["kind"] != kind:
        raise OutputDirError(f"{out} holds a grm {marker['kind']}, not a {kind}: pick another --out")
    return set(marker["files"])


def _files(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*") if p.is_file() and p.name != MARKER)


def _write_marker(
    folder: Path, kind: str, files: set[str], complete: bool, result: Any = None, inputs: Any = None
) -> None:
    marker = {"kind": kind, "grm": __version__, "files": sorted(files), "complete": complete, "result": result,
              "inputs": inputs}  # fmt: skip
    write_json_atomic(marker, folder / MARKER)


def up_to_date(out: Path, kind: str, inputs: Any) -> dict[str, Any] | None:
    """The marker of an earlier complete `kind` output in `out` made from `inputs` (said on the console), or None."""
    out = Path(out)
    earlier = earlier_files(out, kind)
    marker = _read_marker(out) if earlier else None
    if not marker or not marker.get("complete") or marker.get("inputs") != inputs:
        return None
    if not all((out / name).is_file() for name in earlier):
        return None
    console.print(f"{kind}: {out} is up to date")
    return marker


def _fresh_build_dir(out: Path, kind: str) -> Path:
    build = out.parent / f".{out.name}.grm-build"
    if build.exists():
        if _read_marker(build) is None:
            raise OutputDirError(f"{build} is in the way and was not written by grm: move it away")
        shutil.rmtree(build)  # a build grm was killed in
    build.mkdir(parents=True)
    _write_marker(build, kind, set(), complete=False)
    return build


def _remove(out: Path, name: str) -> None:
    """Delete one file of an earlier output, and the folders it leaves empty (up to `out`)."""
    path = out / name
    path.unlink(missing_ok=True)
    for parent in path.parents:
        if parent == out or not parent.is_dir() or any(parent.iterdir()):
            break
        parent.rmdir()


def _move_in(build: Path, out: Path, kind: str, earlier: set[str], result: Any, inputs: Any) -> None:
    new = _files(build)
    clash = next((f for f in new if f not in earlier and os.path.lexists(out / f)), None)
    if clash is not None:
        raise OutputDirError(f"{out / clash} was not written by grm {kind}: move it away or pick another --out")
    out.mkdir(parents=True, exist_ok=True)
    _write_marker(out, kind, earlier | set(new), complete=False)  # killed from here on: the next run replaces both
    for name in new:
        (out / name).parent.mkdir(parents=True, exist_ok=True)
        os.replace(build / name, out / name)
    for name in sorted(earlier - set(new)):
        _remove(out, name)
    _write_marker(out, kind, set(new), complete=True, result=result, inputs=inputs)


def replace_output(out: Path, kind: str, write: Callable[[Path], Any], inputs: Any = None) -> Any:
    """Call `write(folder)` on a fresh folder beside `out`, then move its files into `out` over an earlier
    `kind` output (refusing anything else); returns what `write` returned, which the marker keeps with `inputs`."""
    out = Path(out)
    earlier = earlier_files(out, kind)
    build = _fresh_build_dir(out, kind)
    try:
        result = write(build)
        _move_in(build, out, kind, earlier, result, inputs)
    finally:
        shutil.rmtree(build, ignore_errors=True)
    return result
