"""Compact GRM: one image encoder for every view of every role, role/view/task tokens, a small transformer, a hop head.

Tokens: [summary, task, init x V, goal x V, BEFORE x V, AFTER x V]. Hidden
views and hidden references are masked out of attention, so one model serves
1..max_views cameras and a no-goal mode.
"""

from __future__ import annotations

import json
import zlib
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from safetensors.torch import load_file, save_file
from torch import nn

from grm.atomic import write_atomic
from grm.models.configs import CompactConfig
from grm.models.hop_model import HopModel, write_model_kind
from grm.models.samples import PairSample
from grm.vocabulary import CANONICAL_VIEWS, ROLES

WEIGHTS = "model.safetensors"
CONFIG = "config.json"


def hop_mse(predicted: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    return F.mse_loss(predicted, target)  # eq. 12: the GRM's hop regression loss


def task_word_ids(text: str, buckets: int) -> list[int]:
    """Stable hashed ids of the task's words (crc32: the same in every process)."""
    return [zlib.crc32(w.encode()) % buckets for w in text.lower().replace(",", " ").replace(".", " ").split()] or [0]


@dataclass
class CompactBatch:
    images: torch.Tensor  # (K, 3, S, S) uint8: each distinct picture the model may look at, once
    slots: torch.Tensor  # (B, 4 roles, V) long: which of `images` fills the slot, -1 where nothing is shown
    view_ids: torch.Tensor  # (B, V) long: canonical view index
    words: torch.Tensor  # flat word ids of every task
    word_offsets: torch.Tensor  # (B,) start of each task in `words`
    hop: torch.Tensor | None  # (B,)

    def to(self, device) -> CompactBatch:
        return CompactBatch(*(None if t is None else t.to(device) for t in (
            self.images, self.slots, self.view_ids, self.words, self.word_offsets, self.hop)))  # fmt: skip

    @property
    def present(self) -> torch.Tensor:
        """(B, 4, V) bool: the model may look at this picture."""
        return self.slots >= 0


class ImageEncoder(nn.Module):
    """A patchifying stem (4 x 4, stride 4) and three strided convolutions: cheap enough for 12 pictures a pair."""

    def __init__(self, width: int):
        super().__init__()
        self.features = nn.Sequential(
            nn.Conv2d(3, 32, 4, stride=4), nn.BatchNorm2d(32), nn.GELU(),
            nn.Conv2d(32, 64, 3, stride=2, padding=1), nn.BatchNorm2d(64), nn.GELU(),
            nn.Conv2d(64, 96, 3, stride=2, padding=1), nn.BatchNorm2d(96), nn.GELU(),
            nn.Conv2d(96, 128, 3, stride=2, padding=1), nn.BatchNorm2d(128), nn.GELU(),
            nn.AdaptiveAvgPool2d(1), nn.Flatten(),
        )  # fmt: skip
        self.project = nn.Linear(128, width)

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.project(self.features(images))


class CompactGRM(nn.Module, HopModel):
    kind = "compact"
    prediction_batch_size = 256  # shared pictures are encoded once per batch, so bigger batches are cheaper per hop

    def __init__(self, config: CompactConfig):
        super().__init__()
        self.config = config
        w = config.width
        self.encoder = ImageEncoder(w)
        self.role = nn.Embedding(len(ROLES) + 2, w)  # + summary, task
        self.view = nn.Embedding(len(CANONICAL_VIEWS), w)
        self.task = nn.EmbeddingBag(config.task_buckets, w, mode="mean")
        self.summary = nn.Parameter(torch.zeros(w))
        layer = nn.TransformerEncoderLayer(w, config.heads, 2 * w, config.dropout, batch_first=True, norm_first=True)
        self.transformer = nn.TransformerEncoder(layer, config.layers, enable_nested_tensor=False)
        self.norm = nn.LayerNorm(w)
        self.hop_head = nn.Linear(w, 1)
        self.bin_head = nn.Linear(w, config.classify_bins) if config.classify_bins else None
        self.register_buffer("mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False)
        self.register_buffer("std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False)

    @property
    def image_size(self) -> int:
        return self.config.image_size

    def collate(self, samples: list[PairSample]) -> CompactBatch:
        """Pictures shared by several samples (the same array object: s_init, s_goal and frames of an episode
        evaluated from every perspective) are stored and encoded once per batch; hidden ones not at all."""
        c, n = self.config, len(samples)
        slots = torch.full((n, len(ROLES), c.max_views), -1, dtype=torch.long)
        view_ids = torch.zeros((n, c.max_views), dtype=torch.long)
        pictures: list[torch.Tensor] = []
        seen: dict[int, int] = {}  # id(picture) -> its row in `pictures`; the samples keep every picture alive
        words, offsets = [], []
        for i, s in enumerate(samples):
            if len(s.views) > c.max_views:
                raise ValueError(f"{s.pair_id}: {len(s.views)} views, the model takes at most {c.max_views}")
            view_ids[i, : len(s.views)] = torch.tensor([CANONICAL_VIEWS.index(v) for v in s.views])
            for r, role in enumerate(ROLES):
                visible = {"init": s.init_visible, "goal": s.goal_visible}.get(role, True)
                for v, (picture, keep) in enumerate(zip(s.images[role], s.view_mask, strict=True)):
                    if picture.shape[:2] != (c.image_size, c.image_size):
                        raise ValueError(f"{s.pair_id}: pictures must be {c.image_size}px squares, got {picture.shape}")
                    if not (keep and visible):
                        continue
                    if id(picture) not in seen:
                        seen[id(picture)] = len(pictures)
                        pictures.append(torch.from_numpy(np.ascontiguousarray(picture)).permute(2, 0, 1))
                    slots[i, r, v] = seen[id(picture)]
            offsets.append(len(words))
            words.extend(task_word_ids(s.task, c.task_buckets))
        hops = [s.hop for s in samples]
        return CompactBatch(
            torch.stack(pictures), slots, view_ids, torch.tensor(words), torch.tensor(offsets),
            torch.tensor(hops, dtype=torch.float32) if all(h is not None for h in hops) else None,
        )  # fmt: skip

    def encode(self, batch: CompactBatch) -> torch.Tensor:
        n, roles, views = batch.slots.shape
        present = batch.present
        encoded = self.encoder(batch.images.float().div(255).sub(self.mean).div(self.std))
        tokens = encoded.new_zeros((n, roles, views, encoded.shape[-1]))
        tokens[present] = encoded[batch.slots[present]]
        role_ids = torch.arange(roles, device=tokens.device).view(1, roles, 1)
        tokens = tokens + self.role(role_ids) + self.view(batch.view_ids).unsqueeze(1)
        task = self.task(batch.words, batch.word_offsets) + self.role.weight[roles + 1]
        summary = (self.summary + self.role.weight[roles]).expand(n, 1, -1)
        sequence = torch.cat([summary, task.unsqueeze(1), tokens.flatten(1, 2)], dim=1)
        always = torch.zeros(n, 2, dtype=torch.bool, device=tokens.device)  # summary and task are never hidden
        hidden = torch.cat([always, ~batch.present.flatten(1)], dim=1)
        return self.norm(self.transformer(sequence, src_key_padding_mask=hidden)[:, 0])

    def forward(self, batch: CompactBatch) -> tuple[torch.Tensor, torch.Tensor | None]:
        summary = self.encode(batch)
        hop = torch.tanh(self.hop_head(summary).squeeze(-1))
        return hop, (self.bin_head(summary) if self.bin_head is not None else None)

    def loss(self, batch: CompactBatch, module: nn.Module | None = None) -> torch.Tensor:
        hop, logits = (module or self)(batch)
        loss = hop_mse(hop, batch.hop)
        if logits is not None:
            bins = self.config.classify_bins
            target = torch.clamp(((batch.hop + 1) / 2 * bins).long(), 0, bins - 1)
            loss = loss + self.config.classify_weight * F.cross_entropy(logits, target)
        return loss

    @torch.no_grad()
    def predict_batch(self, batch: CompactBatch) -> np.ndarray:
        was_training = self.training
        self.eval()
        hop, _ = self(batch.to(self.summary.device))
        self.train(was_training)
        return hop.cpu().numpy().astype(np.float64)

    @property
    def module(self) -> nn.Module:
        return self

    def save_pretrained(self, path: Path, state_dict: dict | None = None) -> None:
        path = Path(path)
        write_model_kind(path, self.kind)
        (path / CONFIG).write_text(json.dumps(asdict(self.config), indent=2) + "\n")
        weights = state_dict if state_dict is not None else self.state_dict()
        tensors = {k: v.contiguous() for k, v in weights.items()}
        write_atomic(path / WEIGHTS, lambda tmp: save_file(tensors, str(tmp)))

    @classmethod
    def from_pretrained(cls, path: Path) -> CompactGRM:
        path = Path(path)
        model = cls(CompactConfig(**json.loads((path / CONFIG).read_text())))
        model.load_state_dict(load_file(str(path / WEIGHTS)))
        return model.eval()
