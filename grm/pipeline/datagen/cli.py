"""`grm datagen`: generate episodes with known outcomes and sub-task keyframes."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer
from rich.table import Table

from grm.console import console, exit_on
from grm.executor import default_workers
from grm.pipeline.datagen.metaworld.config import CAMERA_VIEWS, MODES, MetaworldConfig
from grm.pipeline.datagen.metaworld.tasks import TASKS

datagen_app = typer.Typer(help="Generate episodes with known outcomes and ground-truth sub-task keyframes.")


def _csv(value: str) -> tuple[str, ...]:
    return tuple(v.strip() for v in value.split(",") if v.strip())


@datagen_app.command("metaworld")
def metaworld(
    out: Annotated[Path, typer.Option(help="Folder of the LeRobot v3.0 dataset to write (must not exist yet).")],
    tasks: Annotated[str, typer.Option(help=f"Comma-separated Metaworld tasks ({', '.join(TASKS)}).")],
    episodes_per_task: Annotated[int, typer.Option(min=1, help="Episodes per task, cycling through --modes.")] = 6,
    cameras: Annotated[
        str, typer.Option(help=f"Comma-separated cameras ({', '.join(CAMERA_VIEWS)}), stored as canonical views.")
    ] = "corner,topview,gripperPOV",
    size: Annotated[int, typer.Option(help="Image side in pixels (square, even).")] = 96,
    seed: Annotated[int, typer.Option(help="Same seed, same episodes: layouts and mode choices derive from it.")] = 0,
    modes: Annotated[
        str, typer.Option(help="expert (until success), partial (stopped or dropped), failure (frozen, wrong target).")
    ] = ",".join(MODES),
    workers: Annotated[int, typer.Option(min=0, help="Rendering processes; 0 = one per CPU core.")] = 0,
) -> None:
    """Render Metaworld scripted-expert, partial and failed rollouts into a LeRobot v3.0 dataset.

    Outcomes come from the simulator (success flag and ground-truth progress), keyframes from the sub-task
    phases of each task; both are stored in meta/grm_episodes.parquet, which `grm ingest lerobot` reads.
    """
    from grm.pipeline.datagen.metaworld.generate import DatagenError, generate, summarize_generated

    with exit_on(ValueError, DatagenError):
        config = MetaworldConfig(
            tasks=_csv(tasks), episodes_per_task=episodes_per_task, cameras=_csv(cameras), size=size, seed=seed,
            modes=_csv(modes),
        )  # fmt: skip
        report = generate(config, out, workers or default_workers())
    table = Table("task", "episodes", "frames", "success", "partial", "failure", title=f"{report.out} ({report.state})")
    for row in summarize_generated(report.out).iter_rows(named=True):
        table.add_row(*(str(row[k]) for k in ("generator_task", "episodes", "frames", "success", "partial", "failure")))
    console.print(table)
    for key, error in report.crashed.items():
        console.print(f"[red]skipped {key}[/]: the simulator failed ({error})")
    console.print(f"ingest it with: grm ingest lerobot {report.out} --corpus CORPUS --domain sim --embodiment sawyer")
