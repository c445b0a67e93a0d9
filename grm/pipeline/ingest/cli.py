"""`grm ingest`: read LeRobot datasets, raw per-camera videos or a catalog of sources into a corpus."""

from __future__ import annotations

import re
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Annotated

import typer
from rich.markup import escape
from rich.table import Table

from grm.cli_options import option, options
from grm.console import console, exit_on
from grm.contracts import EPISODES, ContractError
from grm.corpus import Corpus
from grm.corpus_lock import CorpusLockedError
from grm.executor import ExecutorError, ExecutorSpec, default_workers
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

SPEC_DEFAULTS = {f.name: f.default for f in fields(SourceSpec)}


@dataclass(frozen=True)
class IngestRunOptions:
    """How every ingest command reads and checks its sources."""

    verify: str = option(
        IngestOptions.verify,
        help="'packets' reads every packet without decoding (finds truncated and short videos; `grm frames` "
        "quarantines an episode whose video then fails to decode); 'full' decodes every frame here as well; "
        "'header' trusts container headers and metadata (fastest, for huge sources you trust).",
    )
    val_frac: float | None = option(
        None, show=f"{SplitFractions.val}, or the catalog's", help="Share of episodes in the val split."
    )
    test_frac: float | None = option(
        None, show=f"{SplitFractions.test}, or the catalog's", help="Share of episodes in the test split."
    )
    strict: bool = option(False, help="Exit non-zero if any episode is quarantined or any source fails.")

    def ingest_options(self, catalog_splits: SplitFractions | None = None) -> IngestOptions:
        base = catalog_splits or SplitFractions()
        val = base.val if self.val_frac is None else self.val_frac
        test = base.test if self.test_frac is None else self.test_frac
        return IngestOptions(verify=self.verify, splits=SplitFractions(val=val, test=test))


@dataclass(frozen=True)
class SourceOptions:
    """What one source on the command line is (a catalog says the same per source)."""

    name: str | None = option(None, show="the folder name", help="Source name, the prefix of every episode id.")
    view: dict[str, str] | None = option(
        None,
        flag="--view",
        cli_type=list[str] | None,
        parse=lambda values: _pairs(values, "--view"),
        show=False,
        help="CAMERA=VIEW: map a source camera onto a canonical view (repeatable). Only mapped cameras are read; "
        "without any, cameras whose names already are views (e.g. observation.images.front) are used.",
    )
    domain: str = option(SPEC_DEFAULTS["domain"], help="real | sim | human.")
    embodiment: str = option(SPEC_DEFAULTS["embodiment"], help="Robot or hand the episodes show, e.g. franka-panda.")
    weight: float = option(SPEC_DEFAULTS["weight"], help="Mix weight of this source when pairs are drawn.")
    task: str | None = option(None, help="Task text for every episode, replacing the dataset's.")
    outcome: str = option(
        SPEC_DEFAULTS["outcome"],
        help="Outcome of episodes the dataset gives no success flag for (e.g. success for demos).",
    )

    def spec(self, path: Path, format: str, **more) -> SourceSpec:
        try:
            return SourceSpec(
                name=_source_name(path, self.name), format=format, root=path.resolve(), views=self.view or {},
                domain=self.domain, embodiment=self.embodiment, weight=self.weight, task=self.task,
                outcome=self.outcome, **more,
            )  # fmt: skip
        except ValueError as exc:
            raise typer.BadParameter(str(exc)) from exc


@dataclass(frozen=True)
class LerobotOptions:
    """Columns of a LeRobot dataset that say the task, the outcome and where the gripper is."""

    task_key: tuple[str, ...] = option(
        (),
        cli_type=list[str] | None,
        parse=tuple,
        show=False,
        help="Per-frame language column to take the task from (repeatable; later ones = paraphrases).",
    )
    success_key: str | None = option(None, show="next.success, ...", help="Episode or frame column holding success.")
    gripper_key: str | None = option(
        None, help="Column (or COLUMN[i]) telling how open the gripper is, for keyframe proposals."
    )
    ee_position_key: str | None = option(
        None, help="Column slice with the end-effector position, e.g. observation.state[0:3]."
    )


CorpusCreatedOpt = Annotated[Path, typer.Option("--corpus", "-c", help="Corpus directory (created if missing).")]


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


def _run(corpus: Path, specs: list[SourceSpec], options: IngestOptions, strict: bool, executor: ExecutorSpec) -> None:
    target = Corpus(corpus)
    with exit_on(ContractError, CorpusLockedError, ExecutorError, ValueError), executor.open() as runner:
        results = ingest(target, specs, options, runner)
    _report(target, results, strict)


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
@options(run=IngestRunOptions, executor=ExecutorSpec)
def ingest_catalog(
    ctx: typer.Context,
    run: IngestRunOptions,
    executor: ExecutorSpec,
    catalog: Annotated[
        list[Path] | None, typer.Option(help="Catalog YAML listing the sources (see catalogs/); repeatable.")
    ] = None,
    corpus: Annotated[Path | None, typer.Option("--corpus", "-c", help="Corpus directory (with --catalog).")] = None,
    root: Annotated[
        list[str] | None, typer.Option(help="NAME=PATH: read catalog source NAME from PATH instead (repeatable).")
    ] = None,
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
        options_ = run.ingest_options(splits)
        _generate_missing(specs, generators, executor.workers or default_workers())
    _run(corpus, specs, options_, run.strict, executor)


@ingest_app.command("lerobot")
@options(source=SourceOptions, columns=LerobotOptions, run=IngestRunOptions, executor=ExecutorSpec)
def ingest_lerobot(
    path: Annotated[Path, typer.Argument(help="Root of a local LeRobot v3.0 dataset (holds meta/info.json).")],
    corpus: CorpusCreatedOpt,
    source: SourceOptions,
    columns: LerobotOptions,
    run: IngestRunOptions,
    executor: ExecutorSpec,
) -> None:
    """Ingest a LeRobot v3.0 dataset from a local root (no Hub access)."""
    spec = source.spec(path, "lerobot", task_keys=columns.task_key, success_key=columns.success_key,
                       gripper_key=columns.gripper_key, ee_position_key=columns.ee_position_key)  # fmt: skip
    _run(corpus, [spec], run.ingest_options(), run.strict, executor)


@ingest_app.command("raw")
@options(source=SourceOptions, run=IngestRunOptions, executor=ExecutorSpec)
def ingest_raw(
    path: Annotated[Path, typer.Argument(help="Folder of episode_*/<camera>.mp4 directories (the authors' layout).")],
    corpus: CorpusCreatedOpt,
    source: SourceOptions,
    run: IngestRunOptions,
    executor: ExecutorSpec,
    episode_glob: Annotated[str, typer.Option(help="Pattern of episode directories under PATH.")] = SPEC_DEFAULTS[
        "episode_glob"
    ],
) -> None:
    """Ingest raw per-camera video episodes with annotated_keyframes.json and task_instruction.json."""
    spec = source.spec(path, "raw_video", episode_glob=episode_glob)
    _run(corpus, [spec], run.ingest_options(), run.strict, executor)
