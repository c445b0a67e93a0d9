"""`grm train vlm`: fine-tune a Qwen2.5-VL-architecture GRM, fully or with LoRA on the language model."""

from __future__ import annotations

from dataclasses import asdict
from pathlib import Path

import torch
from accelerate.utils import set_seed

from grm.corpus import open_corpus
from grm.models.vlm.model import LORA_TARGETS, VlmGRM
from grm.train.args import VlmTrainOptions
from grm.train.data import corpus_fingerprint
from grm.train.loop import TrainArgs, start_run, train


def parameter_groups(grm: VlmGRM, options: VlmTrainOptions) -> list[dict]:
    """Vision tower, projector and language model each get their learning rate (LoRA: only the adapters train)."""
    groups: dict[str, list[torch.nn.Parameter]] = {"vision": [], "projector": [], "llm": []}
    for name, parameter in grm.model.named_parameters():
        if not parameter.requires_grad:
            continue
        part = "projector" if ".visual.merger." in name else "vision" if ".visual." in name else "llm"
        groups[part].append(parameter)
    rates = {"vision": options.lr_vision, "projector": options.lr_projector, "llm": options.lr_llm}
    return [{"params": ps, "lr": rates[part], "name": part} for part, ps in groups.items() if ps]


def prepare_model(options: VlmTrainOptions) -> VlmGRM:
    grm = VlmGRM.from_pretrained(options.model, dtype=torch.bfloat16 if options.bf16 else None,
                                 prompt_format=options.prompt_format, camera_slots=options.camera_slots)  # fmt: skip
    if options.gradient_checkpointing:
        grm.model.gradient_checkpointing_enable()
        grm.model.config.use_cache = False
    if options.lora:
        from peft import LoraConfig, get_peft_model

        config = LoraConfig(r=options.lora_rank, lora_alpha=options.lora_alpha, lora_dropout=options.lora_dropout,
                            target_modules=LORA_TARGETS)  # fmt: skip
        grm.model = get_peft_model(grm.model, config)
    return grm


def train_vlm(corpus_location: Path | str, run: Path, options: VlmTrainOptions, args: TrainArgs, resume: bool) -> dict:
    corpus = open_corpus(corpus_location)
    identity = {
        "kind": "vlm", "corpus": str(corpus.root), "corpus_fingerprint": corpus_fingerprint(corpus),
        "model": asdict(options), "train": args.identity(), "parent": None,
    }  # fmt: skip
    run, accelerator = start_run(run, identity, resume, args)
    set_seed(args.seed)  # LoRA adapters start from random weights
    grm = prepare_model(options)
    return train(grm, parameter_groups(grm, options), corpus.root, run, args, None, resume, accelerator)
