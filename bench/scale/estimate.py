"""The paper's corpus (trajectories, pairs, hours of video) from the per-core costs measured here."""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

import numpy as np
from rich.console import Console


def local_one(runs: list[dict]) -> dict:
    return next(r for r in runs if (r["executor"], r["workers"]) == ("local", 1))


def efficiency(runs: list[dict], executor: str) -> float:
    """The executor's measured 2-vs-1 efficiency, at most 1 (a noisy run can measure above)."""
    found = [r["efficiency"] for r in runs if r["executor"] == executor and r["efficiency"] is not None]
    return min(1.0, found[0]) if found else 1.0


def pair_cost(pairs: list[dict], cost: Callable[[dict], float]) -> tuple[float, float, str]:
    """(seconds per episode, seconds per pair) on one core; fitted when two corpora differ in pairs per episode."""
    one = [(p["episodes"], local_one(p["runs"])) for p in pairs]
    if len(one) >= 2 and one[0][1]["pairs"] * one[1][0] != one[1][1]["pairs"] * one[0][0]:
        a = np.array([[e, r["pairs"]] for e, r in one[:2]], float)
        per_episode, per_pair = np.linalg.solve(a, [cost(r) for _, r in one[:2]])
        if per_episode >= 0 and per_pair > 0:
            return float(per_episode), float(per_pair), "t = a x episodes + b x pairs fitted to the two corpora"
    episodes, run = max(one, key=lambda x: x[1]["pairs"] / x[0])
    return 0.0, cost(run) / run["pairs"], f"the {run['pairs'] / episodes:.0f} pairs/episode corpus's rate"


def paper_estimate(args: argparse.Namespace, pairs: list[dict], frames: dict, clock: str) -> dict:
    """Core-hours and worker cores for the paper's corpus from one-core costs (`clock`: tree CPU time or wall time)."""
    key = "tree_cpu_s" if clock == "cpu" else "seconds"
    src = frames["source"]
    per_episode, per_pair, how = pair_cost(pairs, lambda r: r[key])
    pairs_core_h = (args.paper_episodes * per_episode + args.paper_pairs * per_pair) / 3600
    video = args.paper_hours * 3600 * args.paper_fps * args.paper_views  # video frames, all views
    decoded = video * src["decoded"] / src["video_frames"]
    stored = decoded * src["stored"] / src["decoded"]
    ours, extract, records = local_one(frames["runs"]), local_one(frames["authors_extract"]), frames["authors_records"]
    frames_core_h = decoded * ours[key] / src["decoded"] / 3600
    record_share = args.paper_pairs / frames["pairs"]["pairs"]
    authors_core_h = (video * extract[key] / extract["files"] + record_share * records[key]) / 3600
    most_per_episode = max(pairs, key=lambda p: p["pairs_per_episode"])  # closest to the paper's 350
    eff = {
        "pairs": efficiency(most_per_episode["runs"], "ray"),
        "frames": efficiency(frames["runs"], "ray"),
        "authors": efficiency(frames["authors_extract"], "local"),
    }
    needed = pairs_core_h / eff["pairs"] + frames_core_h / eff["frames"]  # worker cores x wall hours
    walls = (24, 8)
    return {
        "clock": clock, "episodes": args.paper_episodes, "pairs": args.paper_pairs, "hours": args.paper_hours,
        "fps": args.paper_fps, "views": args.paper_views, "video_frames": video,
        "measured_on": f"{src['codec']} {src['width']}x{src['height']}, stored at {src['size']} px",
        "referenced_per_decoded": src["stored"] / src["decoded"],
        "decoded_per_video_frame": src["decoded"] / src["video_frames"], "efficiency": eff,
        "pair_seconds_per_episode": per_episode, "pair_seconds_per_pair": per_pair, "pair_cost_from": how,
        "pairs_core_hours": pairs_core_h, "frames_decoded": decoded, "frames_stored": stored,
        "decoded_per_core_s": src["decoded"] / ours[key], "frames_core_hours": frames_core_h,
        "frame_store_tb": stored * ours["bytes"] / ours["stored"] / 1e12,
        "total_core_hours": pairs_core_h + frames_core_h,
        "cores": {f"{w}h": math.ceil(needed / w) for w in walls},
        "authors_files_per_core_s": extract["files"] / extract[key], "authors_core_hours": authors_core_h,
        "authors_tb": (video * extract["disk_bytes"] / extract["files"] + record_share * records["bytes"]) / 1e12,
        "authors_cores": {f"{w}h": math.ceil(authors_core_h / eff["authors"] / w) for w in walls},
    }  # fmt: skip


def print_estimate(e: dict, wall: dict, console: Console) -> None:
    eff = e["efficiency"]
    console.rule("paper corpus estimate")
    for line in [
        f"assumed: {e['episodes']:,} trajectories, {e['pairs']:,.0f} pairs, {e['hours']:,.0f} h of video at "
        f"{e['fps']:g} fps per view x {e['views']} views = {e['video_frames']:,.0f} video frames",
        f"assumed: per-core costs as measured here on one core (local, 1 worker), from the process tree's CPU time "
        f"(the machine is shared; from wall time: {wall['total_core_hours']:,.1f} core-hours)",
        f"assumed: decoding as on this benchmark's {e['measured_on']} (it grows about with pixels and depends on the "
        f"codec: rerun with --width/--height/--codec of the real videos); referenced / decoded frames "
        f"{e['referenced_per_decoded']:.3f} and decoded / all video frames {e['decoded_per_video_frame']:.3f} as here",
        f"assumed: the parallel efficiency measured at 2 CPUs holds at any worker count (Ray: pairs "
        f"{eff['pairs']:.2f}, frames {eff['frames']:.2f}; authors' extraction at 2 processes: {eff['authors']:.2f})",
        f"pairs: {e['pair_seconds_per_episode'] * 1e3:.2f} ms per episode + {e['pair_seconds_per_pair'] * 1e6:.1f} us "
        f"per pair ({e['pair_cost_from']}) -> {e['pairs_core_hours']:.2f} core-hours",
        f"frames: {e['frames_decoded']:,.0f} decoded at {e['decoded_per_core_s']:,.0f}/s per core, "
        f"{e['frames_stored']:,.0f} stored -> {e['frames_core_hours']:,.1f} core-hours, frame store "
        f"{e['frame_store_tb']:.2f} TB",
        f"grm: {e['total_core_hours']:,.1f} core-hours -> at the measured efficiency {e['cores']['24h']:,} worker "
        f"cores for a 24 h wall time, {e['cores']['8h']:,} for 8 h",
        f"authors' way ({e['authors_files_per_core_s']:,.0f} frame files/s per core, then the JSON records): "
        f"{e['authors_core_hours']:,.1f} core-hours, {e['video_frames']:,.0f} files, {e['authors_tb']:.1f} TB on disk "
        f"-> {e['authors_cores']['24h']:,} cores for 24 h, {e['authors_cores']['8h']:,} for 8 h (their own pair "
        f"sampling not counted: they get ours)",
    ]:
        console.print(line)
