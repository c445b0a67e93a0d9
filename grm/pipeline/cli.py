"""The pipeline's commands, mounted on the root `grm` app."""

from __future__ import annotations

import json
from typing import Annotated

import typer
from rich.markup import escape

from grm.cli_options import CorpusOpt
from grm.console import console, exit_on
from grm.contracts import EPISODES, ContractError
from grm.corpus import Corpus
from grm.pipeline import reports_cli, stages_cli
from grm.pipeline.datagen.cli import datagen_app
from grm.pipeline.ingest.cli import ingest_app
from grm.pipeline.summary import print_stages, print_summary, stage_summary, summarize


def summary(
    corpus: CorpusOpt,
    as_json: Annotated[bool, typer.Option("--json", help="Print the summary as JSON instead of tables.")] = False,
) -> None:
    """Show what a corpus holds: episodes, frames and hours per source, splits, outcomes, tasks, quarantine."""
    with exit_on(FileNotFoundError, ContractError):
        table = Corpus(corpus).read(EPISODES)
        stages = stage_summary(Corpus(corpus))
    result = summarize(table)
    if as_json:
        typer.echo(json.dumps(result | {"stages": stages}, indent=2))
    else:
        print_summary(result, console, f"Corpus {corpus}")
        print_stages(stages, console)


def verify(corpus: CorpusOpt) -> None:
    """Check every output the manifest records (exists, size, sha256); exit 1 naming the stages to re-run."""
    from grm.stages import verify_outputs

    with exit_on(FileNotFoundError, ValueError):
        target = Corpus(corpus)
        if not (target.root / "manifest.json").is_file():
            raise FileNotFoundError(f"{target.root} is not a corpus (no manifest.json)")
        report = verify_outputs(target)
    for stage, problems in report.items():
        state = "[green]ok[/]" if not problems else f"[red]damaged: re-run `grm {stage}`[/]"
        console.print(f"{stage}: {state}")
        for problem in problems:
            console.print(f"  {escape(problem)}")
    if any(report.values()):
        raise typer.Exit(1)


def register(app: typer.Typer) -> None:
    app.add_typer(datagen_app, name="datagen")
    app.add_typer(ingest_app, name="ingest")
    stages_cli.register(app)
    reports_cli.register(app)
    app.command("summary")(summary)
    app.command("verify")(verify)
