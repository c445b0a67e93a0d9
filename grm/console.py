"""One look for the command line: rich progress bars and error lines on stderr, bad input exits with 2."""

from __future__ import annotations

import sys
from collections.abc import Iterator
from contextlib import contextmanager

import typer
from rich.console import Console
from rich.markup import escape
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

# Logs (make, CI) are not terminals; rich would squeeze every table into 80 columns there.
console = Console(stderr=True, width=None if sys.stderr.isatty() else 120)


def progress_bar(disable: bool = False) -> Progress:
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
        disable=disable,
    )


def print_error(message: object) -> None:
    """An error line, never wrapped: paths and commands in it stay copy-pasteable (and [brackets] stay text)."""
    console.print(f"[bold red]error:[/] {escape(str(message))}", soft_wrap=True, highlight=False)


@contextmanager
def exit_on(*errors: type[BaseException]) -> Iterator[None]:
    """In a command: any of `errors` becomes an error line and exit status 2 (the input was bad)."""
    try:
        yield
    except errors as exc:
        print_error(_own_message(exc))
        raise typer.Exit(2) from exc


def _own_message(exc: BaseException) -> str:
    """The error's message; a DataLoader worker's error arrives with the worker's traceback, ending with it."""
    message = str(exc)
    if "\nOriginal Traceback" not in message:
        return message
    last = message.rstrip().splitlines()[-1]
    for name in (f"{type(exc).__module__}.{type(exc).__qualname__}", type(exc).__qualname__):
        last = last.removeprefix(f"{name}: ")
    return last


def print_warning(message: str | None) -> None:
    """A warning line (nothing for None), never wrapped."""
    if message:
        console.print(f"[bold yellow]warning:[/] {message}", soft_wrap=True, highlight=False)
