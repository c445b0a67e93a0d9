"""`python -m bench.scale`: the flags, the parts run in order, their tables, the estimate, the JSON of figures."""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import av
from rich.console import Console

from bench import scale
from bench.scale.estimate import paper_estimate, print_estimate
from bench.scale.measure import bench_frames, bench_pairs
from bench.scale.tables import print_authors, print_frames, print_memory, print_pairs


def loads(load: tuple[float, float, float]) -> str:
    return " / ".join(f"{x:.2f}" for x in load) + " (1 / 5 / 15 min)"


def parse_args() -> tuple[argparse.Namespace, list[int], list[int], list[dict]]:
    """The flags; the pairs corpora (episodes, pairs per episode); the pairs figures read from --pairs-from."""
    parser = argparse.ArgumentParser(
        prog="python -m bench.scale", description=scale.__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--quick", action="store_true", help="a smoke run: 2,000 / 10,000 episodes, 16 videos")
    parser.add_argument("--only", choices=("pairs", "frames"), help="run only this part (default: both)")
    parser.add_argument("--pairs-from", type=Path, metavar="JSON",
                        help="with --only frames: the estimate takes the pairs figures of this earlier run's --json "
                             "(they are written to this run's JSON as its pairs)")  # fmt: skip
    parser.add_argument("--episodes", type=int, nargs="+", help="synthetic corpora (default 10000 100000)")
    parser.add_argument("--pairs-per-episode", type=int, nargs="+", help="one per corpus (default 200 20)")
    parser.add_argument("--video-episodes", type=int, help="episodes of the raw source (default 48)")
    parser.add_argument("--video-frames", type=int, default=300, help="about this many frames per episode")
    parser.add_argument("--video-pairs", type=int, default=200, help="pairs per episode of the raw source")
    parser.add_argument("--cameras", type=int, default=2, choices=(1, 2, 3))
    parser.add_argument("--codec", default="h264", choices=("h264", "mp4v"), help="mp4v: tests.builders.write_video")
    parser.add_argument("--width", type=int, default=320)
    parser.add_argument("--height", type=int, default=240)
    parser.add_argument("--size", default="128", help="frame store size, as `grm frames --size`")
    parser.add_argument("--quality", type=int, default=90)
    parser.add_argument("--frames-tasks", type=int, default=12, help="split the raw source into this many frame tasks")
    parser.add_argument("--paper-episodes", type=int, default=100_000)
    parser.add_argument("--paper-pairs", type=float, default=35e6)
    parser.add_argument("--paper-hours", type=float, default=3400)
    parser.add_argument("--paper-fps", type=float, default=15)
    parser.add_argument("--paper-views", type=int, default=3)
    parser.add_argument("--json", type=Path, help="write every figure here")
    args = parser.parse_args()
    episodes = args.episodes or ([2_000, 10_000] if args.quick else [10_000, 100_000])
    per_episode = args.pairs_per_episode or [200, 20]
    if len(per_episode) == 1:
        per_episode *= len(episodes)
    if len(per_episode) != len(episodes):
        parser.error("--pairs-per-episode takes one value, or one per --episodes")
    args.video_episodes = args.video_episodes or (16 if args.quick else 48)
    reused = []
    if args.pairs_from:
        if args.only != "frames":
            parser.error("--pairs-from goes with --only frames (a run with the pairs part measures its own)")
        try:
            reused = json.loads(args.pairs_from.read_text()).get("pairs") or []
        except (OSError, ValueError) as e:
            parser.error(f"--pairs-from {args.pairs_from}: {e}")
        if not reused:
            parser.error(f"--pairs-from {args.pairs_from}: no pairs figures in it")
    return args, episodes, per_episode, reused


def main() -> None:
    args, episodes, per_episode, reused = parse_args()
    console = Console(width=None if sys.stdout.isatty() else 120)
    began, load_start = time.perf_counter(), os.getloadavg()
    console.print(f"load average at start: {loads(load_start)} on {os.cpu_count()} CPUs")
    pairs, frames = [], None
    with tempfile.TemporaryDirectory(prefix="grm-scale-") as name:
        tmp = Path(name)
        if args.only != "frames":
            for n, k in zip(episodes, per_episode, strict=True):
                pairs.append(bench_pairs(n, k, tmp, console))
                print_pairs(pairs[-1], console)
        if args.only != "pairs":
            frames = bench_frames(args, tmp, console)
    if frames is not None:
        print_frames(frames, console)
        print_authors(frames, console)
    print_memory(pairs, frames, console)
    pairs = pairs or reused  # the figures the estimate and the JSON take
    estimate = None
    if frames is None:
        console.print("paper-corpus estimate skipped: it needs the frames part")
    elif not pairs:
        console.print("paper-corpus estimate skipped: it needs the pairs figures (--pairs-from an earlier run's JSON)")
    else:
        if reused:
            console.print(f"paper-corpus estimate with the pairs figures of {args.pairs_from}")
        estimate = {clock: paper_estimate(args, pairs, frames, clock) for clock in ("cpu", "wall")}
        print_estimate(estimate["cpu"], estimate["wall"], console)
    load_end, total = os.getloadavg(), time.perf_counter() - began
    console.print(f"load average at end: {loads(load_end)}; the benchmark took {total / 60:.1f} min")
    if args.json:
        import ray

        machine = {"cpus": os.cpu_count(), "python": platform.python_version(), "ray": ray.__version__,
                   "av": av.__version__, "platform": platform.platform()}  # fmt: skip
        figures = {"machine": machine, "args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()},
                   "load_start": load_start, "load_end": load_end, "seconds": total, "pairs": pairs, "frames": frames,
                   "estimate": estimate}  # fmt: skip
        args.json.write_text(json.dumps(figures, indent=1))
        console.print(f"figures written to {args.json}")


if __name__ == "__main__":
    main()
