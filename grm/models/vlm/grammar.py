"""Constrained decoding: the model can only write `<score>` + optional sign + 1-3 digits + `%</score>`, then stop."""

from __future__ import annotations

import torch
from transformers import LogitsProcessor

from grm.score_text import format_score

ANSWERS = frozenset(format_score(p) for p in range(-100, 101))
PREFIXES = frozenset(a[:i] for a in ANSWERS for i in range(len(a) + 1))
ALPHABET = frozenset("".join(ANSWERS))


class ScoreGrammar(LogitsProcessor):
    """Masks every token that would leave the answer grammar; once an answer is complete, only end-of-text."""

    def __init__(self, tokenizer, prompt_length: int):
        self.tokenizer, self.prompt_length = tokenizer, prompt_length
        self.eos = tokenizer.eos_token_id
        self.candidates: list[tuple[int, str]] = []
        for token_id in range(len(tokenizer)):
            text = tokenizer.decode([token_id])
            if text and set(text) <= ALPHABET:
                self.candidates.append((token_id, text))

    def __call__(self, input_ids: torch.LongTensor, scores: torch.FloatTensor) -> torch.FloatTensor:
        allowed = torch.full_like(scores, float("-inf"))
        for row in range(input_ids.shape[0]):
            text = self.tokenizer.decode(input_ids[row, self.prompt_length :], skip_special_tokens=True)
            if text in ANSWERS:
                allowed[row, self.eos] = 0
                continue
            ids = [i for i, piece in self.candidates if text + piece in PREFIXES]
            allowed[row, ids if ids else [self.eos]] = 0
        return scores + allowed
