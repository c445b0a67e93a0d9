"""One writer per corpus at a time: an exclusive flock on CORPUS/.lock, the holder's pid and command written inside.

The kernel drops a flock when its process dies, however it dies, so the lock
of a killed writer is never stale: the next writer takes it at once. A second
writer waits (saying for whom) up to `GRM_LOCK_TIMEOUT` seconds (default 600),
then fails naming the holder. The lock is re-entrant within a process, so a
command that runs several stages holds it once.
"""

from __future__ import annotations

import fcntl
import json
import os
import socket
import sys
import time
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

LOCK_FILE = ".lock"
DEFAULT_TIMEOUT = 600.0
_held: dict[str, int] = {}  # lock file -> how many nested holders in this process


class CorpusLockedError(RuntimeError):
    """Another process kept writing the corpus for longer than we were willing to wait."""


def lock_timeout() -> float:
    value = os.environ.get("GRM_LOCK_TIMEOUT")
    try:
        return DEFAULT_TIMEOUT if value is None else float(value)
    except ValueError as exc:
        raise CorpusLockedError(f"GRM_LOCK_TIMEOUT must be a number of seconds, got {value!r}") from exc


def _holder(path: Path) -> str:
    try:
        info = json.loads(path.read_text() or "{}")
    except (OSError, ValueError):
        info = {}
    if not info:
        return "another process"
    return f"pid {info.get('pid')} on {info.get('host')} ({info.get('command')!r}, since {info.get('since')})"


@contextmanager
def corpus_lock(root: Path, command: str | None = None, timeout: float | None = None) -> Iterator[None]:
    """Hold the corpus's write lock for the block."""
    root.mkdir(parents=True, exist_ok=True)
    path = root / LOCK_FILE
    key = str(path.resolve())
    if _held.get(key):
        _held[key] += 1
        try:
            yield
        finally:
            _held[key] -= 1
        return
    timeout = lock_timeout() if timeout is None else timeout
    fd = os.open(path, os.O_RDWR | os.O_CREAT, 0o666)
    try:
        _acquire(fd, path, root, timeout)
        info = {"pid": os.getpid(), "host": socket.gethostname(), "command": command or " ".join(sys.argv),
                "since": time.strftime("%Y-%m-%dT%H:%M:%S%z")}  # fmt: skip
        os.ftruncate(fd, 0)
        os.pwrite(fd, json.dumps(info).encode(), 0)
        _held[key] = 1
        try:
            yield
        finally:
            del _held[key]
            os.ftruncate(fd, 0)
            fcntl.flock(fd, fcntl.LOCK_UN)
    finally:
        os.close(fd)


def _acquire(fd: int, path: Path, root: Path, timeout: float) -> None:
    from grm.console import console

    deadline, told = time.monotonic() + timeout, False
    while True:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            return
        except BlockingIOError:
            holder = _holder(path)
            if time.monotonic() >= deadline:
                raise CorpusLockedError(
                    f"{root} is being written by {holder}; waited {timeout:g} s: let it finish, or stop it "
                    "(GRM_LOCK_TIMEOUT sets how long to wait)"
                ) from None
            if not told:
                console.print(f"waiting for {holder} to finish writing {root} ...")
                told = True
            time.sleep(0.2)
