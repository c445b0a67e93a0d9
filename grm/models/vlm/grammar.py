"""Constrained decoding: the model can only write one of its format's answers, then stop.

grm's format: `<score>` + optional sign + 1-3 digits + `%</score>` (201 answers);
the authors' format: `<score>` + sign + 1-3 digits + `.` + 1 digit + `%</score>`
up to 100.0 (2001 answers, and `<score>0.0%</score>` as their zero samples write).
The allowed tokens come from the tokenizer's own vocabulary: after a prefix of an
answer, every token whose text keeps it a prefix from which some answer can still
be finished. A tokenizer that cannot write every answer that way is refused when
the model loads (`ScoreTokens`), never decoded with a looser rule.
"""

from __future__ import annotations

import torch
from transformers import LogitsProcessor

from grm.score_text import format_score, format_score_tenths

ANSWERS = frozenset(format_score(p) for p in range(-100, 101))
AUTHORS_ANSWERS = frozenset(format_score_tenths(t) for t in range(-1000, 1001)) | {"<score>0.0%</score>"}


class UnsupportedTokenizerError(ValueError):
    """The tokenizer's vocabulary cannot spell every score answer token by token."""


def score_pieces(tokenizer, answers: frozenset[str] = ANSWERS) -> list[tuple[int, str]]:
    """(token id, text) of every non-special token whose text is made of the answers' characters only."""
    alphabet = set("".join(answers))
    special = set(tokenizer.all_special_ids)
    pieces = []
    for token_id in range(len(tokenizer)):
        text = tokenizer.decode([token_id])
        if token_id not in special and text and set(text) <= alphabet:
            pieces.append((token_id, text))
    return pieces


def live_prefixes(pieces: list[tuple[int, str]], answers: frozenset[str] = ANSWERS) -> set[str]:
    """Prefixes of an answer from which some answer can be finished with these pieces (answers included)."""
    live = set(answers)
    prefixes = {a[:i] for a in answers for i in range(len(a))} - answers
    for prefix in sorted(prefixes, key=len, reverse=True):  # a piece only lengthens: longest first
        if any(prefix + text in live for _, text in pieces):
            live.add(prefix)
    return live


class ScoreTokens:
    """The allowed next tokens after each reachable answer prefix, for one tokenizer (built once, at load)."""

    def __init__(self, tokenizer, answers: frozenset[str] = ANSWERS):
        self.answers = answers
        self.eos = tokenizer.eos_token_id
        if self.eos is None:
            raise UnsupportedTokenizerError("constrained score decoding needs a tokenizer with an end-of-text token")
        pieces = score_pieces(tokenizer, answers)
        live = live_prefixes(pieces, answers)
        self.allowed: dict[str, list[int]] = {}
        frontier = [""] if "" in live else []
        while frontier:  # walk the prefixes reachable from the empty answer, keeping only live ones
            prefix = frontier.pop()
            if prefix in self.allowed or prefix in answers:
                continue
            nexts = [(i, prefix + text) for i, text in pieces if prefix + text in live]
            self.allowed[prefix] = [i for i, _ in nexts]
            frontier += [text for _, text in nexts]
        reached = {prefix + text for prefix in self.allowed for _, text in pieces} & answers
        missing = sorted(answers - reached)
        if missing:
            raise UnsupportedTokenizerError(
                f"the tokenizer's vocabulary cannot spell {len(missing)} of the {len(answers)} score answers token "
                f"by token (e.g. {missing[0]!r}): constrained decoding would force wrong or unfinished answers"
            )

    def next_tokens(self, text: str) -> list[int]:
        """Token ids that may follow `text` (the answer so far): the end token once it is a whole answer."""
        if text in self.answers:
            return [self.eos]
        if text not in self.allowed:
            raise RuntimeError(f"constrained decoding left the score grammar at {text!r}")
        return self.allowed[text]


class ScoreGrammar(LogitsProcessor):
    """Masks every token that would leave the answer grammar; once an answer is complete, only end-of-text."""

    def __init__(self, tokenizer, prompt_length: int, tokens: ScoreTokens | None = None):
        self.tokenizer, self.prompt_length = tokenizer, prompt_length
        self.tokens = tokens or ScoreTokens(tokenizer)

    def __call__(self, input_ids: torch.LongTensor, scores: torch.FloatTensor) -> torch.FloatTensor:
        allowed = torch.full_like(scores, float("-inf"))
        for row in range(input_ids.shape[0]):
            text = self.tokenizer.decode(input_ids[row, self.prompt_length :], skip_special_tokens=True)
            allowed[row, self.tokens.next_tokens(text)] = 0
        return scores + allowed
