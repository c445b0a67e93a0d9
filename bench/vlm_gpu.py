"""GPU measurement of the VLM GRM at the real 3B size: a few training steps of a random-init Qwen2.5-VL.

    python -m bench.vlm_gpu [--steps N] [--images 6]

For a machine with a CUDA GPU (run it as one prepared script). It builds a
Qwen2.5-VL with the dimensions of Qwen2.5-VL-3B-Instruct from a config (random
weights, a small tokenizer trained in code with the full vocabulary size: no
download), then trains a few steps with 6 images per sample in bf16 with
activation checkpointing, LoRA and full fine-tune, and prints samples/s and
peak GPU memory for each. The figures go to docs/training.md with the card's name.
"""

from __future__ import annotations

import argparse
import json
import sys
import time

import numpy as np
import torch
from transformers import Qwen2_5_VLConfig, Qwen2_5_VLForConditionalGeneration

from grm.models.samples import PairSample
from grm.models.vlm.model import VlmGRM
from grm.models.vlm.tiny import SPECIAL_TOKENS, tiny_processor, tiny_tokenizer
from grm.train.vlm import VlmTrainOptions, parameter_groups
from grm.vocabulary import ROLES

VOCAB = 151936  # Qwen2.5-VL's embedding size


def qwen25_vl_3b_config(tokenizer) -> Qwen2_5_VLConfig:
    ids = {t: tokenizer.convert_tokens_to_ids(t) for t in SPECIAL_TOKENS}
    return Qwen2_5_VLConfig(
        text_config=dict(
            vocab_size=VOCAB, hidden_size=2048, intermediate_size=11008, num_hidden_layers=36,
            num_attention_heads=16, num_key_value_heads=2, max_position_embeddings=128000,
            rope_parameters={"rope_type": "default", "rope_theta": 1000000.0, "mrope_section": [16, 24, 24]},
            bos_token_id=ids["<|endoftext|>"], eos_token_id=ids["<|im_end|>"], pad_token_id=ids["<|endoftext|>"],
        ),
        vision_config=dict(depth=32, hidden_size=1280, intermediate_size=3420, num_heads=16, out_hidden_size=2048,
                           fullatt_block_indexes=[7, 15, 23, 31], window_size=112),
        image_token_id=ids["<|image_pad|>"], video_token_id=ids["<|video_pad|>"],
        vision_start_token_id=ids["<|vision_start|>"], vision_end_token_id=ids["<|vision_end|>"],
    )  # fmt: skip


def measure(lora: bool, steps: int, images: int, batch_size: int) -> dict:
    torch.cuda.empty_cache()
    torch.cuda.reset_peak_memory_stats()
    tokenizer = tiny_tokenizer()
    processor = tiny_processor(tokenizer)
    processor.image_processor.max_pixels = processor.image_processor.min_pixels = 256 * 28 * 28
    model = Qwen2_5_VLForConditionalGeneration(qwen25_vl_3b_config(tokenizer)).to(torch.bfloat16).cuda()
    model.gradient_checkpointing_enable()
    model.config.use_cache = False
    grm = VlmGRM(model, processor)
    options = VlmTrainOptions(model="random-3b", lora=lora)
    if lora:
        from peft import LoraConfig, get_peft_model

        from grm.models.vlm.model import LORA_TARGETS

        grm.model = get_peft_model(model, LoraConfig(r=16, lora_alpha=32, target_modules=LORA_TARGETS))
    optimizer = torch.optim.AdamW(parameter_groups(grm, options), weight_decay=0.1)
    rng = np.random.default_rng(0)
    views = ["front", "left_wrist", "right_wrist"][: (images - 2) // 2]
    pictures = {r: [rng.integers(0, 255, (448, 448, 3), dtype=np.uint8) for _ in views] for r in ROLES}
    sample = PairSample("clean the table", views, [True] * len(views), True, True, pictures, 0.3)
    batch = grm.collate([sample] * batch_size).to("cuda")
    tokens = int(batch.inputs["input_ids"].numel())
    for step in range(steps + 2):
        if step == 2:  # the first steps allocate and compile kernels
            torch.cuda.synchronize()
            start = time.perf_counter()
        loss = grm.loss(batch)
        loss.backward()
        optimizer.step()
        optimizer.zero_grad()
    torch.cuda.synchronize()
    seconds = time.perf_counter() - start
    return {
        "mode": "LoRA r16" if lora else "full fine-tune", "images_per_sample": 2 + 2 * len(views),
        "tokens_per_sample": tokens // batch_size, "batch_size": batch_size,
        "samples_per_s": round(steps * batch_size / seconds, 2),
        "peak_memory_gib": round(torch.cuda.max_memory_allocated() / 2**30, 1), "loss": round(loss.item(), 3),
        "gpu": torch.cuda.get_device_name(),
    }  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=5)
    parser.add_argument("--images", type=int, default=6, help="2 references + BEFORE and AFTER per view (6: 2 views)")
    parser.add_argument("--batch-size", type=int, default=2)
    args = parser.parse_args()
    if not torch.cuda.is_available():
        sys.exit("bench/vlm_gpu.py needs a CUDA GPU; nothing measured")
    for lora in (True, False):
        try:
            print(json.dumps(measure(lora, args.steps, args.images, args.batch_size)), flush=True)
        except torch.cuda.OutOfMemoryError as exc:
            print(json.dumps({"mode": "LoRA" if lora else "full", "error": f"out of memory: {exc}"[:300]}), flush=True)


if __name__ == "__main__":
    main()
