"""`grm train compact | vlm` and `grm adapt`: GRM training runs from a corpus."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from grm.console import console, exit_on

train_app = typer.Typer(help="Train a General Reward Model on a corpus's pairs and frames (a run directory per run).")
# a str: typer's Path would turn s3://bucket into s3:/bucket
CorpusOpt = Annotated[str, typer.Option("--corpus", "-c", help="Corpus (pairs/, frames/): a folder or an fsspec URL.")]
RunOpt = Annotated[Path, typer.Option(help="Run directory (created; --resume continues it).")]
StepsOpt = Annotated[int, typer.Option(min=1, help="Optimizer steps.")]
BatchOpt = Annotated[int, typer.Option(min=1, help="Pairs per step (per process; times --grad-accum).")]
ResumeOpt = Annotated[bool, typer.Option(help="Continue the run from its last checkpoint, bit for bit.")]
SeedOpt = Annotated[int, typer.Option(help="Data order, initialisation and dropout.")]
WorkersOpt = Annotated[
    int, typer.Option(min=0, help="DataLoader processes decoding JPEG (0 = in the training process).")
]
EvalOpt = Annotated[int, typer.Option(min=0, help="Validation MSE every N steps (0 = only at the end).")]
CheckpointOpt = Annotated[int, typer.Option(min=0, help="Checkpoint every N steps (and at the end).")]


def _errors():
    from grm.contracts import ContractError
    from grm.corpus import MissingFilesystemError
    from grm.stages import StaleInputError
    from grm.train.run_dir import RunError

    return (ContractError, FileNotFoundError, MissingFilesystemError, RunError, StaleInputError, ValueError)


def _print_result(run: Path, result: dict) -> None:
    console.print(f"run {run}: step {result['step']}, train loss {result['loss']:.4f}, val MSE {result['val_mse']}")


@train_app.command()
def compact(
    corpus: CorpusOpt,
    run: RunOpt,
    max_steps: StepsOpt = 600,
    batch_size: BatchOpt = 32,
    lr: Annotated[float, typer.Option(help="Peak learning rate (AdamW, cosine decay after warmup).")] = 1e-3,
    image_size: Annotated[int, typer.Option(help="Pictures are resized to this square, pixels.")] = 64,
    width: Annotated[int, typer.Option(help="Token width of the transformer.")] = 128,
    layers: Annotated[int, typer.Option(help="Transformer layers.")] = 3,
    classify_bins: Annotated[int, typer.Option(help="> 0 adds a classification head over this many hop bins.")] = 0,
    eval_every: EvalOpt = 100,
    checkpoint_every: CheckpointOpt = 200,
    seed: SeedOpt = 0,
    workers: WorkersOpt = 2,
    resume: ResumeOpt = False,
) -> None:
    """Train the compact GRM from scratch (CPU friendly): a small multi-view transformer with a hop head."""
    from grm.models.compact import CompactConfig
    from grm.train.compact import train_compact
    from grm.train.loop import TrainArgs

    with exit_on(*_errors()):
        config = CompactConfig(image_size=image_size, width=width, layers=layers, classify_bins=classify_bins)
        args = TrainArgs(max_steps=max_steps, batch_size=batch_size, eval_every=eval_every,
                         checkpoint_every=checkpoint_every, seed=seed, workers=workers)  # fmt: skip
        result = train_compact(corpus, run, config, args, lr, resume)
    _print_result(run, result)


@train_app.command()
def vlm(
    corpus: CorpusOpt,
    run: RunOpt,
    model: Annotated[str, typer.Option(help="Qwen2.5-VL-architecture checkpoint: a local folder or a hub id.")],
    lora: Annotated[bool, typer.Option(help="LoRA on the language model's linear layers (--no-lora: full).")] = True,
    lora_rank: Annotated[int, typer.Option(help="LoRA rank.")] = 16,
    lr_vision: Annotated[float, typer.Option(help="Vision tower learning rate (full fine-tune).")] = 5e-6,
    lr_projector: Annotated[float, typer.Option(help="Projector (merger) learning rate (full fine-tune).")] = 1e-5,
    lr_llm: Annotated[float, typer.Option(help="Language model (or LoRA adapter) learning rate.")] = 1e-5,
    bf16: Annotated[bool, typer.Option(help="bfloat16 weights and autocast.")] = False,
    gradient_checkpointing: Annotated[bool, typer.Option(help="Recompute activations to save memory.")] = False,
    max_steps: StepsOpt = 1000,
    batch_size: BatchOpt = 4,
    grad_accum: Annotated[int, typer.Option(min=1, help="Micro-batches per optimizer step.")] = 1,
    warmup_ratio: Annotated[float, typer.Option(help="Share of steps warming up (cosine decay after).")] = 0.03,
    eval_every: EvalOpt = 200,
    checkpoint_every: CheckpointOpt = 200,
    seed: SeedOpt = 0,
    workers: WorkersOpt = 2,
    resume: ResumeOpt = False,
) -> None:
    """Fine-tune a Qwen2.5-VL GRM to answer <score>+NN%</score>; run under `accelerate launch` for many GPUs."""
    from grm.train.loop import TrainArgs
    from grm.train.vlm import VlmTrainOptions, train_vlm

    with exit_on(*_errors()):
        options = VlmTrainOptions(model=model, lora=lora, lora_rank=lora_rank, lr_vision=lr_vision,
                                  lr_projector=lr_projector, lr_llm=lr_llm, bf16=bf16,
                                  gradient_checkpointing=gradient_checkpointing)  # fmt: skip
        args = TrainArgs(max_steps=max_steps, batch_size=batch_size, grad_accum=grad_accum, warmup_ratio=warmup_ratio,
                         eval_every=eval_every, checkpoint_every=checkpoint_every, seed=seed, workers=workers,
                         mixed_precision="bf16" if bf16 else "no")  # fmt: skip
        result = train_vlm(corpus, run, options, args, resume)
    _print_result(run, result)


def adapt(
    run: Annotated[Path, typer.Option(help="The trained run to start from.")],
    out: Annotated[Path, typer.Option(help="The new run (records its parent).")],
    corpus: Annotated[Path | None, typer.Option("--corpus", "-c", help="Corpus holding the --episode.")] = None,
    episode: Annotated[str | None, typer.Option(help="The demonstration: an ingested episode id.")] = None,
    video: Annotated[Path | None, typer.Option(help="Or the demonstration as a folder of per-camera videos.")] = None,
    task: Annotated[str | None, typer.Option(help="Task text of a --video demonstration.")] = None,
    view: Annotated[list[str] | None, typer.Option(help="CAMERA=VIEW for a --video folder (repeatable).")] = None,
    steps: Annotated[int, typer.Option(min=1, help="Fine-tuning steps.")] = 100,
    lr: Annotated[float, typer.Option(help="Learning rate.")] = 1e-4,
    batch_size: BatchOpt = 16,
    pairs: Annotated[int, typer.Option(min=1, help="Pairs drawn from the demonstration.")] = 256,
    chunk_size: Annotated[int, typer.Option(min=1, help="C of eq. 1 for the demonstration's states.")] = 20,
    seed: SeedOpt = 0,
) -> None:
    """One-shot adaptation: fine-tune a trained GRM on the pairs of one demonstration (eq. 12)."""
    from grm.train.adapt import AdaptArgs, corpus_demonstration, folder_demonstration
    from grm.train.adapt import adapt as run_adapt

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
        args = AdaptArgs(steps=steps, lr=lr, batch_size=batch_size, pairs=pairs, chunk_size=chunk_size, seed=seed)
        result = run_adapt(run, out, demo, keyframes, args)
    console.print(f"adapted {run} on {demo['episode_id']} ({result['pairs']} pairs) -> {out}: "
                  f"MSE {result['mse_before']:.4f} -> {result['mse_after']:.4f}")  # fmt: skip


def register(app: typer.Typer) -> None:
    app.add_typer(train_app, name="train")
    app.command("adapt")(adapt)
