"""`grm eval trap`: the semantic-trap experiment as trap.json, trap.md and a PNG (potential, learning curves)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from grm.atomic import write_atomic
from grm.figures import plt, save_png
from grm.output_dir import replace_output

REWARD_COLORS = {"sparse": "#999999", "naive": "#c44e52", "naive+gold": "#dd8452", "shaped": "#4c72b0"}


def plot_trap(results: dict[str, Any], path: Path) -> None:
    c = results["config"]
    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 3.6))
    left.plot(range(len(results["potential"])), results["potential"], "o-", color="#333333")
    left.axvline(c["trap"], color=REWARD_COLORS["naive"], ls="--", lw=1, label="trap (peak of Phi)")
    left.axhline(1 - c["delta"], color="#55a868", ls=":", lw=1, label="1 - delta (gold)")
    left.set(xlabel="state (goal at the right end)", ylabel="Phi", title="The imperfect progress potential")
    left.legend(fontsize=8)
    for kind, entry in results["rewards"].items():
        curve = entry["learned"]["curve"]
        right.plot([p["episode"] for p in curve], [p["success"] for p in curve], label=kind, color=REWARD_COLORS[kind])
    right.set(xlabel="Q-learning episodes", ylabel="greedy policy reaches the goal (share of seeds)",
              ylim=(-0.03, 1.03), title=f"Learning ({c['seeds']} seeds, gamma {c['gamma']})")  # fmt: skip
    right.legend(fontsize=8)
    save_png(fig, path)


def trap_markdown(results: dict[str, Any]) -> str:
    c = results["config"]
    lines = [
        "# The semantic trap, measured", "",
        f"A chain of {c['length'] + 1} states, the goal at {c['length']}; Phi peaks at {c['trap_progress']} in state "
        f"{c['trap']} and dips to {c['dip_progress']} right after it. gamma {c['gamma']}, delta {c['delta']}.", "",
        "| reward | optimal policy reaches goal | agrees with sparse's | learned: reach goal | "
        "learned: steps | learned: stalled at (seeds) | all seeds succeed after (episodes) |",
        "| --- | --- | --- | --- | --- | --- | --- |",
    ]  # fmt: skip
    for kind, entry in results["rewards"].items():
        opt, learned = entry["optimal"], entry["learned"]
        solved = next((p["episode"] for p in learned["curve"] if p["success"] == 1.0), None)
        stalled = ", ".join(f"state {s}: {n}" for s, n in learned["stalled_at"].items()) or "-"
        steps = "-" if learned["steps_to_goal"] is None else f"{learned['steps_to_goal']:.1f}"
        lines.append(f"| {kind} | {'yes' if opt['reaches_goal'] else 'no (stays at ' + str(opt['final_state']) + ')'} "
                     f"| {opt['agrees_with_sparse']:.0%} | {learned['success']:.0%} | {steps} | {stalled} "
                     f"| {solved or 'never'} |")  # fmt: skip
    lines += ["", "![semantic trap](trap.png)"]
    return "\n".join(lines)


def write_trap_report(results: dict[str, Any], out: Path) -> Path:
    """trap.json, trap.md and trap.png, replacing an earlier trap report in `out` only (grm/output_dir.py)."""
    replace_output(out, "eval trap", lambda folder: _write_trap_files(results, folder))
    return Path(out)


def _write_trap_files(results: dict[str, Any], out: Path) -> None:
    plot_trap(results, out / "trap.png")
    write_atomic(out / "trap.json", lambda tmp: tmp.write_text(json.dumps(results, indent=2) + "\n"))
    write_atomic(out / "trap.md", lambda tmp: tmp.write_text(trap_markdown(results) + "\n"))
