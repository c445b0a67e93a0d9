"""The GRM's answer text: an integer percent hop inside <score> tags (`<score>+15%</score>`)."""

from __future__ import annotations

import re

SCORE = re.compile(r"<score>\s*([+-]?\d{1,3})\s*%\s*</score>")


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
