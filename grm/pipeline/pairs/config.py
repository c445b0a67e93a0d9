"""Parameters of pair generation."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from grm.vocabulary import OUTCOMES


@dataclass(frozen=True)
class PairConfig:
    pairs_per_episode: int = 200  # budget of an episode with weight 1 (anchors included)
    hop_bins: int = 25  # N_hop strata over [-1, 1]
    gap_bins: int = 4  # N_gap strata of |q - p| inside each hop bin
    zero_frac: float = 0.05  # alpha: share of zero-hop anchors
    zero_epsilon: float = 0.02  # anchors change progress by at most this much
    zero_window: float = 0.1  # anchors lie within +-10% of the local window around a state
    view_dropout: float = 0.0  # probability a pair hides some (never all) of its views
    context_dropout: float = 0.0  # probability a pair hides its init or its goal reference
    view_permutations: int = 1  # rows per pair, each with another view order
    replace_reference: float = 0.0  # authors' parity: init/goal from another episode of the task
    max_pairs_per_task: int | None = None  # cap on one task's total budget across sources
    # Phi(s_M) = 1 says the task is done: only episodes that end done (or are unlabelled demos) teach it
    outcomes: tuple[str, ...] = ("success", "unknown")
    seed: int = 0

    def __post_init__(self):
        checks = {
            "pairs_per_episode": self.pairs_per_episode >= 1,
            "hop_bins": self.hop_bins >= 1,
            "gap_bins": self.gap_bins >= 1,
            "zero_frac": 0 <= self.zero_frac <= 1,
            "zero_epsilon": self.zero_epsilon >= 0,
            "zero_window": 0 < self.zero_window <= 1,
            "view_dropout": 0 <= self.view_dropout <= 1,
            "context_dropout": 0 <= self.context_dropout <= 1,
            "view_permutations": self.view_permutations >= 1,
            "replace_reference": 0 <= self.replace_reference <= 1,
            "max_pairs_per_task": self.max_pairs_per_task is None or self.max_pairs_per_task >= 1,
            "outcomes": bool(self.outcomes) and set(self.outcomes) <= set(OUTCOMES),
        }
        bad = [name for name, ok in checks.items() if not ok]
        if bad:
            raise ValueError(f"invalid pair parameter(s): {', '.join(f'{b}={getattr(self, b)!r}' for b in bad)}")

    @property
    def n_cells(self) -> int:
        return self.hop_bins * self.gap_bins

    def params(self) -> dict:
        return asdict(self) | {"outcomes": list(self.outcomes)}
