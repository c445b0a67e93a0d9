"""The `grm` command: mounts every area's commands (the only module here that imports areas)."""

from __future__ import annotations

import typer

import annotate.cli
import eval.cli
import pipeline.cli
import train.cli
from grm import __version__

app = typer.Typer(
    name="grm",
    help="Turn robot manipulation episodes into General Reward Model training data, train and evaluate the model.",
    no_args_is_help=True,
    pretty_exceptions_show_locals=False,
)
pipeline.cli.register(app)
annotate.cli.register(app)
train.cli.register(app)
eval.cli.register(app)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"grm {__version__}")
        raise typer.Exit()


@app.callback()
def main_options(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version."),
) -> None:
    """grm: Robo-Dopamine General Reward Model toolkit."""


def main() -> None:
    app()
