"""The arguments of training runs: light to import (the command line builds its options from them)."""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from grm.cli_options import option


@dataclass(frozen=True)
class TrainArgs:
    max_steps: int = option(600, min=1, help="Optimizer steps.")
    batch_size: int = option(32, min=1, help="Pairs per step (per process; times --grad-accum).")
    grad_accum: int = option(1, min=1, help="Micro-batches per optimizer step.")
    weight_decay: float = 0.1
    warmup_ratio: float = option(0.03, min=0, max=1, help="Share of steps warming up (cosine decay after).")
    clip_norm: float = 1.0
    eval_every: int = option(100, min=0, help="Validation MSE every N steps (0 = only at the end).")
    checkpoint_every: int = option(200, min=0, help="Checkpoint every N steps (and at the end).")
    log_every: int = 10
    seed: int = option(0, help="Data order, initialisation and dropout.")
    workers: int = option(2, min=0, help="DataLoader processes decoding JPEG (0 = in the training process).")
    threads: int = option(
        0,
        min=0,
        help="Torch threads of the training process; 0 = the cores it may use (its affinity) less one per "
        "--workers, at least 1. Each loader worker uses one thread.",
    )
    mixed_precision: str = "no"  # no | bf16

    def identity(self) -> dict[str, Any]:
        """What makes two runs the same run (how long it trains and how often it saves may change on resume)."""
        return {
            k: v
            for k, v in asdict(self).items()
            if k not in ("max_steps", "eval_every", "checkpoint_every", "log_every", "threads")
        }


@dataclass(frozen=True)
class VlmTrainOptions:
    model: str = option(help="Qwen2.5-VL-architecture checkpoint: a local folder or a hub id.")
    prompt_format: str | None = option(
        None, help="grm | authors | authors-eval (docs/checkpoints.md); default: what --model records, else grm.",
        cli_type=str, parse=str, show="recorded",
    )  # fmt: skip
    camera_slots: str | None = option(
        None, help="Authors' formats: auto or SLOT=VIEW,... (default: what --model records, else auto).",
        cli_type=str, parse=str, show="recorded",
    )  # fmt: skip
    lora: bool = option(True, help="LoRA on the language model's linear layers (--no-lora: full).")
    lora_rank: int = option(16, min=1, help="LoRA rank.")
    lora_alpha: int = 32
    lora_dropout: float = 0.05
    lr_vision: float = option(5e-6, help="Vision tower learning rate (full fine-tune; the paper's table 6).")
    lr_projector: float = option(1e-5, help="Projector (merger) learning rate (full fine-tune).")
    lr_llm: float = option(1e-5, help="Language model (or LoRA adapter) learning rate (the paper's table 6).")
    bf16: bool = option(False, help="bfloat16 weights and autocast.")
    gradient_checkpointing: bool = option(False, help="Recompute activations to save memory.")


@dataclass(frozen=True)
class AdaptArgs:
    steps: int = option(100, min=1, help="Fine-tuning steps.")
    lr: float = option(1e-4, help="Learning rate.")
    batch_size: int = option(16, min=1, help="Pairs per step.")
    pairs: int = option(256, min=1, help="Pairs drawn from every defined pair of the demonstration.")
    chunk_size: int = option(20, min=1, help="C of eq. 1 for the demonstration's states.")
    seed: int = option(0, help="Pairs drawn and data order.")
