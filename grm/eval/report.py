"""`grm eval report`: metrics.json, a Markdown summary (the paper's tables 1 and 2), PNG plots, Rerun recordings."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from grm.atomic import write_atomic
from grm.console import progress_bar
from grm.eval.frame_choice import DENSITIES
from grm.eval.recording import write_episode_recording
from grm.figures import plt, save_png
from grm.judgment import LABELS
from grm.output_dir import replace_output

REPORT_KIND = "eval report"
BREAKDOWN_METHODS = ("fused+consistency", "distance-to-goal")
CURVE_COLORS = {"incremental": "#8172b2", "forward": "#55a868", "backward": "#c44e52", "fused": "#4c72b0",
                "fused+consistency": "#000000", "distance-to-goal": "#999999"}  # fmt: skip


def _cell(entry: dict | None) -> str:
    if not entry or entry["voc"] is None:
        return "n/a"
    return f"{entry['voc']:.3f}" + (f" ({entry['undefined']} undef.)" if entry["undefined"] else "")


def voc_table(results: dict[str, Any]) -> str:
    """Table 1 layout: one row per method, one column per density (and per domain)."""
    domains = sorted(results["voc_by"]["domain"])
    header = ["method", *(f"{d} ({dom})" for dom in domains for d in DENSITIES), *(f"{d} (all)" for d in DENSITIES)]
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for method in results["methods"]:
        cells = [_cell(results["voc_by"]["domain"][dom].get(d, {}).get(method)) for dom in domains for d in DENSITIES]
        cells += [_cell(results["voc_overall"].get(d, {}).get(method)) for d in DENSITIES]
        lines.append(f"| {method} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def judgment_markdown(results: dict[str, Any]) -> str:
    """Table 2 layout: accuracy per task, and the confusion matrix over every judged episode."""
    lines = ["| task | episodes | accuracy | undetermined |", "| --- | --- | --- | --- |"]
    for task, t in [*results["judgment"]["by_task"].items(), ("all", results["judgment"]["overall"])]:
        accuracy = "n/a" if t["accuracy"] is None else f"{t['accuracy']:.2f}"
        lines.append(f"| {task} | {t['episodes']} | {accuracy} | {t['undetermined']} |")
    matrix = results["judgment"]["overall"]["confusion"]
    lines += ["", "| outcome \\ judged | " + " | ".join(LABELS) + " |", "|" + " --- |" * (len(LABELS) + 1)]
    lines += [f"| {o} | " + " | ".join(str(row[j]) for j in LABELS) + " |" for o, row in matrix.items()]
    return "\n".join(lines)


def unparsable_markdown(results: dict[str, Any]) -> str:
    """Per method: the model's answers it read that could not be parsed (NaN hops), over every evaluated curve."""
    lines = ["| method | unparsable answers | answers read |", "| --- | --- | --- |"]
    for method, counts in results["unparsable"].items():
        lines.append(f"| {method} | {counts['unparsable']} | {counts['answers']} |")
    return "\n".join(lines)


def _stem(episode_id: str) -> str:
    return episode_id.replace(":", "__")


def write_metrics(results: dict[str, Any], path: Path) -> None:
    """metrics.json: the results without the per-episode curves and cases (atomically)."""
    metrics = {k: v for k, v in results.items() if k not in ("curves", "cases")}
    write_atomic(path, lambda tmp: tmp.write_text(json.dumps(metrics, indent=2, default=str) + "\n"))


def plot_episode(curves, episode: dict[str, Any], judged: str, path: Path) -> None:
    """Like the paper's figure 12: the predicted hops as bars, the progress of every perspective as lines."""
    order = np.argsort(curves.frames)
    frames = np.array(curves.frames)[order]
    fig, (top, bottom) = plt.subplots(2, 1, figsize=(9, 5), sharex=True, height_ratios=[1, 2])
    incremental = np.concatenate([[0.0], curves.hops.incremental])[order]
    width = max(1.0, 0.8 * np.median(np.diff(frames))) if len(frames) > 1 else 1.0
    top.bar(frames, incremental, width=width, color=np.where(incremental >= 0, "#55a868", "#c44e52"))
    top.set(ylabel="hop H(t-1, t)", ylim=(-1, 1))
    for name, color in CURVE_COLORS.items():
        if name in curves.progress:
            bottom.plot(frames, curves.progress[name][order], label=name, color=color,
                        lw=2.2 if name == "fused+consistency" else 1.2)  # fmt: skip
    bottom.set(xlabel="frame", ylabel="progress", ylim=(-0.05, 1.05))
    bottom.legend(fontsize=7, ncol=3)
    top.set_title(f"{episode['episode_id']}: {episode['task']} — outcome {episode['outcome']}, judged {judged}")
    save_png(fig, path)


def plot_robustness(robustness: dict[str, Any], path: Path) -> None:
    fig, ax = plt.subplots(figsize=(8, 3.5))
    for stride, curves in robustness["curves"].items():
        for i, curve in enumerate(curves):
            ax.plot(curve["frames"], curve["progress"], color=plt.cm.viridis(int(stride) / 100), lw=1,
                    label=f"stride {stride}" if i == 0 else None)  # fmt: skip
    ax.set(xlabel="frame", ylabel="fused + consistency progress", title="The same trajectories at several strides")
    ax.legend(fontsize=8)
    save_png(fig, path)


def plot_confusion(results: dict[str, Any], path: Path) -> None:
    matrix = results["judgment"]["overall"]["confusion"]
    values = np.array([[row[j] for j in LABELS] for row in matrix.values()])
    fig, ax = plt.subplots(figsize=(5, 3.5))
    ax.imshow(values, cmap="Blues")
    ax.set(xticks=range(len(LABELS)), xticklabels=LABELS, yticks=range(len(matrix)), yticklabels=list(matrix),
           xlabel="judged", ylabel="outcome", title="Completion judgment")  # fmt: skip
    for (i, j), v in np.ndenumerate(values):
        ax.text(j, i, str(v), ha="center", va="center")
    save_png(fig, path)


def voc_breakdown(results: dict[str, Any], key: str, methods: tuple[str, ...]) -> str:
    """VOC per dataset (source), task or domain: one row per group, a column per density and method."""
    header = [key, *(f"{m} ({d})" for d in DENSITIES for m in methods)]
    lines = ["| " + " | ".join(header) + " |", "|" + " --- |" * len(header)]
    for group, by_density in results["voc_by"][key].items():
        cells = [_cell(by_density.get(d, {}).get(m)) for d in DENSITIES for m in methods]
        lines.append(f"| {group} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def write_report(results: dict[str, Any], out: Path, plots: int = 6, recordings: int | None = None) -> Path:
    """The report folder: metrics.json, report.md, plots/*.png, recordings/*.rrd (`recordings=None`: every episode).

    Built beside `out` and moved in over an earlier report only (grm/output_dir.py): other files are never touched.
    """
    if not results["curves"]:
        raise ValueError("a report needs the dense density (its curves, judgments and plots)")
    replace_output(out, REPORT_KIND, lambda folder: _write_report_files(results, folder, plots, recordings))
    return Path(out)


def _write_report_files(results: dict[str, Any], out: Path, plots: int, recordings: int | None) -> None:
    cases = results["cases"]
    judged = {j["episode_id"]: j["judged"] for j in results["judgments"]}
    episode_ids = list(results["curves"])[:plots]
    with progress_bar() as progress:
        bar = progress.add_task("report", total=len(episode_ids) + len(list(results["curves"])[:recordings]))
        for eid in episode_ids:
            plot_episode(results["curves"][eid], cases[eid], judged[eid], out / "plots" / f"{_stem(eid)}.png")
            progress.advance(bar)
        for eid in list(results["curves"])[:recordings]:
            recording = out / "recordings" / f"{_stem(eid)}.rrd"
            write_episode_recording(recording, cases[eid], results["curves"][eid], judged[eid])
            progress.advance(bar)
    plot_confusion(results, out / "plots" / "confusion.png")
    pictures = ["![confusion](plots/confusion.png)"]
    robustness = results["robustness"]
    if robustness:
        plot_robustness(robustness, out / "plots" / "interval_robustness.png")
        pictures.insert(0, "![interval robustness](plots/interval_robustness.png)")
    write_metrics(results, out / "metrics.json")
    c = results["config"]
    goal = "no goal image" if c["no_goal"] else "goal = last frame"
    divergence = "; ".join(
        f"{method}: " + ", ".join(f"stride {s} {v:.3f}" for s, v in by_stride.items() if v is not None)
        for method, by_stride in (robustness or {"divergence": {}})["divergence"].items()
    )
    recorded = len(list(results["curves"])[:recordings])
    text = "\n".join([
        "# GRM evaluation", "",
        f"{results['episodes']} `{c['split']}` episodes ({results['voc_episodes']} ending in success for VOC); "
        f"dense stride {c['stride']}, consistency alpha {c['alpha']}, "
        f"{goal}{', frames shuffled (GVL)' if c['shuffled'] else ''}.",
        "", "## VOC (Spearman rank correlation of progress with time)", "", voc_table(results), "",
        "### Per dataset", "", voc_breakdown(results, "source", BREAKDOWN_METHODS), "",
        "### Per task", "", voc_breakdown(results, "task", BREAKDOWN_METHODS), "",
        "## Completion judgment (SE / PSE / FE, eq. 58, from fused + consistency progress)", "",
        f"An episode with more than {c['max_unparsable']:.0%} of its answers unparsable is undetermined.", "",
        judgment_markdown(results), "",
        "## Unparsable answers (held progress; never read as 0)", "", unparsable_markdown(results), "",
        "## Robustness to the interval", "",
        f"Mean |difference| from the finest stride: {divergence or 'not measured'}.", "", " ".join(pictures), "",
        "## Episodes", "", *[f"![{eid}](plots/{_stem(eid)}.png)" for eid in episode_ids], "",
        f"Rerun recordings: `recordings/*.rrd` ({recorded} episodes).",
    ])  # fmt: skip
    (out / "report.md").write_text(text + "\n")
