"""What an evaluation looks at and how: light to import (the eval commands build their options from it)."""

from __future__ import annotations

from dataclasses import dataclass, field

from grm.cli_options import comma_separated, option
from grm.eval.frame_choice import DENSITIES
from grm.fusion import PAPER_LIBERO_ALPHA
from grm.judgment import DEFAULT_MAX_UNPARSABLE, JudgmentThresholds
from grm.vocabulary import SPLITS, check_choice


def comma_separated_ints(value: str) -> tuple[int, ...]:
    try:
        return tuple(int(v) for v in comma_separated(value))
    except ValueError as exc:
        raise ValueError(f"--strides takes comma-separated whole numbers, got {value!r}") from exc


@dataclass(frozen=True)
class EvalConfig:
    split: str = option("test", help=f"Which episodes: {', '.join(SPLITS)}.")
    max_episodes: int | None = option(None, min=1, help="Evaluate at most this many episodes.")
    densities: tuple[str, ...] = option(
        DENSITIES, cli_type=str, parse=comma_separated,
        help="Comma-separated: sparse (keyframes), medium (states), dense.",
    )  # fmt: skip
    stride: int = option(10, min=1, help="Dense sampling: every N-th frame (and the last).")
    robustness_strides: tuple[int, ...] = option(
        (10, 25, 50, 100), flag="--strides", cli_type=str, parse=comma_separated_ints,
        help="Comma-separated strides for the interval-robustness check (empty: skip it).",
    )  # fmt: skip
    alpha: float = option(PAPER_LIBERO_ALPHA, help="Consistency sensitivity alpha of eq. 10 (the paper: 20 on LIBERO).")
    eps: float = option(1e-3, help="Epsilon of eq. 9.")
    no_goal: bool = option(False, flag="--no-goal", help="Hide the goal image (models trained with context dropout).")
    shuffled: bool = option(False, flag="--shuffled", help="Show frames in a random order (the GVL variant of VOC).")
    voc_outcomes: tuple[str, ...] = ("success", "unknown")  # VOC is measured on episodes that reach the goal
    thresholds: JudgmentThresholds = field(default_factory=JudgmentThresholds)
    max_unparsable: float = option(
        DEFAULT_MAX_UNPARSABLE, min=0, max=1,
        help="An episode with a larger share of unparsable answers is undetermined (VOC undefined).",
    )  # fmt: skip
    seed: int = option(0, help="Seeds the random baseline and the shuffled order.")
    batch_size: int | None = option(None, min=1, show="the model's own", help="Hops per model call.")

    def __post_init__(self):
        check_choice(self.split, SPLITS, "--split")
