"""Parameters of pair generation."""

from __future__ import annotations

from dataclasses import asdict, dataclass

from grm.cli_options import comma_separated, option
from grm.vocabulary import OUTCOMES


@dataclass(frozen=True)
class PairConfig:
    pairs_per_episode: int = option(200, help="Pairs asked of an episode of weight 1, anchors included.")
    hop_bins: int = option(25, help="Hop strata over [-1, 1] (N_hop).")
    gap_bins: int = option(4, help="Gap strata of |q - p| inside each hop stratum (N_gap).")
    zero_frac: float = option(0.05, help="Share of zero-hop anchors (alpha).")
    zero_epsilon: float = option(0.02, help="Largest progress change of an anchor.")
    zero_window: float = 0.1  # anchors lie within +-10% of the local window around a state
    view_dropout: float = option(0.0, help="Probability a pair hides some of its views (one stays).")
    context_dropout: float = option(0.0, help="Probability a pair hides its init or goal reference.")
    view_permutations: int = option(1, help="Rows per pair, each with another view order.")
    replace_reference: float = option(
        0.0, help="Authors' parity: probability init/goal come from another episode of the task."
    )
    max_pairs_per_task: int | None = option(None, help="Cap on one task's pairs across sources.")
    # Phi(s_M) = 1 says the task is done: only episodes that end done (or are unlabelled demos) teach it
    outcomes: tuple[str, ...] = option(
        ("success", "unknown"),
        cli_type=str,
        parse=comma_separated,
        help="Episode outcomes pairs are built from (Phi(s_M) = 1 means done), comma-separated.",
    )
    seed: int = option(0, help="Same corpus, parameters and seed: byte-identical shards.")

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
