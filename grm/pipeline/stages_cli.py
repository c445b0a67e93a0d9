"""`grm keyframes | sample | pairs | frames`: the labelling stages over a corpus."""

from __future__ import annotations

import pyarrow.compute as pc
import typer
from rich.markup import escape

from grm.cli_options import CorpusOpt, options
from grm.console import console, exit_on, print_warning
from grm.contracts import FRAME_INDEX, PAIR_EPISODES, ContractError
from grm.corpus import Corpus
from grm.corpus_lock import CorpusLockedError
from grm.executor import ExecutorError, ExecutorSpec
from grm.pipeline.frames import FramesConfig
from grm.pipeline.pairs.config import PairConfig
from grm.pipeline.sample import SampleConfig
from grm.stages import StaleInputError

SHOWN_SKIPS = 3
STAGE_ERRORS = (StaleInputError, ContractError, CorpusLockedError, ExecutorError, FileNotFoundError, ValueError)


def _status_line(stage: str, rebuilt: bool, table, what: str) -> None:
    """One line: built or up to date, how many episodes are usable, and why the first skipped ones are not."""
    skipped = table.filter(pc.not_equal(table.column("status"), "ok"))
    state = "built" if rebuilt else "up to date"
    console.print(f"{stage}: {state}, {len(table) - len(skipped)} episodes {what}, {len(skipped)} skipped")
    for row in skipped.select(["episode_id", "error"]).slice(0, SHOWN_SKIPS).to_pylist():
        console.print(f"  skipped {escape(row['episode_id'])}: {escape(str(row['error']))}")
    if len(skipped) > SHOWN_SKIPS:
        console.print(f"  ... and {len(skipped) - SHOWN_SKIPS} more (the error column of the stage's table)")


def keyframes(corpus: CorpusOpt) -> None:
    """Sub-task boundaries per episode -> keyframes.parquet (dataset keyframes, else one flagged segment)."""
    from grm.pipeline.keyframes import build_keyframes

    with exit_on(*STAGE_ERRORS):
        table, rebuilt = build_keyframes(Corpus(corpus))
    stand_ins = pc.sum(pc.and_(pc.equal(table.column("status"), "ok"), table.column("flagged"))).as_py() or 0
    _status_line(
        "keyframes", rebuilt, table, f"with keyframes ({stand_ins} of them one whole-episode stand-in segment)"
    )


@options(config=SampleConfig, executor=ExecutorSpec)
def sample(corpus: CorpusOpt, config: SampleConfig, executor: ExecutorSpec) -> None:
    """Adaptive sampling of states s_0..s_M per episode (eq. 1) -> states.parquet."""
    from grm.pipeline.sample import build_states

    with exit_on(*STAGE_ERRORS), executor.open() as runner:
        table, rebuilt = build_states(Corpus(corpus), config, runner)
    _status_line("sample", rebuilt, table, "sampled")


@options(config=PairConfig, executor=ExecutorSpec)
def pairs(corpus: CorpusOpt, config: PairConfig, executor: ExecutorSpec) -> None:
    """Stratified hop/gap pairs with zero-hop anchors and recorded augmentations -> pairs/ shards."""
    from grm.pipeline.pairs.shortfall import shortfall_warning
    from grm.pipeline.pairs.stage import build_pairs

    target = Corpus(corpus)
    with exit_on(*STAGE_ERRORS), executor.open() as runner:
        rebuilt = build_pairs(target, config, runner)
        table = target.read(PAIR_EPISODES)
    taken = pc.sum(table.column("hop_taken")).as_py() + pc.sum(table.column("zero_taken")).as_py()
    _status_line("pairs", rebuilt, table, f"paired ({taken:,} pairs before view permutations)")
    print_warning(shortfall_warning(table))


@options(config=FramesConfig, executor=ExecutorSpec)
def frames(corpus: CorpusOpt, config: FramesConfig, executor: ExecutorSpec) -> None:
    """Decode every frame a pair references once, per view -> frames/ shards + frame_index.parquet."""
    from grm.pipeline.frames import build_frames

    target = Corpus(corpus)
    with exit_on(*STAGE_ERRORS), executor.open() as runner:
        rebuilt = build_frames(target, config, runner)
        table = target.read(FRAME_INDEX)
    stored = pc.sum(table.column("frames")).as_py() or 0
    _status_line("frames", rebuilt, table, f"stored ({stored:,} frames per view)")


def register(app: typer.Typer) -> None:
    for command in (keyframes, sample, pairs, frames):
        app.command(command.__name__)(command)
