"""The `grm` command: mounts every area's commands (the only module here that imports areas)."""

from __future__ import annotations

import typer

import grm.annotate.cli
import grm.eval.cli
import grm.pipeline.cli
import grm.serve.cli
import grm.train.cli
from grm import __version__

app = typer.Typer(
    name="grm",
    help="Turn robot manipulation episodes into General Reward Model training data, train and evaluate the model.",
    no_args_is_help=True,
    pretty_exceptions_show_locals=False,
)
grm.pipeline.cli.register(app)
grm.annotate.cli.register(app)
grm.train.cli.register(app)
grm.eval.cli.register(app)
grm.serve.cli.register(app)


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
