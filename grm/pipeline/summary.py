"""What is in a corpus: episodes, frames and hours per source, splits, outcomes, tasks, quarantine, and
what each labelling stage produced."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import polars as pl
import pyarrow as pa
import pyarrow.parquet as pq
from rich import box
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from grm.contracts import FRAME_INDEX, FRAMES, KEYFRAMES, PAIR_EPISODES, PAIRS, STATES, TableContract
from grm.corpus import Corpus
from grm.stages import stale_reason
from grm.vocabulary import OUTCOMES, SPLITS


def summarize(episodes: pa.Table) -> dict[str, Any]:
    """A JSON-able summary of an `episodes.parquet` table."""
    df = pl.from_arrow(episodes)
    ok = df.filter(pl.col("status") == "ok")
    seconds = (ok["n_frames"] / ok["fps"]).sum() if len(ok) else 0.0
    sources = (
        df.group_by("source")
        .agg(
            pl.col("format").first(),
            pl.col("domain").first(),
            pl.col("embodiment").first(),
            (pl.col("status") == "ok").sum().alias("ok"),
            (pl.col("status") == "quarantined").sum().alias("quarantined"),
            pl.col("n_frames").filter(pl.col("status") == "ok").sum().alias("frames"),
            (pl.col("n_frames") / pl.col("fps")).filter(pl.col("status") == "ok").sum().alias("seconds"),
            pl.col("views").filter(pl.col("status") == "ok").explode().unique().sort().alias("views"),
            pl.col("task").filter(pl.col("status") == "ok").n_unique().alias("tasks"),
            pl.col("dataset_keyframes").filter(pl.col("status") == "ok").is_not_null().sum().alias("with_keyframes"),
        )
        .sort("source")
    )
    tasks = (
        ok.group_by("task")
        .agg(pl.len().alias("episodes"), pl.col("task_variants").explode().drop_nulls().n_unique().alias("variants"))
        .sort(["episodes", "task"], descending=[True, False])
    )
    return {
        "episodes": len(df),
        "ok": len(ok),
        "quarantined": len(df) - len(ok),
        "frames": int(ok["n_frames"].sum()) if len(ok) else 0,
        "hours": seconds / 3600,
        "sources": sources.to_dicts(),
        "splits": {s: int((ok["split"] == s).sum()) for s in SPLITS},
        "outcomes": {o: int((ok["outcome"] == o).sum()) for o in OUTCOMES},
        "tasks": tasks.to_dicts(),
        "quarantined_episodes": df.filter(pl.col("status") == "quarantined").select("episode_id", "error").to_dicts(),
    }


def print_summary(summary: dict[str, Any], console: Console, title: str) -> None:
    console.print(
        f"[bold]{title}[/]: {summary['episodes']} episodes ({summary['ok']} usable, "
        f"{summary['quarantined']} quarantined), {summary['frames']:,} frames, {summary['hours'] * 60:.1f} min of video"
    )
    sources = Table("source", "domain", "embodiment", "usable", "quarantined", "minutes", "views", "keyframes",
                    title="Sources", box=box.SIMPLE_HEAD)  # fmt: skip
    for s in summary["sources"]:
        sources.add_row(
            s["source"], s["domain"], s["embodiment"], str(s["ok"]), str(s["quarantined"]),
            f"{s['seconds'] / 60:.1f}", " ".join(s["views"]), f"{s['with_keyframes']} of {s['ok']}",
        )  # fmt: skip
    console.print(sources)
    splits = " · ".join(f"{name} {n}" for name, n in summary["splits"].items())
    outcomes = " · ".join(f"{name} {n}" for name, n in summary["outcomes"].items())
    console.print(f"Usable episodes by split: {splits}\nUsable episodes by outcome: {outcomes}")
    if summary["tasks"]:
        tasks = Table("task", "episodes", "paraphrases", title="Tasks", box=box.SIMPLE_HEAD)
        for t in summary["tasks"][:20]:
            tasks.add_row(t["task"], str(t["episodes"]), str(t["variants"]))
        if len(summary["tasks"]) > 20:
            tasks.caption = f"... and {len(summary['tasks']) - 20} more tasks"
        console.print(tasks)
    if summary["quarantined_episodes"]:
        bad = Table(
            "episode", "why it is quarantined", title="Quarantined", title_style="bold red", box=box.SIMPLE_HEAD
        )
        for q in summary["quarantined_episodes"]:
            bad.add_row(q["episode_id"], q["error"])
        console.print(bad)


def _rows(corpus: Corpus, contract: TableContract, path) -> int:
    try:
        return pq.read_metadata(path, filesystem=corpus.filesystem).num_rows
    except (OSError, pa.ArrowException) as exc:
        raise corpus.unreadable(f"{contract.filename}/{Path(path).name}", exc) from exc


def stage_summary(corpus: Corpus) -> list[dict[str, Any]]:
    """One line per labelling stage the corpus holds: what it produced and what it left out."""
    lines = []
    if corpus.has(KEYFRAMES):
        k = pl.from_arrow(corpus.read(KEYFRAMES))
        provenance = ", ".join(f"{p} {n}" for p, n in k.filter(pl.col("status") == "ok")["provenance"].value_counts()
                               .sort("provenance").iter_rows())  # fmt: skip
        lines.append({"stage": "keyframes", "result": f"{(k['status'] == 'ok').sum()} episodes ({provenance})",
                      "left out": int((k["status"] != "ok").sum())})  # fmt: skip
    if corpus.has(STATES):
        s = pl.from_arrow(corpus.read(STATES))
        states = int(s.filter(pl.col("status") == "ok")["frames"].list.len().sum() or 0)
        lines.append({"stage": "sample", "result": f"{(s['status'] == 'ok').sum()} episodes, {states:,} states",
                      "left out": int((s["status"] != "ok").sum())})  # fmt: skip
    if corpus.has(PAIR_EPISODES):
        r = pl.from_arrow(corpus.read(PAIR_EPISODES))
        pairs = int(r["hop_taken"].sum() + r["zero_taken"].sum())
        asked = int(r["hop_quota"].sum() + r["zero_quota"].sum())
        rows = sum(_rows(corpus, PAIRS, p) for p in corpus.shard_paths(PAIRS))
        lines.append({"stage": "pairs", "result": f"{pairs:,} pairs of {asked:,} asked, {rows:,} rows",
                      "left out": int((r["status"] != "ok").sum())})  # fmt: skip
    if corpus.has(FRAME_INDEX):
        f = pl.from_arrow(corpus.read(FRAME_INDEX))
        size = sum(p.stat().st_size for p in corpus.shard_paths(FRAMES)) / 2**20
        lines.append({"stage": "frames", "result": f"{int(f['frames'].sum()):,} frames per view, {size:.1f} MiB",
                      "left out": int((f["status"] != "ok").sum())})  # fmt: skip
    for line in lines:
        line["state"] = stale_reason(corpus, line["stage"]) or "current"
    return lines


def print_stages(lines: list[dict[str, Any]], console: Console) -> None:
    if not lines:
        return
    table = Table("stage", "result", "episodes left out", "state", title="Labelling stages", box=box.SIMPLE_HEAD)
    for line in lines:
        state = line["state"] if line["state"] == "current" else f"[yellow]{escape(line['state'])}[/]"
        table.add_row(line["stage"], line["result"], str(line["left out"]), state)
    console.print(table)
