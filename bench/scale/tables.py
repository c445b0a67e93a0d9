"""The figures as rich tables: pairs and frames rates, the authors' way against grm, peak memory."""

from __future__ import annotations

from rich.console import Console
from rich.table import Table

from bench.scale.configs import executor_label

MIB = 2**20
RATE_COLUMNS = ("seconds", "/s", "/s per core", "CPU s", "per CPU s", "efficiency", "Ray / local", "Ray start-up s")


def ratio(value: float | None) -> str:
    return "" if value is None else f"{value:.2f}"


def rate_cells(r: dict) -> list[str]:
    """seconds, rate, per core, CPU s, per CPU s, efficiency, Ray/local, Ray start-up."""
    startup = f"{r['startup_s']:.1f}" if r["startup_s"] else ""
    return [f"{r['seconds']:.1f}", f"{r['rate']:,.0f}", f"{r['rate_per_core']:,.0f}", f"{r['tree_cpu_s']:.1f}",
            f"{r['per_cpu_s']:,.0f}", ratio(r["efficiency"]), ratio(r["ray_vs_local"]), startup]  # fmt: skip


def mib(r: dict) -> str:
    return f"{r['bytes'] / MIB:,.1f} / {r['disk_bytes'] / MIB:,.1f}"


def print_pairs(fig: dict, console: Console) -> None:
    runs = fig["runs"]
    title = f"`grm pairs` on {fig['episodes']:,} synthetic episodes x {fig['pairs_per_episode']} pairs (index only)"
    caption = f"{runs[0]['pairs']:,} pairs in {runs[0]['tasks']} tasks; rates in pairs"
    table = Table("executor", *RATE_COLUMNS, title=title, caption=caption)
    for r in runs:
        table.add_row(executor_label(r), *rate_cells(r))
    console.print(table)


def print_frames(fig: dict, console: Console) -> None:
    src, limit = fig["source"], fig["pyav_limit"]
    title = (
        f"`grm frames` at {src['size']} px on {src['episodes']} episodes x {src['cameras']} cameras "
        f"({src['codec']} {src['width']}x{src['height']})"
    )
    startups = ", ".join(f"{r['startup_s']:.1f} s ({executor_label(r)})" for r in fig["runs"] if r["startup_s"])
    caption = (
        f"{src['stored']:,} frames stored (all views), {src['decoded']:,} of {src['video_frames']:,} video frames "
        f"decoded, in {fig['runs'][0]['tasks']} tasks (frames per shard lowered to {fig['frames_per_shard']:,} from "
        f"20,000 to make several); Ray start-up {startups}"
    )
    table = Table("run", "seconds", "stored/s", "decoded/s", "CPU s", "stored per CPU s", "efficiency", "Ray / local",
                  "per core vs PyAV", title=title, caption=caption)  # fmt: skip
    for r in [limit, *fig["runs"]]:
        name, of_limit = r["what"] if r is limit else executor_label(r), r["rate_per_core"] / limit["rate"]
        table.add_row(name, f"{r['seconds']:.1f}", f"{r['rate']:,.0f}", f"{r['decoded_rate']:,.0f}",
                      f"{r['tree_cpu_s']:.1f}", f"{r['per_cpu_s']:,.0f}", ratio(r["efficiency"]),
                      ratio(r["ray_vs_local"]), f"{of_limit:.2f}")  # fmt: skip
    console.print(table)


def print_authors(fig: dict, console: Console) -> None:
    ratios, pairs = fig["ratios"], fig["pairs"]
    title = f"The authors' way vs grm on the same source ({pairs['pairs']:,} pairs, {fig['source']['size']} px)"
    table = Table("run", "seconds", "CPU s", "files", "MiB (apparent / on disk)", title=title)
    rows = [(f"{r['what']}, {executor_label(r)}", r) for r in fig["authors_extract"]]
    rows += [(fig["authors_records"]["what"], fig["authors_records"]), ("grm pairs, local 1 worker", pairs)]
    rows += [(f"grm frames, {executor_label(r)}", r) for r in fig["runs"] if r["executor"] == "local"]
    for name, r in rows:
        table.add_row(name, f"{r['seconds']:.1f}", f"{r['tree_cpu_s']:.1f}", f"{r['files']:,}", mib(r))
    console.print(table)
    for w in (1, 2):
        console.print(
            f"authors' time / grm time, {w} process(es) / worker(s): {ratios['time'][w]:.1f}x "
            f"({ratios['theirs_s'][w]:.1f} s extract + records vs {ratios['ours_s'][w]:.1f} s pairs + frames)"
        )
    console.print(
        f"their JPEG files / our frames shards: {ratios['bytes']:.1f}x the bytes ({ratios['disk_bytes']:.1f}x on "
        f"disk), {ratios['files']:,.0f}x the files"
    )


def print_memory(pairs: list[dict], frames: dict | None, console: Console) -> None:
    """Peak memory of every configuration this run measured (`frames` None where the frames part did not run)."""
    table = Table("run", "executor", "driver peak RSS MiB", "tree peak RSS MiB", "tree peak PSS MiB", "processes",
                  title="Peak memory per configuration (each in a fresh process)",
                  caption="driver: its own high-water RSS; tree: the driver and every descendant, summed, sampled "
                          "every 0.2 s (RSS counts shared pages once per process, PSS shares them out)")  # fmt: skip
    runs = [r for p in pairs for r in p["runs"]]
    if frames is not None:
        runs += [frames["pairs"], *frames["runs"], frames["pyav_limit"]]
        runs += [*frames["authors_extract"], frames["authors_records"]]
    for r in runs:
        table.add_row(r["what"], executor_label(r), f"{r['driver_peak_rss'] / MIB:,.0f}",
                      f"{r['tree_peak_rss'] / MIB:,.0f}", f"{r['tree_peak_pss'] / MIB:,.0f}",
                      str(r["tree_processes"]))  # fmt: skip
    console.print(table)
