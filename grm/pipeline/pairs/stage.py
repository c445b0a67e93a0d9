"""The pairs stage: budgets (source weights, task caps), references, shards of pairs, quota reports."""

from __future__ import annotations

from collections import defaultdict
from dataclasses import dataclass

import pyarrow as pa
import pyarrow.compute as pc

from grm.contracts import EPISODES, PAIR_EPISODES, PAIRS, STATES
from grm.corpus import Corpus
from grm.executor import Executor
from grm.pipeline.pairs.config import PairConfig
from grm.pipeline.pairs.episode import EpisodeInput, Reference, episode_pairs
from grm.pipeline.stage import Stage, StageTask

SHARD_ROWS = 100_000  # upper bound on the pairs planned into one shard


def apportion(budgets: dict[str, int], cap: int) -> dict[str, int]:
    """Scale budgets to sum to `cap` (largest remainders, ties by episode id); unchanged when under it."""
    total = sum(budgets.values())
    if total <= cap:
        return budgets
    exact = {e: b * cap / total for e, b in budgets.items()}
    out = {e: int(x) for e, x in exact.items()}
    for e in sorted(exact, key=lambda e: (-(exact[e] - out[e]), e))[: cap - sum(out.values())]:
        out[e] += 1
    return out


def plan_inputs(episodes: pa.Table, states: pa.Table, config: PairConfig) -> tuple[list[EpisodeInput], list[dict]]:
    """Per-episode inputs of every sampled episode, and report rows for the episodes that get no pairs."""
    info = {e["episode_id"]: e for e in episodes.to_pylist()}
    skipped = [
        skipped_report(s["episode_id"], f"not sampled: {s['error']}") for s in states.to_pylist() if s["status"] != "ok"
    ]
    sampled = []
    for s in states.sort_by("episode_id").to_pylist():
        outcome = info[s["episode_id"]]["outcome"]
        if s["status"] == "ok" and outcome not in config.outcomes:
            why = f"outcome {outcome}: pairs come from episodes that end with the task done (see --outcomes)"
            skipped.append(skipped_report(s["episode_id"], why))
        elif s["status"] == "ok":
            sampled.append(s)
    budgets = {
        s["episode_id"]: max(1, round(config.pairs_per_episode * info[s["episode_id"]]["weight"])) for s in sampled
    }
    if config.max_pairs_per_task is not None:
        by_task: dict[str, dict[str, int]] = defaultdict(dict)
        for eid, budget in budgets.items():
            by_task[info[eid]["task"]][eid] = budget
        budgets = {e: b for task in by_task.values() for e, b in apportion(task, config.max_pairs_per_task).items()}
    grouped: dict[tuple[str, str], list[Reference]] = defaultdict(list)
    position = {}
    for s in sampled:
        e = info[s["episode_id"]]
        group = grouped[(e["task"], e["split"])]
        position[e["episode_id"]] = len(group)
        group.append(Reference(e["episode_id"], s["frames"][0], s["frames"][-1]))
    references = {key: tuple(group) for key, group in grouped.items()}
    inputs = []
    for s in sampled:
        e = info[s["episode_id"]]
        if budgets[e["episode_id"]] == 0:
            skipped.append(
                skipped_report(e["episode_id"], f"no budget left under --max-pairs-per-task for {e['task']!r}")
            )
            continue
        inputs.append(
            EpisodeInput(
                e["episode_id"],
                e["source"],
                e["split"],
                e["task"],
                e["task_variants"],
                e["views"],
                s["frames"],
                budgets[e["episode_id"]],
                references[(e["task"], e["split"])],
                position[e["episode_id"]],
            )  # fmt: skip
        )
    return inputs, skipped


def skipped_report(episode_id: str, why: str) -> dict:
    return {
        "episode_id": episode_id, "status": "skipped", "error": why, "budget": 0, "candidates": 0, "hop_quota": 0,
        "hop_taken": 0, "zero_quota": 0, "zero_taken": 0, "cell_shortfall": [],
    }  # fmt: skip


def _batches(inputs: list[EpisodeInput], config: PairConfig) -> list[list[EpisodeInput]]:
    batches, current, rows = [], [], 0
    for ep in inputs:
        planned = ep.budget * config.view_permutations
        if current and rows + planned > SHARD_ROWS:
            batches.append(current)
            current, rows = [], 0
        current.append(ep)
        rows += planned
    return [*batches, current] if current else batches


@dataclass(frozen=True)
class PairsTask(StageTask):
    counted = "episodes"
    episodes: list[EpisodeInput]
    config: PairConfig


class PairsStage(Stage):
    name = "pairs"
    outputs = ("pairs", "report")
    collect = ("report",)
    libraries = ("pyarrow", "numpy")

    def plan(self) -> list[PairsTask]:
        episodes = self.corpus.read(EPISODES)
        episodes = episodes.filter(pc.equal(episodes.column("status"), "ok"))
        inputs, self.skipped = plan_inputs(episodes, self.corpus.read(STATES), self.config)
        return [
            PairsTask(f"shard-{i:05d}", batch, self.config) for i, batch in enumerate(_batches(inputs, self.config))
        ]

    @staticmethod
    def run_task(task: PairsTask) -> dict[str, pa.Table]:
        """The pairs and quota reports of a batch of episodes."""
        tables, reports = [], []
        for ep in task.episodes:
            try:
                table, report = episode_pairs(ep, task.config)
            except Exception as exc:  # one episode's failure must not cost the others
                tables.append(PAIRS.schema.empty_table())
                reports.append(skipped_report(ep.episode_id, f"pair generation failed: {type(exc).__name__}: {exc}"))
                continue
            tables.append(table)
            reports.append(report)
        return {
            "pairs": pa.concat_tables(tables) if tables else PAIRS.schema.empty_table(),
            "report": pa.Table.from_pylist(reports, schema=PAIR_EPISODES.schema),
        }

    def publish(self, tasks, parts, work_dir) -> dict[str, str]:
        outputs = self.publish_shards(tasks, work_dir, "pairs", PAIRS.filename)
        reports = pa.concat_tables(
            [p["report"] for p in parts] + [pa.Table.from_pylist(self.skipped, schema=PAIR_EPISODES.schema)]
        )
        outputs[PAIR_EPISODES.filename] = self.corpus.write(PAIR_EPISODES, reports.sort_by("episode_id"))
        return outputs


def build_pairs(corpus: Corpus, config: PairConfig | None = None, executor: Executor | None = None) -> bool:
    """Write `pairs/` and `pair_episodes.parquet`; False when they were already current."""
    return PairsStage(corpus, config or PairConfig()).run(executor)
