"""VLM GRM: a Qwen2.5-VL-architecture model and its processor behind the HopModel interface."""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from transformers import Qwen2_5_VLForConditionalGeneration, Qwen2_5_VLProcessor

from grm.atomic import give_default_mode
from grm.models.hop_model import HopModel, write_model_kind
from grm.models.samples import PairSample
from grm.models.vlm.formats import prompt_format
from grm.models.vlm.grammar import ScoreGrammar, ScoreTokens
from grm.score_text import ScoreFormatError

VLM_FILE = "grm_vlm.json"
LORA_TARGETS = r".*language_model\.layers\.\d+\.(self_attn\.(q|k|v|o)_proj|mlp\.(gate|up|down)_proj)"


@dataclass(frozen=True)
class VlmOptions:
    """What a model folder records (grm_vlm.json) beside the weights, so that loading asks as training did."""

    prompt_format: str = "grm"  # grm | authors | authors-eval (formats.py)
    camera_slots: str = "auto"  # the authors' formats: which view fills each slot (grm/camera_slots.py)
    # one token per character of the longest answer and the end token: the grammar then always finishes,
    # however the tokenizer splits the answer (None: from the format's answers)
    max_new_tokens: int | None = None


@dataclass
class VlmBatch:
    inputs: dict[str, torch.Tensor]  # input_ids, attention_mask, pixel_values, image_grid_thw, mm_token_type_ids
    labels: torch.Tensor | None  # -100 everywhere but the answer
    hop: torch.Tensor | None

    def to(self, device) -> VlmBatch:
        move = lambda t: None if t is None else t.to(device)  # noqa: E731
        return VlmBatch({k: move(v) for k, v in self.inputs.items()}, move(self.labels), move(self.hop))


class VlmGRM(HopModel):
    kind = "vlm"
    prediction_batch_size = 8  # each sample carries up to 4 roles x views pictures through generate()

    def __init__(self, model: Qwen2_5_VLForConditionalGeneration, processor: Qwen2_5_VLProcessor,
                 options: VlmOptions | None = None):  # fmt: skip
        self.model, self.processor, self.options = model, processor, options or VlmOptions()
        self.tokenizer = processor.tokenizer
        self.format = prompt_format(self.options.prompt_format, self.options.camera_slots)
        if self.format.pixel_bounds is not None:  # the bounds the format was trained with, as their trainer sets them
            images = processor.image_processor
            images.min_pixels, images.max_pixels = self.format.pixel_bounds
            images.size = {"shortest_edge": images.min_pixels, "longest_edge": images.max_pixels}
        # refuses, at load, a tokenizer that cannot spell every answer
        self.score_tokens = ScoreTokens(self.tokenizer, self.format.answers)
        self.max_new_tokens = self.options.max_new_tokens or max(map(len, self.format.answers)) + 1
        self.answer_start = self.tokenizer("<|im_start|>assistant\n", add_special_tokens=False)["input_ids"]

    def _prompts(self, samples: list[PairSample]) -> tuple[list[str], list[np.ndarray]]:
        texts, pictures = [], []
        for s in samples:
            text, images = self.format.prompt(s, self.tokenizer)
            texts.append(text)
            pictures.extend(images)
        return texts, pictures

    def _hops(self, samples: list[PairSample]) -> torch.Tensor | None:
        hops = [s.hop for s in samples]
        return torch.tensor(hops, dtype=torch.float32) if all(h is not None for h in hops) else None

    def collate(self, samples: list[PairSample]) -> VlmBatch:
        """Prompt + answer; labels cover only the answer (and its end token)."""
        texts, pictures = self._prompts(samples)
        texts = [t + self.format.answer(s.hop, self.tokenizer) for t, s in zip(texts, samples, strict=True)]
        self.tokenizer.padding_side = "right"
        inputs = dict(self.processor(text=texts, images=pictures, return_tensors="pt", padding=True))
        labels = inputs["input_ids"].clone()
        start = torch.tensor(self.answer_start)
        for row in range(len(labels)):
            ids = inputs["input_ids"][row]
            windows = ids.unfold(0, len(start), 1)
            last = int(torch.nonzero((windows == start).all(dim=1)).max()) + len(start)
            labels[row, :last] = -100
        labels[inputs["attention_mask"] == 0] = -100
        return VlmBatch(inputs, labels, self._hops(samples))

    def collate_for_prediction(self, samples: list[PairSample]) -> VlmBatch:
        texts, pictures = self._prompts(samples)
        self.tokenizer.padding_side = "left"
        inputs = dict(self.processor(text=texts, images=pictures, return_tensors="pt", padding=True))
        return VlmBatch(inputs, None, self._hops(samples))

    def loss(self, batch: VlmBatch, module: torch.nn.Module | None = None) -> torch.Tensor:
        return (module or self.model)(**batch.inputs, labels=batch.labels).loss

    def answers(self, batch: VlmBatch) -> list[str]:
        """The generated answer texts (greedy, constrained to the score grammar)."""
        device = next(self.model.parameters()).device
        batch = batch.to(device)
        prompt_length = batch.inputs["input_ids"].shape[1]
        was_training = self.model.training
        self.model.eval()
        with torch.no_grad():
            out = self.model.generate(
                **batch.inputs, max_new_tokens=self.max_new_tokens, do_sample=False,
                logits_processor=[ScoreGrammar(self.tokenizer, prompt_length, self.score_tokens)],
                eos_token_id=self.tokenizer.eos_token_id, pad_token_id=self.tokenizer.pad_token_id,
            )  # fmt: skip
        self.model.train(was_training)
        return self.tokenizer.batch_decode(out[:, prompt_length:], skip_special_tokens=True)

    def predict_batch(self, batch: VlmBatch) -> np.ndarray:
        hops = []
        for text in self.answers(batch):
            try:
                hops.append(self.format.hop(text))
            except ScoreFormatError:
                hops.append(float("nan"))  # an error value, never a silent 0
        return np.array(hops)

    def predict(self, samples: list[PairSample], batch_size: int = 8) -> np.ndarray:
        out = [self.predict_batch(self.collate_for_prediction(samples[i : i + batch_size]))
               for i in range(0, len(samples), batch_size)]  # fmt: skip
        return np.concatenate(out) if out else np.zeros(0)

    @property
    def module(self) -> torch.nn.Module:
        return self.model

    def save_pretrained(self, path: Path, state_dict: dict | None = None) -> None:
        path = Path(path)
        if hasattr(self.model, "merge_and_unload"):  # LoRA: save plain weights with the adapters merged in
            self.model.merge_and_unload().save_pretrained(path)
        else:
            self.model.save_pretrained(path, state_dict=state_dict)
        self.processor.save_pretrained(path)
        for weights in path.glob("*.safetensors"):  # safetensors writes 0600 files
            give_default_mode(weights)
        write_model_kind(path, self.kind)
        (path / VLM_FILE).write_text(json.dumps(asdict(self.options), indent=2) + "\n")

    @classmethod
    def from_pretrained(cls, path: str | Path, dtype: Any = None, **overrides: Any) -> VlmGRM:
        """A local folder or a hub id of any Qwen2.5-VL-architecture checkpoint (Qwen2.5-VL, RoboBrain 2.0,
        Robo-Dopamine-GRM-3B); `overrides` (prompt_format=..., camera_slots=...) replace what the folder records."""
        options_file = Path(path) / VLM_FILE
        recorded = json.loads(options_file.read_text()) if options_file.exists() else {}
        options = VlmOptions(**(recorded | {k: v for k, v in overrides.items() if v is not None}))
        prompt_format(options.prompt_format, options.camera_slots)  # a bad choice fails before the weights load
        model = Qwen2_5_VLForConditionalGeneration.from_pretrained(path, dtype=dtype)
        processor = Qwen2_5_VLProcessor.from_pretrained(path)
        return cls(model, processor, options)
