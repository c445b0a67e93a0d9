"""The one interface every GRM implements: hops in [-1, 1] for PairSamples; save and load from a folder."""

from __future__ import annotations

import json
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Any

import numpy as np
import torch

from grm.models.samples import PairSample

MODEL_FILE = "grm_model.json"  # {"kind": ...}: which class reads the folder


class HopModel(ABC):
    kind: str
    prediction_batch_size: int = 64  # samples per model call when the caller does not say
    image_size: int | None = None  # the square size pictures are resized to; None: the model's processor decides

    @abstractmethod
    def collate(self, samples: list[PairSample]) -> Any:
        """Model inputs for a list of samples (runs in DataLoader workers)."""

    @property
    @abstractmethod
    def module(self) -> torch.nn.Module:
        """The torch module that trains (the model itself, or the network a wrapper holds)."""

    def collate_for_prediction(self, samples: list[PairSample]) -> Any:
        """Model inputs for predicting (the same as for training unless the model generates its answer)."""
        return self.collate(samples)

    @abstractmethod
    def loss(self, batch: Any, module: torch.nn.Module | None = None) -> torch.Tensor:
        """Training loss of a collated batch with labels; `module` is this model as wrapped for training."""

    @abstractmethod
    def predict_batch(self, batch: Any) -> np.ndarray:
        """Hops in [-1, 1] for a collated batch; NaN where the model gave no usable answer."""

    def predict(self, samples: list[PairSample], batch_size: int | None = None) -> np.ndarray:
        batch_size = batch_size or self.prediction_batch_size
        out = [
            self.predict_batch(self.collate_for_prediction(samples[i : i + batch_size]))
            for i in range(0, len(samples), batch_size)
        ]
        return np.concatenate(out) if out else np.zeros(0)

    @abstractmethod
    def save_pretrained(self, path: Path, state_dict: dict | None = None) -> None:
        """Everything needed to predict again: config, weights, processor (`state_dict`: gathered by accelerate)."""


def write_model_kind(path: Path, kind: str, extra: dict | None = None) -> None:
    path.mkdir(parents=True, exist_ok=True)
    (path / MODEL_FILE).write_text(json.dumps({"kind": kind, **(extra or {})}, indent=2) + "\n")


def load_hop_model(path: Path) -> HopModel:
    """Load whichever GRM a folder holds (a run's `model/`, or a folder written by save_pretrained)."""
    path = Path(path)
    if (path / "model" / MODEL_FILE).exists():
        path = path / "model"
    if not (path / MODEL_FILE).exists() and _is_qwen_vl(path):  # a hub checkpoint as downloaded (Robo-Dopamine-GRM-3B)
        from grm.models.vlm.model import VlmGRM

        return VlmGRM.from_pretrained(path)
    if not (path / MODEL_FILE).exists():
        raise FileNotFoundError(f"{path} holds no grm model ({MODEL_FILE} missing): pass a trained run or model folder")
    from safetensors import SafetensorError

    try:
        return _load(path)
    except (OSError, KeyError, RuntimeError, SafetensorError, ValueError) as exc:
        why = " ".join(f"{type(exc).__name__}: {exc}".split())
        raise ValueError(
            f"{path}: the model is damaged ({why}); save it again (a training run: delete its result.json "
            "and re-run the same `grm train ... --resume`, which writes the model from its last checkpoint)"
        ) from exc


def _is_qwen_vl(path: Path) -> bool:
    try:
        return json.loads((path / "config.json").read_text()).get("model_type") == "qwen2_5_vl"
    except (OSError, ValueError):
        return False


def _load(path: Path) -> HopModel:
    kind = json.loads((path / MODEL_FILE).read_text())["kind"]
    if kind == "compact":
        from grm.models.compact import CompactGRM

        return CompactGRM.from_pretrained(path)
    if kind == "vlm":
        from grm.models.vlm.model import VlmGRM

        return VlmGRM.from_pretrained(path)
    raise ValueError(f"unknown model kind {kind!r}")
