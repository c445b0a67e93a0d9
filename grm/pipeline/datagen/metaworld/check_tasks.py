"""Check every task's expert and phase detection on several layouts (no rendering).

    python -m grm.pipeline.datagen.metaworld.check_tasks [--seeds N] [TASK ...]

For each task: how often the expert succeeds, how often all its sub-task phases
are detected in order, the episode lengths, and which labels the simulator gives
the partial and failure episodes. The result is kept in docs/metaworld.md.
"""

from __future__ import annotations

import argparse

from rich.console import Console
from rich.table import Table

from grm.pipeline.datagen.metaworld.rollout import plan_episodes, rollout
from grm.pipeline.datagen.metaworld.tasks import TASKS, resolve_tasks


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("tasks", nargs="*", default=list(TASKS))
    parser.add_argument("--seeds", type=int, default=10)
    args = parser.parse_args()
    table = Table("task", "family", "phases", "expert success", "all phases found", "frames (min-max)",
                  "partial mode → s/p/f", "failure mode → s/p/f")  # fmt: skip
    for task in resolve_tasks(args.tasks):
        plans = plan_episodes([task.env_name], 3 * args.seeds, ["expert", "partial", "failure"], 0, [], 16)
        by_mode = {mode: [rollout(p) for p in plans if p.mode == mode] for mode in ("expert", "partial", "failure")}
        experts = by_mode["expert"]
        complete = sum([k["name"] for k in r.keyframes] == [p.name for p in task.phases] for r in experts)
        lengths = [len(r.states) for r in experts]

        def labels(recordings):
            return "/".join(str(sum(r.outcome == o for r in recordings)) for o in ("success", "partial", "failure"))

        table.add_row(
            task.env_name, task.family, str(len(task.phases)),
            f"{sum(r.outcome == 'success' for r in experts)}/{len(experts)}", f"{complete}/{len(experts)}",
            f"{min(lengths)}-{max(lengths)}", labels(by_mode["partial"]), labels(by_mode["failure"]),
        )  # fmt: skip
    Console(width=160).print(table)


if __name__ == "__main__":
    main()
