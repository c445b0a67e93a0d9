"""Metaworld generation throughput against the renderer alone, on the same scenes, in the same run.

    make bench        (or: .venv/bin/python -m bench.datagen [--episodes N] [--size PX])

Rendering is the limit of generation: the loop (policy + physics + rendering +
ground truth) should run at >= 0.8 of the renderer alone. Also printed: what
switching off shadows, reflections and multi-sampling buys, and the whole
`grm datagen` including lerobot's writer.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

from rich.console import Console
from rich.table import Table

from grm.pipeline.datagen.metaworld.config import MetaworldConfig
from grm.pipeline.datagen.metaworld.generate import generate
from grm.pipeline.datagen.metaworld.render import CameraRig
from grm.pipeline.datagen.metaworld.rollout import plan_episodes, rollout, scene_for

TASKS = ["pick-place-v3", "drawer-open-v3", "push-v3", "button-press-topdown-v3"]
CAMERAS = ["corner", "topview", "gripperPOV"]


def renderer_alone(task: str, size: int, frames: int, rig: CameraRig | None = None) -> float:
    """Frames/s (all cameras of a frame) rendering the task's scene without stepping it."""
    scene = scene_for(task, size)
    rig = rig or scene.rig
    start = time.perf_counter()
    for _ in range(frames):
        rig.render(scene.env.data, CAMERAS)
    return frames / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--episodes", type=int, default=3, help="episodes per task")
    parser.add_argument("--size", type=int, default=96)
    args = parser.parse_args()
    console = Console(width=None if sys.stdout.isatty() else 120)

    table = Table("task", "frames", "loop frames/s", "renderer frames/s", "loop / renderer", "default-quality frames/s",
                  title=f"Generation loop vs renderer, {len(CAMERAS)} cameras at {args.size}px, 1 process")  # fmt: skip
    totals = [0, 0.0, 0.0]
    for task in TASKS:
        plans = plan_episodes([task], args.episodes, ["expert", "partial", "failure"], 0, CAMERAS, args.size)
        rollout(plans[0])  # build the scene (environment, renderer) outside the timing
        start = time.perf_counter()
        frames = sum(len(rollout(p).states) for p in plans)
        loop = frames / (time.perf_counter() - start)
        alone = renderer_alone(task, args.size, frames)
        full_quality = CameraRig(scene_for(task, args.size).env.model, args.size, fast=False)
        default = renderer_alone(task, args.size, max(frames // 10, 10), full_quality)
        totals[0] += frames
        totals[1] += frames / loop
        totals[2] += frames / alone
        table.add_row(task, str(frames), f"{loop:.1f}", f"{alone:.1f}", f"{loop / alone:.2f}", f"{default:.1f}")
    table.add_row("all", str(totals[0]), f"{totals[0] / totals[1]:.1f}", f"{totals[0] / totals[2]:.1f}",
                  f"{totals[2] / totals[1]:.2f}", "")  # fmt: skip
    console.print(table)
    console.print("Each frame renders every camera: rendered frames per second per camera equal the frames/s above.")

    config = MetaworldConfig(tasks=tuple(TASKS), episodes_per_task=args.episodes, size=args.size, seed=0)
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        generate(config, Path(tmp) / "ds", workers=1)
        seconds = time.perf_counter() - start
    console.print(
        f"`grm datagen` end to end (1 worker, render + lerobot writer): {seconds:.1f} s for "
        f"{len(TASKS) * args.episodes} episodes, about {totals[0] / seconds:.1f} frames/s"
    )


if __name__ == "__main__":
    main()
