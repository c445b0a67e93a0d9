"""The GRM's answer text: a percent hop inside <score> tags.

grm's own format writes an integer percent (`<score>+15%</score>`); the authors'
format (their released checkpoints, `format_score_tag` in their data script)
writes a signed percent with one decimal (`<score>+27.1%</score>`, `+0.0%` for
no change). Both parsers are strict: an answer that does not match raises and is
counted as unparsable by the caller, never read as 0.
"""

from __future__ import annotations

import re

SCORE = re.compile(r"<score>\s*([+-]?\d{1,3})\s*%\s*</score>")
TENTHS_SCORE = re.compile(r"<score>\s*([+-]?\d{1,3}\.\d)\s*%\s*</score>")


class ScoreFormatError(ValueError):
    """A model answer holds no well-formed score (never read as 0)."""


def format_score(percent: int) -> str:
    if not -100 <= percent <= 100:
        raise ValueError(f"a hop percent lies in [-100, 100], got {percent}")
    return f"<score>{percent:+d}%</score>" if percent else "<score>0%</score>"


def parse_score(text: str) -> int:
    """The percent of the first <score> in `text`; malformed or out-of-range answers raise."""
    match = SCORE.search(text)
    if match is None:
        raise ScoreFormatError(f"no <score>NN%</score> in the answer {text[:80]!r}")
    percent = int(match.group(1))
    if not -100 <= percent <= 100:
        raise ScoreFormatError(f"score {percent}% outside [-100, 100] in {text[:80]!r}")
    return percent


def format_score_tenths(tenths: int) -> str:
    """The authors' answer for a hop of `tenths` / 10 percent: always signed, one decimal (`+0.0` for none)."""
    if not -1000 <= tenths <= 1000:
        raise ValueError(f"a hop lies in [-1000, 1000] tenths of a percent, got {tenths}")
    sign = "-" if tenths < 0 else "+"
    return f"<score>{sign}{abs(tenths) // 10}.{abs(tenths) % 10}%</score>"


def parse_score_tenths(text: str) -> float:
    """The percent of the first one-decimal <score> in `text` (the authors' format); anything else raises."""
    match = TENTHS_SCORE.search(text)
    if match is None:
        raise ScoreFormatError(f"no <score>NN.N%</score> in the answer {text[:80]!r}")
    percent = float(match.group(1))
    if not -100 <= percent <= 100:
        raise ScoreFormatError(f"score {percent}% outside [-100, 100] in {text[:80]!r}")
    return percent
