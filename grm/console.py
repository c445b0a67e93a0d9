"""One look for long-running work: rich progress bars on stderr."""

from __future__ import annotations

import sys

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

# Logs (make, CI) are not terminals; rich would squeeze every table into 80 columns there.
console = Console(stderr=True, width=None if sys.stderr.isatty() else 120)


def progress_bar() -> Progress:
    """A progress display for counted work (episodes, pairs, frames); use as a context manager."""
    return Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TimeElapsedColumn(),
        TextColumn("eta"),
        TimeRemainingColumn(),
        console=console,
        transient=False,
    )


def print_error(message: object) -> None:
    """An error line, never wrapped: paths and commands in it stay copy-pasteable."""
    console.print(f"[bold red]error:[/] {message}", soft_wrap=True, highlight=False)
