"""Prompt formats of the VLM GRM: how a sample becomes a prompt, and its answer the text the model writes.

`grm`: grm's own wording (prompt.py), integer percents, each shown view named.
`authors`: the Robo-Dopamine authors' training format exactly (grm/authors_prompt.py:
their text, chat template and system message, 8 pictures in their order, their
pixel bounds, one-decimal answers), for their released checkpoints and for
fine-tuning them further. `authors-eval`: the same with the task in backquotes,
as their inference scripts ask (docs/checkpoints.md says which to use when).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from grm.authors_prompt import CHAT_TEMPLATE, MAX_PIXELS, MIN_PIXELS, PICTURE_ORDER, SLOTS, authors_chat
from grm.camera_slots import parse_slots, slot_views
from grm.hops import hop_percent, hop_tenths
from grm.models.samples import PairSample
from grm.models.vlm.grammar import ANSWERS, AUTHORS_ANSWERS
from grm.models.vlm.prompt import hop_messages
from grm.score_text import format_score, format_score_tenths, parse_score, parse_score_tenths

PROMPT_FORMATS = ("grm", "authors", "authors-eval")


@dataclass(frozen=True)
class GrmFormat:
    name: str = "grm"
    answers: frozenset[str] = ANSWERS
    pixel_bounds: tuple[int, int] | None = None  # the checkpoint's own

    def prompt(self, sample: PairSample, tokenizer) -> tuple[str, list[np.ndarray]]:
        messages, pictures = hop_messages(sample)
        return tokenizer.apply_chat_template(messages, tokenize=False, add_generation_prompt=True), pictures

    def answer(self, hop: float, tokenizer) -> str:
        """The answer text the model is taught to write, with the end of its turn."""
        return format_score(hop_percent(hop)) + tokenizer.eos_token

    def hop(self, text: str) -> float:
        return parse_score(text) / 100


@dataclass(frozen=True)
class AuthorsFormat:
    name: str = "authors"
    camera_slots: str = "auto"
    answers: frozenset[str] = AUTHORS_ANSWERS
    pixel_bounds: tuple[int, int] | None = (MIN_PIXELS, MAX_PIXELS)

    def pictures(self, sample: PairSample) -> list[np.ndarray]:
        """The 8 pictures in the authors' order. Their format cannot leave a picture out: a hidden view's slot
        shows another view (camera_slots.py) and a hidden reference is shown all the same."""
        slots = dict(zip(SLOTS, slot_views(sample.views, sample.view_mask, self.camera_slots), strict=True))
        return [sample.images[role][sample.views.index(slots[slot])] for role, slot in PICTURE_ORDER]

    def __post_init__(self):
        parse_slots(self.camera_slots)  # a bad policy fails at load, not at the first sample

    def prompt(self, sample: PairSample, tokenizer) -> tuple[str, list[np.ndarray]]:
        chat = authors_chat(sample.task, quoted=self.name == "authors-eval")
        text = tokenizer.apply_chat_template(chat, chat_template=CHAT_TEMPLATE, tokenize=False,
                                             add_generation_prompt=True)  # fmt: skip
        return text, self.pictures(sample)

    def answer(self, hop: float, tokenizer) -> str:
        return format_score_tenths(hop_tenths(hop)) + "<|im_end|>\n"  # their template ends every turn so

    def hop(self, text: str) -> float:
        return parse_score_tenths(text) / 100


def prompt_format(name: str, camera_slots: str = "auto") -> GrmFormat | AuthorsFormat:
    if name == "grm":
        return GrmFormat()
    if name in ("authors", "authors-eval"):
        return AuthorsFormat(name, camera_slots)
    raise ValueError(f"unknown prompt format {name!r}: expected one of {', '.join(PROMPT_FORMATS)}")
