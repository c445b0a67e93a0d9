"""All pairs of one episode: a pure function of the episode's states and the parameters."""

from __future__ import annotations

import hashlib
from dataclasses import dataclass

import numpy as np
import pyarrow as pa

from grm.contracts import PAIRS
from grm.hops import hop_percent
from grm.pipeline.pairs.candidates import enumerate_candidates
from grm.pipeline.pairs.config import PairConfig
from grm.pipeline.pairs.stratify import stratified_sample, zero_hop_candidates


@dataclass(frozen=True)
class Reference:
    """Where another episode's s_0 and s_M lie (for the authors' reference replacement)."""

    episode_id: str
    init_frame: int
    goal_frame: int


@dataclass(frozen=True)
class EpisodeInput:
    episode_id: str
    source: str
    split: str
    task: str
    task_variants: list[str]
    views: list[str]
    frames: list[int]  # of the sampled states s_0..s_M
    budget: int
    # Every sampled episode of the same task and split, this one at `own_reference`: one tuple shared by the
    # whole group, so a task of N episodes costs N references, not N^2.
    references: tuple[Reference, ...] = ()
    own_reference: int = 0

    def other_reference(self, k: int) -> Reference:
        """The k-th of the group's other episodes."""
        return self.references[k + (k >= self.own_reference)]


def episode_rng(seed: int, episode_id: str) -> np.random.Generator:
    """A generator that depends on the seed and the episode only (not on order, workers or hash seeds)."""
    return np.random.default_rng([seed, int.from_bytes(hashlib.sha256(episode_id.encode()).digest()[:8], "big")])


def _view_orders(n_views: int, wanted: int, rng: np.random.Generator) -> list[tuple[int, ...]]:
    """The identity, then distinct random permutations, `wanted` in all (fewer if n_views! is smaller)."""
    orders = [tuple(range(n_views))]
    limit = min(wanted, int(np.prod(range(1, n_views + 1))))
    while len(orders) < limit:
        order = tuple(int(i) for i in rng.permutation(n_views))
        if order not in orders:
            orders.append(order)
    return orders


def episode_pairs(ep: EpisodeInput, config: PairConfig) -> tuple[pa.Table, dict]:
    """(the episode's pair rows, its quota report)."""
    rng = episode_rng(config.seed, ep.episode_id)
    frames = np.asarray(ep.frames, dtype=np.int64)
    m = len(frames) - 1
    n_zero = int(round(config.zero_frac * ep.budget))
    n_hop = ep.budget - n_zero

    candidates = enumerate_candidates(m, config.hop_bins, config.gap_bins)
    strata = stratified_sample(candidates, n_hop, config.hop_bins, config.gap_bins, rng)
    anchors = zero_hop_candidates(frames, config.zero_window, config.zero_epsilon)
    picked = np.sort(rng.choice(len(anchors.state), min(n_zero, len(anchors.state)), replace=False))

    p, q = candidates.p[strata.chosen], candidates.q[strata.chosen]
    hops = candidates.hop[strata.chosen]
    anchor_p = anchors.state[picked]
    n_base = len(p) + len(anchor_p)
    base = {
        "is_zero_hop": np.concatenate([np.zeros(len(p), bool), np.ones(len(anchor_p), bool)]),
        "before_state": np.concatenate([p, anchor_p]),
        "after_state": [*q.tolist(), *([None] * len(anchor_p))],
        "before_frame": frames[np.concatenate([p, anchor_p])],
        "after_frame": np.concatenate([frames[q], anchors.after_frame[picked]]),
        "before_phi": np.concatenate([p, anchor_p]) / m,
        "after_phi": np.concatenate([q / m, anchors.after_phi[picked]]),
        "hop": np.concatenate([hops, np.zeros(len(anchor_p))]),
        "gap": np.concatenate([np.abs(q - p), np.zeros(len(anchor_p), np.int64)]),
        "hop_bin": [*(candidates.cell[strata.chosen] // config.gap_bins).tolist(), *([None] * len(anchor_p))],
        "gap_bin": [*(candidates.cell[strata.chosen] % config.gap_bins).tolist(), *([None] * len(anchor_p))],
    }
    texts = [ep.task, *ep.task_variants]
    columns: dict[str, list] = {name: [] for name in PAIRS.schema.names}
    orders = _view_orders(len(ep.views), config.view_permutations, rng)
    for i in range(n_base):
        text = texts[int(rng.integers(len(texts)))]
        reference = Reference(ep.episode_id, int(frames[0]), int(frames[-1]))
        if len(ep.references) > 1 and rng.random() < config.replace_reference:
            reference = ep.other_reference(int(rng.integers(len(ep.references) - 1)))
        for k, order in enumerate(orders):
            mask = [True] * len(order)
            if len(order) > 1 and rng.random() < config.view_dropout:
                for hidden in rng.choice(len(order), int(rng.integers(1, len(order))), replace=False):
                    mask[hidden] = False
            init_visible = goal_visible = True
            if rng.random() < config.context_dropout:
                init_visible, goal_visible = (False, True) if rng.random() < 0.5 else (True, False)
            row = {name: values[i] for name, values in base.items()}
            row |= {
                "pair_id": f"{ep.episode_id}:{i:05d}:{k}",
                "episode_id": ep.episode_id,
                "source": ep.source,
                "split": ep.split,
                "task": ep.task,
                "task_text": text,
                "hop_percent": hop_percent(float(row["hop"])),
                "reference_episode_id": reference.episode_id,
                "init_frame": reference.init_frame,
                "goal_frame": reference.goal_frame,
                "views": [ep.views[j] for j in order],
                "view_mask": mask,
                "init_visible": init_visible,
                "goal_visible": goal_visible,
                "permutation": k,
            }
            for name, value in row.items():
                columns[name].append(value.item() if isinstance(value, np.generic) else value)
    table = PAIRS.conform(pa.table(columns, schema=PAIRS.schema), f"pairs of {ep.episode_id}")
    report = {
        "episode_id": ep.episode_id,
        "status": "ok",
        "error": None,
        "budget": ep.budget,
        "candidates": len(candidates),
        "hop_quota": n_hop,
        "hop_taken": len(p),
        "zero_quota": n_zero,
        "zero_taken": len(anchor_p),
        "cell_shortfall": strata.shortfall.astype(np.int32).tolist(),
    }
    return table, report
