"""The training loop, top to bottom: one optimizer step per iteration, checkpoints you can resume bit for bit.

Runs through accelerate, so the same loop runs on a CPU, one GPU, or many GPUs
and nodes under `accelerate launch` (FSDP, DeepSpeed: see grm/train/configs/).
"""

from __future__ import annotations

import json
import math
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from accelerate import Accelerator
from accelerate.utils import set_seed
from transformers import get_cosine_schedule_with_warmup

from grm.console import console, print_warning, progress_bar
from grm.corpus import open_corpus
from grm.models.hop_model import HopModel
from grm.split_counts import empty_val_warning
from grm.train.args import TrainArgs
from grm.train.data import make_loader
from grm.train.run_dir import (
    RunError,
    append_metrics,
    checkpoint_dir,
    join_run,
    last_logged,
    latest_checkpoint,
    open_run,
    prune_checkpoints,
    read_result,
    record_result,
    truncate_metrics,
)  # fmt: skip
from grm.train.threads import training_threads


def start_run(run: Path, identity: dict[str, Any], resume: bool, args: TrainArgs) -> tuple[Path, Accelerator]:
    """This process's accelerator, and the run: the main process creates or reopens it, the others wait and join it."""
    accelerator = Accelerator(gradient_accumulation_steps=args.grad_accum, mixed_precision=args.mixed_precision)
    path = open_run(run, identity, resume) if accelerator.is_main_process else None
    accelerator.wait_for_everyone()
    return path or join_run(run, identity), accelerator


def evaluate_mse(model: HopModel, root: Path | str, image_size: int | None, batch_size: int) -> tuple[float, int]:
    """(mean squared hop error on the val split, pairs); NaN answers count as the worst error (4)."""
    loader = make_loader(root, "val", batch_size, model.collate_for_prediction, image_size, train=False)
    errors = []
    for batch in loader:
        predicted = model.predict_batch(batch)
        target = np.array(batch_targets(batch))
        errors.append(np.where(np.isnan(predicted), 4.0, (predicted - target) ** 2))
    flat = np.concatenate(errors) if errors else np.zeros(0)
    return (float(flat.mean()) if len(flat) else float("nan")), len(flat)


def batch_targets(batch: Any) -> list[float]:
    hop = batch.hop if hasattr(batch, "hop") else batch["hop"]
    return hop.tolist()


def train(
    model: HopModel,
    param_groups: list[dict],
    root: Path | str,  # the corpus: a local path or an fsspec URL
    run: Path,
    args: TrainArgs,
    image_size: int | None,
    resume: bool,
    accelerator: Accelerator,  # from start_run
) -> dict[str, float]:
    finished = read_result(run)
    if finished is not None and finished["step"] >= args.max_steps:
        if accelerator.is_main_process:
            console.print(f"{run}: up to date (finished at step {finished['step']})")
        return finished
    if finished is not None and not resume:
        raise RunError(f"{run} finished at step {finished['step']}: pass --resume to train it on to {args.max_steps}")
    if accelerator.is_main_process and args.eval_every:
        print_warning(empty_val_warning(open_corpus(root)))
    set_seed(args.seed)
    torch.set_num_threads(training_threads(args.threads, args.workers))  # grm/train/threads.py
    optimizer = torch.optim.AdamW(param_groups, weight_decay=args.weight_decay)
    scheduler = get_cosine_schedule_with_warmup(
        optimizer, math.ceil(args.warmup_ratio * args.max_steps), args.max_steps
    )
    module, optimizer, scheduler = accelerator.prepare(model.module, optimizer, scheduler)
    main = accelerator.is_main_process  # the one that logs; every process steps, evaluates and checkpoints

    step = 0
    if resume and (checkpoint := latest_checkpoint(run)) is not None:
        position = json.loads((checkpoint / "position.json").read_text())
        if {"processes": 1} | position != data_position(position["step"], args, accelerator):  # older: 1 process
            raise ValueError(
                f"{checkpoint} was written with {position}; resume with the same --workers, batch size and processes"
            )
        accelerator.load_state(str(checkpoint))
        step = position["step"]
        if main:
            truncate_metrics(run, step)
            console.print(f"resuming {run} at step {step}")
    loader = make_loader(root, "train", args.batch_size, model.collate, image_size, args.seed, args.workers,
                         skip_batches=step * args.grad_accum,
                         process=(accelerator.process_index, accelerator.num_processes))  # fmt: skip
    batches = iter(loader)
    module.train()
    last: dict[str, Any] = {"step": step, "loss": float("nan"), "val_mse": ""} | last_logged(run) if step else {}
    started, seen = time.perf_counter(), 0
    with progress_bar(disable=not main) as progress:
        bar = progress.add_task("train", total=args.max_steps, completed=step)
        while step < args.max_steps:
            for _ in range(args.grad_accum):
                batch = next(batches, None)
                if batch is None:
                    raise ValueError(
                        f"process {accelerator.process_index} got no training pairs: the train split's pair shards "
                        f"are fewer than the {accelerator.num_processes} processes x {max(args.workers, 1)} loader "
                        "workers reading them; use fewer --workers or processes"
                    )
                batch = batch.to(accelerator.device)
                with accelerator.accumulate(module):
                    loss = model.loss(batch, module)
                    accelerator.backward(loss)
                    if accelerator.sync_gradients:
                        accelerator.clip_grad_norm_(module.parameters(), args.clip_norm)
                    optimizer.step()
                    scheduler.step()
                    optimizer.zero_grad()
                seen += len(batch_targets(batch))
            step += 1
            progress.update(bar, advance=1, description=f"train loss {loss.item():.4f}")
            row = {"step": step, "loss": float(loss.item()), "lr": scheduler.get_last_lr()[0],
                   "samples_per_s": seen / (time.perf_counter() - started), "val_mse": ""}  # fmt: skip
            if args.eval_every and (step % args.eval_every == 0 or step == args.max_steps):
                row["val_mse"], _ = evaluate_mse(model, root, image_size, args.batch_size)
                module.train()
            if step % args.log_every == 0 or row["val_mse"] != "" or step == args.max_steps:
                if main:
                    append_metrics(run, row)
                last = row
            if (args.checkpoint_every and step % args.checkpoint_every == 0) or step == args.max_steps:
                save_checkpoint(accelerator, run, step, args)
    accelerator.wait_for_everyone()
    state = accelerator.get_state_dict(module)  # gathers sharded (FSDP, ZeRO-3) weights
    if accelerator.is_main_process:
        model.save_pretrained(run / "model", state_dict=state)
        record_result(run, last)
    return last


def save_checkpoint(accelerator: Accelerator, run: Path, step: int, args: TrainArgs) -> None:
    target = checkpoint_dir(run, step)
    accelerator.save_state(str(target))
    accelerator.wait_for_everyone()
    if accelerator.is_main_process:
        position = data_position(step, args, accelerator)
        (target / "position.json").write_text(json.dumps(position) + "\n")  # last: marks the checkpoint complete
        prune_checkpoints(run)


def data_position(step: int, args: TrainArgs, accelerator: Accelerator) -> dict[str, int]:
    """Where the data streams stand: a resumed run must read them the same way to skip exactly what was seen."""
    processes = accelerator.num_processes
    return {"step": step, "workers": args.workers, "batch_size": args.batch_size, "processes": processes}
