"""`grm keyframes | sample | pairs | frames`: the labelling stages over a corpus."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import pyarrow.compute as pc
import typer

from grm.console import console, exit_on, print_warning
from grm.contracts import FRAME_INDEX, PAIR_EPISODES, ContractError
from grm.corpus import Corpus
from grm.executor import ExecutorError
from grm.pipeline.executor_options import CpusPerTaskOpt, ExecutorOpt, RayAddressOpt, stage_executor
from grm.stages import StaleInputError

CorpusOpt = Annotated[Path, typer.Option("--corpus", "-c", help="Corpus directory.")]
WorkersOpt = Annotated[int, typer.Option(min=0, help="Worker processes (or local Ray CPUs); 0 = one per CPU core.")]
STAGE_ERRORS = (StaleInputError, ContractError, ExecutorError, FileNotFoundError, ValueError)


def _status_line(stage: str, rebuilt: bool, table, what: str) -> None:
    ok = pc.sum(pc.equal(table.column("status"), "ok")).as_py() or 0
    state = "built" if rebuilt else "up to date"
    console.print(f"{stage}: {state}, {ok} episodes {what}, {len(table) - ok} skipped (see `grm stats`)")


def keyframes(corpus: CorpusOpt) -> None:
    """Sub-task boundaries per episode -> keyframes.parquet (dataset keyframes, else one flagged segment)."""
    from grm.pipeline.keyframes import build_keyframes

    with exit_on(*STAGE_ERRORS):
        table, rebuilt = build_keyframes(Corpus(corpus))
    _status_line("keyframes", rebuilt, table, "with keyframes")


def sample(
    corpus: CorpusOpt,
    chunk_size: Annotated[
        list[str] | None,
        typer.Option(
            help="C of eq. 1 (frames per sample point), or SOURCE=C for one source; repeatable [default: 20]."
        ),
    ] = None,
    rounding: Annotated[str, typer.Option(help="floor (the paper's eq. 1) or round (the authors' code).")] = "floor",
    workers: WorkersOpt = 0,
    executor: ExecutorOpt = "local",
    ray_address: RayAddressOpt = None,
    cpus_per_task: CpusPerTaskOpt = 1.0,
) -> None:
    """Adaptive sampling of states s_0..s_M per episode (eq. 1) -> states.parquet."""
    from grm.pipeline.sample import build_states, parse_chunk_sizes

    with exit_on(*STAGE_ERRORS):
        default, per_source = parse_chunk_sizes(chunk_size or [])
        with stage_executor(executor, workers, ray_address, cpus_per_task) as runner:
            table, rebuilt = build_states(Corpus(corpus), default, per_source, rounding, runner)
    _status_line("sample", rebuilt, table, "sampled")


def pairs(
    corpus: CorpusOpt,
    pairs_per_episode: Annotated[
        int, typer.Option(help="Pairs asked of an episode of weight 1, anchors included.")
    ] = 200,
    hop_bins: Annotated[int, typer.Option(help="Hop strata over [-1, 1] (N_hop).")] = 25,
    gap_bins: Annotated[int, typer.Option(help="Gap strata inside each hop stratum (N_gap).")] = 4,
    zero_frac: Annotated[float, typer.Option(help="Share of zero-hop anchors (alpha).")] = 0.05,
    zero_epsilon: Annotated[float, typer.Option(help="Largest progress change of an anchor.")] = 0.02,
    view_dropout: Annotated[float, typer.Option(help="Probability a pair hides some of its views (one stays).")] = 0.0,
    context_dropout: Annotated[float, typer.Option(help="Probability a pair hides its init or goal reference.")] = 0.0,
    view_permutations: Annotated[int, typer.Option(help="Rows per pair, each with another view order.")] = 1,
    replace_reference: Annotated[
        float, typer.Option(help="Authors' parity: probability init/goal come from another episode of the task.")
    ] = 0.0,
    max_pairs_per_task: Annotated[int | None, typer.Option(help="Cap on one task's pairs across sources.")] = None,
    outcomes: Annotated[
        str, typer.Option(help="Episode outcomes pairs are built from (Phi(s_M) = 1 means done), comma-separated.")
    ] = "success,unknown",
    seed: Annotated[int, typer.Option(help="Same corpus, parameters and seed: byte-identical shards.")] = 0,
    workers: WorkersOpt = 0,
    executor: ExecutorOpt = "local",
    ray_address: RayAddressOpt = None,
    cpus_per_task: CpusPerTaskOpt = 1.0,
) -> None:
    """Stratified hop/gap pairs with zero-hop anchors and recorded augmentations -> pairs/ shards."""
    from grm.pipeline.pairs.config import PairConfig
    from grm.pipeline.pairs.shortfall import shortfall_warning
    from grm.pipeline.pairs.stage import build_pairs

    with exit_on(*STAGE_ERRORS):
        config = PairConfig(
            pairs_per_episode=pairs_per_episode, hop_bins=hop_bins, gap_bins=gap_bins, zero_frac=zero_frac,
            zero_epsilon=zero_epsilon, view_dropout=view_dropout, context_dropout=context_dropout,
            view_permutations=view_permutations, replace_reference=replace_reference,
            max_pairs_per_task=max_pairs_per_task, outcomes=tuple(o.strip() for o in outcomes.split(",")), seed=seed,
        )  # fmt: skip
        target = Corpus(corpus)
        with stage_executor(executor, workers, ray_address, cpus_per_task) as runner:
            rebuilt = build_pairs(target, config, runner)
        table = target.read(PAIR_EPISODES)
    taken = pc.sum(table.column("hop_taken")).as_py() + pc.sum(table.column("zero_taken")).as_py()
    _status_line("pairs", rebuilt, table, f"paired ({taken:,} pairs before view permutations)")
    print_warning(shortfall_warning(table))


def frames(
    corpus: CorpusOpt,
    size: Annotated[str, typer.Option(help="N: longer side at most N px (aspect kept); or HxW exactly.")] = "256",
    quality: Annotated[int, typer.Option(help="JPEG quality, 1-100.")] = 90,
    workers: WorkersOpt = 0,
    executor: ExecutorOpt = "local",
    ray_address: RayAddressOpt = None,
    cpus_per_task: CpusPerTaskOpt = 1.0,
) -> None:
    """Decode every frame a pair references once, per view -> frames/ shards + frame_index.parquet."""
    from grm.pipeline.frames import build_frames

    with exit_on(*STAGE_ERRORS):
        target = Corpus(corpus)
        with stage_executor(executor, workers, ray_address, cpus_per_task) as runner:
            rebuilt = build_frames(target, size, quality, runner)
        table = target.read(FRAME_INDEX)
    stored = pc.sum(table.column("frames")).as_py() or 0
    _status_line("frames", rebuilt, table, f"stored ({stored:,} frames per view)")


def register(app: typer.Typer) -> None:
    for command in (keyframes, sample, pairs, frames):
        app.command(command.__name__)(command)
