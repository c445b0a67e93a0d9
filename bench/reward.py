"""Progress and reward throughput of the compact GRM: batched hops against one hop per model call.

    make bench        (or: .venv/bin/python -m bench.reward [--frames T] [--envs 1,8,32])

1. Fused progress of one T-frame episode (3T - 1 hops) at several batch sizes;
   batch 1 is one hop per model call, the way the authors' inference runs.
2. Many episodes at once (predict_hops over 8 episodes).
3. GRMReward.step latency for N environments stepped together, next to the
   same 3N hops asked one call at a time.
The model is untrained (the default 64 px compact config): speed does not
depend on the weights.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import torch
from rich.console import Console
from rich.table import Table

from grm.eval.perspectives import EpisodeFrames, perspective_samples, predict_hops, progress_curves
from grm.models.compact import CompactConfig, CompactGRM
from grm.reward.online import GRMReward, RewardConfig

VIEWS = ["front", "top", "wrist"]


def synthetic_episode(frames: int, size: int, rng: np.random.Generator, key: int = 0) -> EpisodeFrames:
    episode = {"episode_id": f"bench:{key}", "task": "pick up the puck and place it at the goal", "views": VIEWS}
    pictures = {v: rng.integers(0, 255, (frames, size, size, 3), dtype=np.uint8) for v in VIEWS}
    return EpisodeFrames(episode, list(range(frames)), pictures, {v: pictures[v][0] for v in VIEWS},
                         {v: pictures[v][-1] for v in VIEWS})  # fmt: skip


def step_timer(reward: GRMReward, observations: list[list[dict]], episode: EpisodeFrames, per_env: bool):
    """A step through the next observations: all environments in one call, or one call per environment."""
    reward.reset(observations[0], episode.episode["task"], episode.goal)
    clock = iter(range(1, 10**9))

    def step() -> None:
        now = observations[next(clock) % len(observations)]
        if per_env:
            for i in range(len(now)):
                reward.step(now[i : i + 1], envs=[i])
        else:
            reward.step(now)

    return step


def timed(fn, repeats: int = 1) -> float:
    fn()  # warm-up
    start = time.perf_counter()
    for _ in range(repeats):
        fn()
    return (time.perf_counter() - start) / repeats


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--frames", type=int, default=100, help="T, frames of the evaluated episode")
    parser.add_argument("--envs", default="1,8,32", help="environment counts for GRMReward.step")
    args = parser.parse_args()
    console = Console(width=None if sys.stdout.isatty() else 120)
    rng = np.random.default_rng(0)
    config = CompactConfig()
    model = CompactGRM(config)
    model.eval()
    episode = synthetic_episode(args.frames, config.image_size, rng)
    hops = 3 * args.frames - 1

    per_batch = {}
    for batch in (1, 8, 64, 256):
        per_batch[batch] = timed(lambda b=batch: progress_curves(episode.frames, predict_hops(model, [episode], b)[0]))
    table = Table("batch (hops per call)", "wall s", "hops/s", "vs one hop per call",
                  title=f"Fused progress of one {args.frames}-frame episode ({hops} hops, {len(VIEWS)} views, "
                  f"{config.image_size} px, torch threads {torch.get_num_threads()})")  # fmt: skip
    for batch, seconds in per_batch.items():
        table.add_row(str(batch), f"{seconds:.2f}", f"{hops / seconds:,.0f}", f"{per_batch[1] / seconds:.1f} x")
    console.print(table)

    many = [synthetic_episode(args.frames // 2, config.image_size, rng, k) for k in range(8)]
    many_hops = sum(3 * len(e.frames) - 1 for e in many)
    seconds = timed(lambda: predict_hops(model, many, 256))
    samples = timed(lambda: [perspective_samples(e) for e in many])
    console.print(f"8 episodes of {args.frames // 2} frames in one predict_hops (batch 256): {seconds:.2f} s, "
                  f"{many_hops / seconds:,.0f} hops/s; samples built in {samples / seconds:.1%} of it")  # fmt: skip

    table = Table("environments", "ms per step", "ms per env-step", "hops/s", "one call per env: time",
                  "one call per hop: time", title="GRMReward.step: 3 hops per environment, eq. 11 and 14")  # fmt: skip
    for n in (int(x) for x in args.envs.split(",")):
        observations = [[{v: episode.pictures[v][k] for v in VIEWS} for _ in range(n)] for k in range(args.frames)]
        repeats = max(3, 60 // n)
        together = timed(step_timer(GRMReward(model), observations, episode, per_env=False), repeats)
        per_env = timed(step_timer(GRMReward(model), observations, episode, per_env=True), repeats)
        one_hop = GRMReward(model, RewardConfig(batch_size=1))
        per_hop = timed(step_timer(one_hop, observations, episode, per_env=False), repeats)
        table.add_row(str(n), f"{together * 1000:.1f}", f"{together * 1000 / n:.2f}", f"{3 * n / together:,.0f}",
                      f"{per_env / together:.1f} x", f"{per_hop / together:.1f} x")  # fmt: skip
    console.print(table)


if __name__ == "__main__":
    main()
