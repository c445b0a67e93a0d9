"""`grm train compact | vlm` and `grm adapt`: GRM training runs from a corpus."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path
from typing import Annotated

import typer

from grm.cli_options import CorpusLocationOpt, Some, options
from grm.console import console, exit_on
from grm.models.configs import CompactConfig
from grm.train.args import AdaptArgs, TrainArgs, VlmTrainOptions

train_app = typer.Typer(help="Train a General Reward Model on a corpus's pairs and frames (a run directory per run).")
RunOpt = Annotated[Path, typer.Option(help="Run directory (created; --resume continues it).")]
ResumeOpt = Annotated[bool, typer.Option(help="Continue the run from its last checkpoint, bit for bit.")]
VLM_DEFAULTS = {"max_steps": 1000, "batch_size": 4, "eval_every": 200}  # a VLM step costs far more than a compact one


def _errors():
    from grm.contracts import ContractError
    from grm.corpus import MissingFilesystemError
    from grm.stages import StaleInputError
    from grm.train.run_dir import RunError
    from grm.video import FrameReadError

    return (ContractError, FileNotFoundError, FrameReadError, MissingFilesystemError, RunError, StaleInputError,
            ValueError)  # fmt: skip


def _print_result(run: Path, result: dict) -> None:
    console.print(f"run {run}: step {result['step']}, train loss {result['loss']:.4f}, val MSE {result['val_mse']}")


@train_app.command()
@options(config=CompactConfig, args=TrainArgs)
def compact(
    corpus: CorpusLocationOpt,
    run: RunOpt,
    config: CompactConfig,
    args: TrainArgs,
    lr: Annotated[float, typer.Option(help="Peak learning rate (AdamW, cosine decay after warmup).")] = 1e-3,
    resume: ResumeOpt = False,
) -> None:
    """Train the compact GRM from scratch (CPU friendly): a small multi-view transformer with a hop head."""
    from grm.train.compact import train_compact

    with exit_on(*_errors()):
        result = train_compact(corpus, run, config, args, lr, resume)
    _print_result(run, result)


@train_app.command()
@options(model_options=VlmTrainOptions, args=Some(TrainArgs, defaults=VLM_DEFAULTS))
def vlm(
    corpus: CorpusLocationOpt, run: RunOpt, model_options: VlmTrainOptions, args: TrainArgs, resume: ResumeOpt = False
) -> None:
    """Fine-tune a Qwen2.5-VL GRM to answer <score>+NN%</score>; run under `accelerate launch` for many GPUs."""
    from grm.train.vlm import train_vlm

    with exit_on(*_errors()):
        args = replace(args, mixed_precision="bf16" if model_options.bf16 else "no")
        result = train_vlm(corpus, run, model_options, args, resume)
    _print_result(run, result)


@options(args=AdaptArgs)
def adapt(
    run: Annotated[Path, typer.Option(help="The trained run to start from.")],
    out: Annotated[Path, typer.Option(help="The new run (records its parent).")],
    args: AdaptArgs,
    corpus: Annotated[Path | None, typer.Option("--corpus", "-c", help="Corpus holding the --episode.")] = None,
    episode: Annotated[str | None, typer.Option(help="The demonstration: an ingested episode id.")] = None,
    video: Annotated[Path | None, typer.Option(help="Or the demonstration as a folder of per-camera videos.")] = None,
    task: Annotated[str | None, typer.Option(help="Task text of a --video demonstration.")] = None,
    view: Annotated[list[str] | None, typer.Option(help="CAMERA=VIEW for a --video folder (repeatable).")] = None,
) -> None:
    """One-shot adaptation: fine-tune a trained GRM on the pairs of one demonstration (eq. 12)."""
    from grm.train.adapt import adapt as run_adapt
    from grm.train.adapt import corpus_demonstration, folder_demonstration

    with exit_on(*_errors()):
        if (episode is None) == (video is None):
            raise ValueError("give the demonstration as --corpus and --episode, or as --video (with --task)")
        if episode is not None:
            if corpus is None:
                raise ValueError("--episode needs --corpus")
            demo, keyframes = corpus_demonstration(corpus, episode)
        else:
            if not task:
                raise ValueError("--video needs --task")
            views = dict(v.split("=", 1) for v in view or [])
            demo, keyframes = folder_demonstration(video, task, views)
        result = run_adapt(run, out, demo, keyframes, args)
    console.print(f"adapted {run} on {demo['episode_id']} ({result['pairs']} pairs) -> {out}: "
                  f"MSE {result['mse_before']:.4f} -> {result['mse_after']:.4f}")  # fmt: skip


def register(app: typer.Typer) -> None:
    app.add_typer(train_app, name="train")
    app.command("adapt")(adapt)
