"""`grm ingest`: read LeRobot datasets, raw per-camera videos or a catalog of sources into a corpus."""

from __future__ import annotations

import re
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from grm.console import console, exit_on
from grm.contracts import EPISODES, ContractError
from grm.corpus import Corpus
from grm.executor import ExecutorError, default_workers
from grm.pipeline.executor_options import CpusPerTaskOpt, ExecutorOpt, RayAddressOpt, stage_executor
from grm.pipeline.ingest.catalog import CatalogError, load_catalog
from grm.pipeline.ingest.run import IngestOptions, SourceResult, ingest
from grm.pipeline.ingest.source import SourceSpec
from grm.pipeline.summary import print_summary, summarize
from grm.splits import SplitFractions

ingest_app = typer.Typer(
    help="Read episode sources into a corpus (writes CORPUS/episodes.parquet and CORPUS/manifest.json).\n\n"
    "Use a subcommand for one source, or --catalog for every source of a catalog file. "
    "Re-running is idempotent: unchanged sources are not read again.",
    invoke_without_command=True,
    no_args_is_help=False,
)

CorpusOpt = Annotated[Path, typer.Option("--corpus", "-c", help="Corpus directory (created if missing).")]
WorkersOpt = Annotated[
    int, typer.Option(min=0, help="Processes (or local Ray CPUs) checking videos in parallel; 0 = one per CPU core.")
]
VerifyOpt = Annotated[
    str,
    typer.Option(
        help="'full' decodes every frame (finds corrupt and short videos); "
        "'header' trusts container headers and metadata (fast, for huge sources you trust)."
    ),
]
ValFracOpt = Annotated[float | None, typer.Option(help="Share of episodes in the val split [default: 0.05].")]
TestFracOpt = Annotated[float | None, typer.Option(help="Share of episodes in the test split [default: 0.05].")]
StrictOpt = Annotated[bool, typer.Option(help="Exit non-zero if any episode is quarantined or any source fails.")]
NameOpt = Annotated[
    str | None, typer.Option(help="Source name, the prefix of every episode id [default: the folder name].")
]
ViewOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--view",
        help="CAMERA=VIEW: map a source camera onto a canonical view (repeatable). Only mapped cameras are read; "
        "without any, cameras whose names already are views (e.g. observation.images.front) are used.",
    ),
]
DomainOpt = Annotated[str, typer.Option(help="real | sim | human.")]
EmbodimentOpt = Annotated[str, typer.Option(help="Robot or hand the episodes show, e.g. franka-panda.")]
WeightOpt = Annotated[float, typer.Option(help="Mix weight of this source when pairs are drawn.")]
TaskOpt = Annotated[str | None, typer.Option(help="Task text for every episode, replacing the dataset's.")]
OutcomeOpt = Annotated[
    str, typer.Option(help="Outcome of episodes the dataset gives no success flag for (e.g. success for demos).")
]


def _pairs(values: list[str] | None, what: str) -> dict[str, str]:
    out = {}
    for value in values or []:
        key, sep, target = value.partition("=")
        if not sep or not key or not target:
            raise typer.BadParameter(f"{what} must look like KEY=VALUE, got {value!r}")
        out[key] = target
    return out


def _source_name(path: Path, name: str | None) -> str:
    return name or re.sub(r"[^a-z0-9_.-]+", "-", path.resolve().name.lower()).strip("-.") or "source"


def _options(verify: str, val_frac: float | None, test_frac: float | None, default: SplitFractions | None):
    base = default or SplitFractions()
    splits = SplitFractions(
        val=base.val if val_frac is None else val_frac, test=base.test if test_frac is None else test_frac
    )
    return IngestOptions(verify=verify, splits=splits)


def _report(corpus: Corpus, results: list[SourceResult], strict: bool) -> None:
    run = Table("source", "result", "usable", "quarantined", "note", title="This run")
    for r in results:
        style = {"failed": "red", "up to date": "dim"}.get(r.state, "green")
        run.add_row(r.name, f"[{style}]{r.state}[/]", str(r.ok), str(r.quarantined), escape(r.error or ""))
    console.print(run)
    if corpus.has(EPISODES):
        print_summary(summarize(corpus.read(EPISODES)), console, f"Corpus {corpus.root}")
    if not any(r.ok for r in results):
        console.print("[bold red]nothing usable was ingested[/]")
        raise typer.Exit(1)
    if strict and any(r.state == "failed" or r.quarantined for r in results):
        console.print("[bold red]--strict: some episodes were quarantined or sources failed[/]")
        raise typer.Exit(1)


def _run(corpus: Path, specs: list[SourceSpec], options: IngestOptions, strict: bool, where: tuple) -> None:
    """`where`: (executor, workers, ray address, cpus per task) as given on the command line."""
    target = Corpus(corpus)
    with exit_on(ContractError, ExecutorError, ValueError), stage_executor(*where) as executor:
        results = ingest(target, specs, options, executor)
    _report(target, results, strict)


def _spec(**kwargs) -> SourceSpec:
    try:
        return SourceSpec(**kwargs)
    except ValueError as exc:
        raise typer.BadParameter(str(exc)) from exc


def _load_catalogs(paths: list[Path], roots: dict[str, Path]) -> tuple[list[SourceSpec], dict, SplitFractions | None]:
    """Sources of every catalog (names unique across them), their generators and the agreed splits."""
    specs: list[SourceSpec] = []
    generators: dict = {}
    splits: dict[str, SplitFractions] = {}
    for path in paths:
        catalog = load_catalog(path, roots)
        clash = {s.name for s in specs} & {s.name for s in catalog.sources}
        if clash:
            raise CatalogError(f"{path}: source name(s) {sorted(clash)} already defined by another catalog")
        specs += catalog.sources
        generators |= catalog.generators
        if catalog.splits:
            splits[str(path)] = catalog.splits
    unknown = sorted(set(roots) - {s.name for s in specs})
    if unknown:
        raise CatalogError(f"--root given for source(s) {unknown} that no catalog defines")
    if len(set(splits.values())) > 1:
        raise CatalogError(f"the catalogs set different splits: {splits}")
    return specs, generators, next(iter(splits.values()), None)


def _generate_missing(specs: list[SourceSpec], generators: dict, workers: int) -> None:
    if not generators:
        return
    try:
        from grm.pipeline.datagen.metaworld.generate import DatagenError, generate
    except ImportError as exc:
        raise CatalogError(
            f"generated sources {sorted(generators)} need the sim extra: pip install 'grm[sim]' ({exc})"
        ) from exc
    for spec in specs:
        if spec.name in generators:
            try:
                report = generate(generators[spec.name], spec.root, workers)
            except DatagenError as exc:
                raise CatalogError(f"source {spec.name!r}: {exc}") from exc
            console.print(f"source {spec.name}: dataset {report.state} at {report.out}")


@ingest_app.callback()
def ingest_catalog(
    ctx: typer.Context,
    catalog: Annotated[
        list[Path] | None, typer.Option(help="Catalog YAML listing the sources (see catalogs/); repeatable.")
    ] = None,
    corpus: Annotated[Path | None, typer.Option("--corpus", "-c", help="Corpus directory (with --catalog).")] = None,
    root: Annotated[
        list[str] | None, typer.Option(help="NAME=PATH: read catalog source NAME from PATH instead (repeatable).")
    ] = None,
    workers: WorkersOpt = 0,
    executor: ExecutorOpt = "local",
    ray_address: RayAddressOpt = None,
    cpus_per_task: CpusPerTaskOpt = 1.0,
    verify: VerifyOpt = "full",
    val_frac: ValFracOpt = None,
    test_frac: TestFracOpt = None,
    strict: StrictOpt = False,
) -> None:
    """Sources a catalog marks as generated (e.g. Metaworld) are generated first when missing."""
    if ctx.invoked_subcommand is not None:
        if catalog or corpus or root:
            raise typer.BadParameter(f"put options after `{ctx.invoked_subcommand}`; --catalog takes no subcommand")
        return
    if not catalog or corpus is None:
        console.print(ctx.get_help())
        raise typer.Exit(2)
    roots = {k: Path(v) for k, v in _pairs(root, "--root").items()}
    with exit_on(CatalogError, ValueError):
        specs, generators, splits = _load_catalogs(catalog, roots)
        options = _options(verify, val_frac, test_frac, splits)
        _generate_missing(specs, generators, workers or default_workers())
    _run(corpus, specs, options, strict, (executor, workers, ray_address, cpus_per_task))


@ingest_app.command("lerobot")
def ingest_lerobot(
    path: Annotated[Path, typer.Argument(help="Root of a local LeRobot v3.0 dataset (holds meta/info.json).")],
    corpus: CorpusOpt,
    name: NameOpt = None,
    view: ViewOpt = None,
    domain: DomainOpt = "real",
    embodiment: EmbodimentOpt = "unknown",
    weight: WeightOpt = 1.0,
    task: TaskOpt = None,
    task_key: Annotated[
        list[str] | None,
        typer.Option(help="Per-frame language column to take the task from (repeatable; later ones = paraphrases)."),
    ] = None,
    success_key: Annotated[
        str | None, typer.Option(help="Episode or frame column holding success [default: next.success, ...].")
    ] = None,
    outcome: OutcomeOpt = "unknown",
    gripper_key: Annotated[
        str | None, typer.Option(help="Column (or COLUMN[i]) telling how open the gripper is, for keyframe proposals.")
    ] = None,
    ee_position_key: Annotated[
        str | None, typer.Option(help="Column slice with the end-effector position, e.g. observation.state[0:3].")
    ] = None,
    workers: WorkersOpt = 0,
    executor: ExecutorOpt = "local",
    ray_address: RayAddressOpt = None,
    cpus_per_task: CpusPerTaskOpt = 1.0,
    verify: VerifyOpt = "full",
    val_frac: ValFracOpt = None,
    test_frac: TestFracOpt = None,
    strict: StrictOpt = False,
) -> None:
    """Ingest a LeRobot v3.0 dataset from a local root (no Hub access)."""
    spec = _spec(
        name=_source_name(path, name), format="lerobot", root=path.resolve(), views=_pairs(view, "--view"),
        domain=domain, embodiment=embodiment, weight=weight, task=task, task_keys=tuple(task_key or ()),
        success_key=success_key, outcome=outcome, gripper_key=gripper_key, ee_position_key=ee_position_key,
    )  # fmt: skip
    where = (executor, workers, ray_address, cpus_per_task)
    _run(corpus, [spec], _options(verify, val_frac, test_frac, None), strict, where)


@ingest_app.command("raw")
def ingest_raw(
    path: Annotated[Path, typer.Argument(help="Folder of episode_*/<camera>.mp4 directories (the authors' layout).")],
    corpus: CorpusOpt,
    name: NameOpt = None,
    view: ViewOpt = None,
    domain: DomainOpt = "real",
    embodiment: EmbodimentOpt = "unknown",
    weight: WeightOpt = 1.0,
    task: TaskOpt = None,
    outcome: OutcomeOpt = "unknown",
    episode_glob: Annotated[str, typer.Option(help="Pattern of episode directories under PATH.")] = "episode_*",
    workers: WorkersOpt = 0,
    executor: ExecutorOpt = "local",
    ray_address: RayAddressOpt = None,
    cpus_per_task: CpusPerTaskOpt = 1.0,
    verify: VerifyOpt = "full",
    val_frac: ValFracOpt = None,
    test_frac: TestFracOpt = None,
    strict: StrictOpt = False,
) -> None:
    """Ingest raw per-camera video episodes with annotated_keyframes.json and task_instruction.json."""
    spec = _spec(
        name=_source_name(path, name), format="raw_video", root=path.resolve(), views=_pairs(view, "--view"),
        domain=domain, embodiment=embodiment, weight=weight, task=task, outcome=outcome, episode_glob=episode_glob,
    )  # fmt: skip
    where = (executor, workers, ray_address, cpus_per_task)
    _run(corpus, [spec], _options(verify, val_frac, test_frac, None), strict, where)
