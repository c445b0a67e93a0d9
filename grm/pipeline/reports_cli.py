"""`grm stats` and `grm export`: looking at the pairs, and handing them to other trainers."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from grm.cli_options import CorpusOpt
from grm.console import console, exit_on
from grm.corpus import Corpus
from grm.pipeline.stages_cli import STAGE_ERRORS

export_app = typer.Typer(help="Export pairs with their images for other trainers.")
OutOpt = Annotated[Path, typer.Option(help="Folder to write (empty, or an earlier export of the same kind).")]


def stats(
    corpus: CorpusOpt,
    out: Annotated[Path | None, typer.Option(help="Report folder [default: CORPUS/reports/stats].")] = None,
) -> None:
    """Report on the pairs: hop and gap histograms, hop x gap map, shortfalls, counts, episodes left out."""
    from grm.pipeline.stats.report import write_stats

    with exit_on(*STAGE_ERRORS):
        folder = write_stats(Corpus(corpus), out)
    console.print(f"stats: {folder / 'stats.md'} (+ stats.json and PNG plots)")


@export_app.command("hf")
def export_hf(corpus: CorpusOpt, out: OutOpt) -> None:
    """Rows with embedded images (datasets Image features): datasets.load_dataset("parquet", data_files=...)."""
    from grm.pipeline.export.hf import export_hf as run

    with exit_on(*STAGE_ERRORS):
        counts = run(Corpus(corpus), out)
    console.print(f"export hf: {out} {counts}")


@export_app.command("authors")
def export_authors(
    corpus: CorpusOpt, out: OutOpt,
    format: Annotated[str, typer.Option(help="authors: their exact prompt, 8 images, one-decimal answers; "
                                             "grm: grm's wording and integer answers.")] = "authors",
    camera_slots: Annotated[str, typer.Option(help="auto, or SLOT=VIEW,... (front, left_wrist, right_wrist): "
                                                   "which view fills each of their camera slots.")] = "auto",
) -> None:  # fmt: skip
    """The Robo-Dopamine authors' format: images/ + <split>.json with image paths, question and <score> answer."""
    from grm.pipeline.export.authors import export_authors as run

    with exit_on(*STAGE_ERRORS, ValueError):
        counts = run(Corpus(corpus), out, format, camera_slots)
    console.print(f"export authors: {out} {counts}")


def register(app: typer.Typer) -> None:
    app.command("stats")(stats)
    app.add_typer(export_app, name="export")
